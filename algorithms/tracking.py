"""Model-based pose tracking (paper section 4.4): ICP against a precomputed closest-point grid.

Each iteration: (1) closest model points read from the grid, (2) outliers rejected by an adaptive
median/MAD gate, (3) rigid registration (Kabsch, or point-to-plane), (4) the data moved,
(5) stop on convergence or the iteration cap. A final exact pass projects the points onto the
model's triangles so that the grid's quantisation does not bias the pose.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from algorithms.base import TRACKING, ComponentConfig, StageTimer
from algorithms.model_index import ClosestPointGrid, load_or_build_grid
from algorithms.registration import (
    MIN_POINTS,
    cloud_points,
    kabsch,
    kabsch_many,
    point_to_plane_step,
    point_to_plane_steps,
    too_few,
)
from harness.core import se3
from harness.core.estimates import PoseResult, SparseCloud, Status
from harness.core.types import TargetModel
from harness.core.vec3 import norm3


class GridICPConfig(ComponentConfig):
    cells_per_radius: float = Field(100.0, gt=4, description="grid cell = bounding radius / this")
    padding_m: float = Field(0.5, ge=0, description="grid margin around the model box")
    error: str = Field("point_to_point", pattern="^(point_to_point|point_to_plane)$")
    point_weight: float = Field(0.0, ge=0, description="point-to-point term added to point_to_plane")
    max_iterations: int = Field(30, ge=1)
    exact_iterations: int = Field(4, ge=0, description="final passes on exact closest points (0: off)")
    gate_k: float = Field(3.0, gt=0, description="gate = median + k * 1.4826 * MAD of the residuals")
    min_gate_m: float = Field(0.005, ge=0)
    max_gate_m: float = Field(0.5, gt=0)
    max_gate_frac: float = Field(
        0.0,
        ge=0,
        description="the gate is also capped at this fraction of the cloud's median depth (at least min_gate_m; "
        "0: off): close in, a third of the edge stereo's points can lie centimetres off the surface, and an "
        "adaptive gate over them lets the fit slide",
    )
    max_gate_within_m: float = Field(
        0.0, ge=0, description="max_gate_frac applies only to clouds whose median depth is below this (0: any depth)"
    )
    tol_m: float = Field(1e-5, gt=0, description="convergence: step below this (exact pass)")
    tol_deg: float = Field(1e-3, gt=0)
    grid_tol_factor: float = Field(10.0, ge=1, description="the grid phase stops at this times the tolerance")
    near_m: float = Field(
        0.0,
        ge=0,
        description="for a cloud whose median depth is below this (m), the grid phase stops at near_grid_tol_factor "
        "and the exact phase runs up to near_exact_iterations (0: never): close in, the stereo is far finer than a "
        "grid cell, and the grid's closest samples pull the fit along a weakly held direction",
    )
    near_grid_tol_factor: float = Field(100.0, ge=1, description="the grid phase's stop for a near cloud")
    near_exact_iterations: int = Field(30, ge=0, description="the exact phase's passes for a near cloud")
    min_inlier_fraction: float = Field(0.3, ge=0, le=1)
    max_points: int = Field(4000, ge=MIN_POINTS, description="subsample the data beyond this")
    fit_trunc_frac: float = Field(
        0.002, gt=0, description="fit_cost: residuals truncated at this fraction of the range (at least min_gate_m)"
    )


@TRACKING.register("grid_icp")
class GridICP:
    """The seed's ICP: closest points from an off-line grid, adaptive gating, Kabsch."""

    Config = GridICPConfig

    def __init__(self, config: GridICPConfig, model: TargetModel, grid: ClosestPointGrid | None = None, cache_dir=None):
        self.cfg = config
        self.model = model
        cell = model.bounding_radius_m / config.cells_per_radius
        self.grid = grid if grid is not None else load_or_build_grid(model, cell, config.padding_m, cache_dir)

    def track(self, cloud: SparseCloud | np.ndarray, T_cam_target_init: np.ndarray) -> PoseResult:
        """Refine ``T_cam_target_init`` against the cloud (points in the camera frame)."""
        t = StageTimer()
        p_cam = cloud_points(cloud)
        if (few := too_few(p_cam, t.ms)) is not None:
            return few
        if len(p_cam) > self.cfg.max_points:
            p_cam = p_cam[np.linspace(0, len(p_cam) - 1, self.cfg.max_points).astype(int)]
        grid_tol, n_exact, hi = self._phases(p_cam, None)
        with t("icp"):
            T_target_cam, it = self._iterate(
                p_cam, se3.invert(T_cam_target_init), self.grid.lookup, self.cfg.max_iterations, grid_tol, hi
            )
        with t("exact"):
            closest = self._exact_closest()
            if n_exact:
                T_target_cam, it2 = self._iterate(p_cam, T_target_cam, closest, n_exact, 1.0, hi)
                it += it2
            return self._result(p_cam, T_target_cam, it, t, closest)

    def _phases(self, p_cam: np.ndarray, grid_tol_factor: float | None) -> tuple[float, int, float]:
        """(the grid phase's stop factor, the exact phase's passes, the gate's cap in m) for this
        cloud: the near settings below ``near_m`` of median depth; a caller's ``grid_tol_factor`` wins."""
        cfg = self.cfg
        depth = float(np.median(p_cam[:, 2])) if cfg.near_m > 0 or cfg.max_gate_frac > 0 else 0.0
        near = cfg.near_m > 0 and depth < cfg.near_m
        tol = grid_tol_factor or (cfg.near_grid_tol_factor if near else cfg.grid_tol_factor)
        hi = cfg.max_gate_m
        if cfg.max_gate_frac > 0 and (cfg.max_gate_within_m == 0 or depth < cfg.max_gate_within_m):
            hi = min(hi, max(cfg.min_gate_m, cfg.max_gate_frac * depth))
        return tol, (cfg.near_exact_iterations if near else cfg.exact_iterations), hi

    def track_many(
        self, cloud: SparseCloud | np.ndarray, inits: list[np.ndarray], grid_tol_factor: float | None = None
    ) -> list[PoseResult]:
        """``[track(cloud, T) for T in inits]`` as one batch: each iteration looks up, gates and solves
        every unconverged pose's points in one set of array calls (numpy's per-call overhead
        dominates at 1000 points): 18 poses of 1000 points, 30 iterations, took 327 ms against 591 ms
        one pose at a time (scratch timing, issue 9's note). The results equal ``track``'s up to the order of
        floating-point sums (``tests/test_tracking.py``); each carries the whole batch's timings.
        ``grid_tol_factor``: the grid phase's stop for this batch (default: the config's)."""
        t = StageTimer()
        p_cam = cloud_points(cloud)
        if not len(inits):
            return []
        if (few := too_few(p_cam, t.ms)) is not None:
            return [few] * len(inits)
        if len(p_cam) > self.cfg.max_points:
            p_cam = p_cam[np.linspace(0, len(p_cam) - 1, self.cfg.max_points).astype(int)]
        T = np.stack([se3.invert(T0) for T0 in inits])  # (K, 4, 4) target <- camera
        tol, n_exact, hi = self._phases(p_cam, grid_tol_factor)
        with t("icp"):
            lookup = lambda p, rows: self.grid.lookup(p)  # noqa: E731
            its = self._iterate_many(p_cam, T, lookup, self.cfg.max_iterations, tol, hi)
        with t("exact"):
            closest = self._exact_closest_many(len(inits), len(p_cam))
            if n_exact:
                its += self._iterate_many(p_cam, T, closest, n_exact, 1.0, hi)
            p = _moved(T, p_cam)
            q, _, inside = closest(p.reshape(-1, 3), np.arange(len(T)))
            q, inside = q.reshape(p.shape), inside.reshape(p.shape[:2])
        return [self._pose_result(q[k], p[k], inside[k], T[k], int(its[k]), t) for k in range(len(T))]

    def fit_cost(self, cloud: SparseCloud | np.ndarray, T_cam_target: np.ndarray) -> float:
        """How well the model at ``T_cam_target`` explains the cloud, over all its points: the mean
        squared distance to the model, each truncated at ``fit_trunc_frac`` of the range (m^2;
        lower is better). Unlike the inlier fraction, no gate adapts to the pose being judged, so
        two poses are compared on the same points."""
        p_cam = cloud_points(cloud)
        if len(p_cam) == 0:
            return float("inf")
        T = se3.invert(T_cam_target)
        p = p_cam @ T[:3, :3].T + T[:3, 3]
        q, _, inside, _ = self.grid.exact_fast(p)  # exact: the grid's samples are coarser than the truncation
        r = np.where(inside, norm3(q - p), np.inf)
        trunc = max(self.cfg.min_gate_m, self.cfg.fit_trunc_frac * float(np.linalg.norm(T_cam_target[:3, 3])))
        return float(np.mean(np.minimum(r, trunc) ** 2))

    def _exact_closest(self):
        """Exact closest points: the first call searches the cell's candidate faces, later calls
        (the points move by less than a millimetre) project onto the faces found then."""
        found: list[tuple[np.ndarray, np.ndarray]] = []  # (faces, inside) of the first call

        def closest(p: np.ndarray):
            if not found:
                q, n, inside, f = self.grid.exact_fast(p)
                found.append((f, inside))
                return q, n, inside
            q, n = self.grid.on_faces(p, found[0][0])
            return q, n, found[0][1]

        return closest

    def _iterate(self, p_cam, T_target_cam, closest, n_iter, tol_factor, hi: float):
        cfg = self.cfg
        it = 0
        while it < n_iter:
            it += 1
            p = p_cam @ T_target_cam[:3, :3].T + T_target_cam[:3, 3]
            q, n, inside = closest(p)  # 1. closest model points
            r = norm3(q - p)
            keep = inside & (r < _gate(r[inside], cfg, hi))  # 2. adaptive outlier gate
            if np.count_nonzero(keep) < MIN_POINTS:
                break
            k = np.flatnonzero(keep)  # take: 0.65x the time of three boolean selections
            if cfg.error == "point_to_plane":  # 3. registration
                dT = point_to_plane_step(p.take(k, axis=0), q.take(k, axis=0), n.take(k, axis=0), cfg.point_weight)
            else:
                dT = kabsch(p.take(k, axis=0), q.take(k, axis=0))
            T_target_cam = dT @ T_target_cam  # 4. move the data
            step_m = np.linalg.norm(dT[:3, 3])
            tol_m, tol_deg = tol_factor * cfg.tol_m, tol_factor * cfg.tol_deg
            if step_m < tol_m and se3.rotation_angle_deg(dT[:3, :3]) < tol_deg:  # 5. converged
                break
        return T_target_cam, it

    def _exact_closest_many(self, k: int, n: int):
        """``_exact_closest`` for K poses of the same N points: the faces found on the first call are
        kept per pose, so later calls on any subset of the poses (``rows``) project onto them."""
        found: dict[str, np.ndarray] = {}

        def closest(p: np.ndarray, rows: np.ndarray):
            if not found:  # the first call is on every pose (an exact pass starts with all active)
                assert len(rows) == k
                q, nrm, inside, f = self.grid.exact_fast(p)
                found["faces"], found["inside"] = f.reshape(k, n), inside.reshape(k, n)
                return q, nrm, inside
            q, nrm = self.grid.on_faces(p, found["faces"][rows].ravel())
            return q, nrm, found["inside"][rows].ravel()

        return closest

    def _iterate_many(self, p_cam, T_target_cam, closest, n_iter, tol_factor, hi: float) -> np.ndarray:
        """``_iterate`` for K poses (K, 4, 4), updated in place; returns the iterations (K,) each took."""
        cfg = self.cfg
        active = np.ones(len(T_target_cam), bool)
        its = np.zeros(len(T_target_cam), int)
        for _ in range(n_iter):
            rows = np.flatnonzero(active)
            if not len(rows):
                break
            its[rows] += 1
            p = _moved(T_target_cam[rows], p_cam)  # (k, N, 3)
            q, n, inside = closest(p.reshape(-1, 3), rows)  # 1. closest model points
            q, n, inside = q.reshape(p.shape), n.reshape(p.shape), inside.reshape(p.shape[:2])
            r = norm3(q - p)
            keep = inside & (r < _gate_rows(r, inside, cfg, hi)[:, None])  # 2. adaptive outlier gate
            enough = np.count_nonzero(keep, axis=1) >= MIN_POINTS
            if cfg.error == "point_to_plane":  # 3. registration
                dT = point_to_plane_steps(p, q, n, keep, cfg.point_weight)
            else:
                dT = kabsch_many(p, q, keep | ~enough[:, None])
            T_target_cam[rows[enough]] = dT[enough] @ T_target_cam[rows[enough]]  # 4. move the data
            step_m = np.linalg.norm(dT[:, :3, 3], axis=1)
            cos = np.clip((np.trace(dT[:, :3, :3], axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
            small = (step_m < tol_factor * cfg.tol_m) & (np.degrees(np.arccos(cos)) < tol_factor * cfg.tol_deg)
            active[rows[~enough | small]] = False  # 5. converged (or too few points)
        return its

    def _result(self, p_cam, T_target_cam, iterations, t: StageTimer, closest) -> PoseResult:
        p = p_cam @ T_target_cam[:3, :3].T + T_target_cam[:3, 3]
        q, _, inside = closest(p)
        return self._pose_result(q, p, inside, T_target_cam, iterations, t)

    def _pose_result(self, q, p, inside, T_target_cam, iterations, t: StageTimer) -> PoseResult:
        """The verdict on the fitted pose, under the uncapped adaptive gate: ``max_gate_frac``
        shapes the fit, not the inlier fraction (capped, a close track's few points fell below
        ``min_inlier_fraction`` and it was lost)."""
        r = norm3(q - p)
        keep = inside & (r < _gate(r[inside], self.cfg, self.cfg.max_gate_m))
        frac = float(np.mean(keep))
        rms = float(np.sqrt(np.mean(r[keep] ** 2))) if keep.any() else float("inf")
        T = se3.invert(T_target_cam)
        if frac < self.cfg.min_inlier_fraction:
            status, reason = Status.REJECTED, f"inlier fraction {frac:.2f} below {self.cfg.min_inlier_fraction}"
        else:
            status, reason = Status.OK, ""
        return PoseResult(
            status=status,
            reason=reason,
            confidence=frac,
            stage_ms=t.ms,
            T_cam_target=T,
            rms_m=rms,
            inlier_fraction=frac,
            iterations=iterations,
        )


def _moved(T_target_cam: np.ndarray, p_cam: np.ndarray) -> np.ndarray:
    """The points (N, 3) moved by each of K poses (K, 4, 4): (K, N, 3)."""
    return p_cam @ np.transpose(T_target_cam[:, :3, :3], (0, 2, 1)) + T_target_cam[:, None, :3, 3]


def _gate_rows(r: np.ndarray, inside: np.ndarray, cfg: GridICPConfig, hi: float) -> np.ndarray:
    """``_gate`` of each row of residuals (K, N) over its inside points: (K,)."""
    m = np.count_nonzero(inside, axis=1)
    rows = np.arange(len(r))
    mid = np.minimum(m // 2, r.shape[1] - 1)
    med = np.sort(np.where(inside, r, np.inf), axis=1)[rows, mid]
    mad = np.sort(np.where(inside, np.abs(r - med[:, None]), np.inf), axis=1)[rows, mid]
    gate = np.minimum(np.maximum(med + cfg.gate_k * 1.4826 * mad, cfg.min_gate_m), hi)  # clip, cheaper
    return np.where(m > 0, gate, hi)


def _gate(r: np.ndarray, cfg: GridICPConfig, hi: float) -> float:
    """median + k * 1.4826 * MAD of the residuals, clipped to [min_gate_m, hi] (``hi`` where none)."""
    if len(r) == 0:
        return hi
    med = _median(r)
    mad = _median(np.abs(r - med))
    return float(np.clip(med + cfg.gate_k * 1.4826 * mad, cfg.min_gate_m, hi))


def _median(x: np.ndarray) -> float:
    """Median by partition (the upper middle for even sizes; cheaper than np.median)."""
    k = len(x) // 2
    return float(np.partition(x, k)[k])
