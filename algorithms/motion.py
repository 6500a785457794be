"""Model-free motion estimation (paper section 4.2).

Right-image features of consecutive stereo pairs are matched (pyramidal Lucas-Kanade from the
previous right image), only those with stereo 3D in both pairs are kept, false matches are pruned
by rigidity (pairwise 3D distances must agree), and the rigid motion with true scale comes from
RANSAC or LMedS over 3-point Kabsch fits. The target's 3D points are accumulated across frames in
the current camera frame and its linear and angular velocity checked against configured limits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from pydantic import Field

from algorithms.base import MOTION, ComponentConfig, StageTimer
from algorithms.imageops import robust_max, to_uint8
from algorithms.registration import kabsch, kabsch_triples
from harness.core import se3
from harness.core.camera import StereoRig
from harness.core.estimates import Outcome, SparseCloud, Status
from harness.core.types import StereoFrame

MIN_MATCHES = 10


@dataclass(frozen=True)
class MotionResult(Outcome):
    """``T_cur_prev`` maps points of the previous camera frame into the current one."""

    T_cur_prev: np.ndarray | None = None
    v_mps: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))  # of the points' centroid
    omega_dps: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    safe: bool = False
    n_matches: int = 0
    n_inliers: int = 0
    n_frames: int = 0
    points_cam_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # accumulated, current frame

    @property
    def speed_mps(self) -> float:
        return float(np.linalg.norm(self.v_mps))

    @property
    def rate_dps(self) -> float:
        return float(np.linalg.norm(self.omega_dps))


class RigidMotionConfig(ComponentConfig):
    estimator: str = Field("ransac", pattern="^(ransac|lmeds)$")
    iterations: int = Field(300, ge=10)
    inlier_m: float = Field(0.05, gt=0, description="RANSAC inlier distance at 10 m (scales with range^2)")
    rigidity_rel: float = Field(0.03, gt=0, description="pairwise distance tolerance, relative")
    rigidity_abs_m: float = Field(0.02, ge=0)
    match_px: float = Field(1.5, gt=0, description="tracked feature to stereo feature distance")
    match: str = Field(
        "redetect",
        pattern="^(redetect|follow|redetect_or_follow)$",
        description="redetect: right-image features tracked to the current pair's own stereo points (the seed); "
        "follow: the previous pair's points tracked in both eyes and triangulated again (follow_stereo_points); "
        "redetect_or_follow: redetect, and follow where that leaves under MIN_MATCHES rigid matches",
    )
    max_speed_mps: float = Field(1.0, gt=0, description="'safe to approach' limits")
    max_rate_dps: float = Field(3.0, gt=0)
    max_accumulated: int = Field(8000, ge=100)
    seed: int = Field(0, description="seed of the sampling's numpy Generator")


@MOTION.register("rigid_3d")
class RigidMotion:
    Config = RigidMotionConfig

    def __init__(self, config: RigidMotionConfig, rig: StereoRig | None = None):
        if config.match != "redetect" and rig is None:
            raise ValueError(f"motion.config.match '{config.match}' needs the stereo rig")
        self.cfg, self.rig = config, rig
        self.reset()

    def reset(self) -> None:
        """Forget the previous pair and the accumulated points; the sampling generator starts again from
        its seed, so that a fresh start computes the same whatever ran before it."""
        self.rng = np.random.default_rng(self.cfg.seed)
        self.prev: tuple[StereoFrame, SparseCloud, tuple[np.ndarray, np.ndarray]] | None = None
        self.points = np.zeros((0, 3))
        self.n_frames = 0

    def update(self, frame: StereoFrame, cloud: SparseCloud) -> MotionResult:
        t = StageTimer()
        if not cloud.ok or len(cloud) < MIN_MATCHES:
            self.reset()
            return MotionResult(Status.NO_ESTIMATE, cloud.reason or "too few stereo points", stage_ms=t.ms)
        eyes8 = self._eyes8(frame)
        if self.prev is None:
            self._start(frame, cloud, eyes8)
            return MotionResult(
                Status.NO_ESTIMATE,
                "first frame: no motion yet",
                stage_ms=t.ms,
                n_frames=1,
                points_cam_m=self.points.copy(),
            )
        prev_frame, prev_cloud, prev8 = self.prev
        # 1. features across the pairs, with 3D in both; 2. false matches pruned by rigidity
        i_prev, B = self._rigid_matches(prev8, eyes8, prev_cloud, cloud, self.cfg.match == "follow", t)
        if len(i_prev) < MIN_MATCHES and self.cfg.match == "redetect_or_follow":  # the next pair lacks them
            i_prev, B = self._rigid_matches(prev8, eyes8, prev_cloud, cloud, True, t)
        if len(i_prev) < MIN_MATCHES:
            self._start(frame, cloud, eyes8)
            return MotionResult(
                Status.NO_ESTIMATE, f"only {len(i_prev)} rigid matches", stage_ms=t.ms, n_matches=len(i_prev)
            )
        with t("robust_fit"):  # 3. rigid motion with true scale, RANSAC or LMedS
            T, inl = self._robust(prev_cloud.points_cam_m[i_prev], B)
        dt = frame.t_s - prev_frame.t_s
        with t("accumulate"):  # 4. the target's points, carried into the current frame
            c_prev = self.points.mean(axis=0)
            self.points = np.vstack([se3.transform_points(T, self.points), cloud.points_cam_m])
            if len(self.points) > self.cfg.max_accumulated:
                self.points = self.points[-self.cfg.max_accumulated :]
        self.n_frames += 1
        self.prev = (frame, cloud, eyes8)
        v = (se3.transform_points(T, c_prev[None])[0] - c_prev) / dt if dt > 0 else np.full(3, np.nan)
        w = np.degrees(se3.so3_log(T[:3, :3])) / dt if dt > 0 else np.full(3, np.nan)
        safe = bool(np.linalg.norm(v) <= self.cfg.max_speed_mps and np.linalg.norm(w) <= self.cfg.max_rate_dps)
        conf = float(np.count_nonzero(inl) / len(inl))
        return MotionResult(
            Status.OK,
            "",
            conf,
            t.ms,
            T,
            v,
            w,
            safe,
            len(inl),
            int(np.count_nonzero(inl)),
            self.n_frames,
            self.points.copy(),
        )

    def _eyes8(self, frame: StereoFrame) -> tuple[np.ndarray | None, np.ndarray]:
        """8-bit (left, right) images: the left only where ``match`` follows points in both eyes."""
        left8 = to_uint8(frame.left, robust_max(frame.left)) if self.cfg.match != "redetect" else None
        return left8, to_uint8(frame.right, robust_max(frame.right))

    def _start(self, frame: StereoFrame, cloud: SparseCloud, eyes8) -> None:
        self.prev = (frame, cloud, eyes8)
        self.points = cloud.points_cam_m.copy()
        self.n_frames = 1

    def _rigid_matches(self, prev8, cur8, prev_cloud: SparseCloud, cloud: SparseCloud, follow: bool, t: StageTimer):
        """``_match`` pruned by rigidity (``_rigid_subset``), timed as the stages ``match`` and ``rigidity``."""
        with t("match"):
            i_prev, B = self._match(prev8, cur8, prev_cloud, cloud, follow)
        with t("rigidity"):
            keep = _rigid_subset(prev_cloud.points_cam_m[i_prev], B, self.cfg)
        return i_prev[keep], B[keep]

    def _match(
        self, prev8, cur8, prev_cloud: SparseCloud, cloud: SparseCloud, follow: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """(indices into ``prev_cloud`` (M,), their points in the current camera frame (M, 3)):
        ``follow_stereo_points`` with ``follow``, else right-image features tracked to ``cloud``'s own."""
        if follow:
            return follow_stereo_points(prev8, cur8, prev_cloud, self.rig)
        from scipy.spatial import cKDTree

        p0 = prev_cloud.uv_right.astype(np.float32).reshape(-1, 1, 2)
        p1, st, _ = cv2.calcOpticalFlowPyrLK(prev8[1], cur8[1], p0, None, winSize=(15, 15), maxLevel=3)
        ok = st.ravel() == 1
        d, j = cKDTree(cloud.uv_right).query(p1.reshape(-1, 2)[ok], distance_upper_bound=self.cfg.match_px)
        good = np.isfinite(d)
        return np.flatnonzero(ok)[good], cloud.points_cam_m[j[good]]

    def _robust(self, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return robust_rigid_fit(A, B, self.cfg, self.rng)


def robust_rigid_fit(
    A: np.ndarray, B: np.ndarray, cfg: RigidMotionConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``T`` (4, 4) with B ~ T A (matched points (N, 3), metres) by RANSAC or LMedS (``cfg.estimator``)
    over 3-point Kabsch fits, refitted on the inliers, and the inlier mask (N,); the inlier distance
    grows with range squared, as stereo depth error does. The samples are drawn one at a time, as
    ``robust_rigid_fit_reference`` draws them, and scored in batches of ``RANSAC_BATCH``: the same
    pose (tested), without a Python loop over the hypotheses (the odometry's fit on 500 points: 33 -> 10 ms
    a call under cProfile)."""
    thr = _inlier_distance(A, cfg)
    samples = np.stack([rng.choice(len(A), 3, replace=False) for _ in range(cfg.iterations)])
    costs, bests = [], []
    for b in range(0, len(samples), RANSAC_BATCH):
        Ts = kabsch_triples(A[samples[b : b + RANSAC_BATCH]], B[samples[b : b + RANSAC_BATCH]])
        r = np.linalg.norm(Ts[:, :3, :3] @ A.T + Ts[:, :3, 3:] - B.T[None], axis=1)  # (K, N)
        cost, inl = _ransac_cost(r, thr, cfg.estimator)
        k = int(np.argmin(cost))  # the first of the batch's best, as the loop keeps it
        costs.append(cost[k])
        bests.append((Ts[k], inl[k]))
    best_T, best_inl = bests[int(np.argmin(costs))]
    if np.count_nonzero(best_inl) >= 3:
        best_T = kabsch(A[best_inl], B[best_inl])
    return best_T, best_inl


RANSAC_BATCH = 50  # hypotheses scored at once: (50, N, 3) residuals


def _inlier_distance(A: np.ndarray, cfg: RigidMotionConfig) -> np.ndarray:
    z = np.maximum(A[:, 2], 0.1)
    return cfg.inlier_m * (z / 10.0) ** 2 + 1e-3  # stereo depth error grows with range^2


def _ransac_cost(r: np.ndarray, thr: np.ndarray, estimator: str) -> tuple[np.ndarray, np.ndarray]:
    """(cost (K,), inliers (K, N)) of K hypotheses' residuals r (K, N): RANSAC's count of points
    within ``thr`` (negated), or LMedS' median of the squared range-normalised residuals."""
    if estimator == "ransac":
        inl = r < thr
        return -np.count_nonzero(inl, axis=-1).astype(float), inl
    cost = np.median((r / thr) ** 2, axis=-1)
    return cost, r < 2.5 * 1.4826 * np.sqrt(cost)[..., None] * thr


def robust_rigid_fit_reference(
    A: np.ndarray, B: np.ndarray, cfg: RigidMotionConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``robust_rigid_fit`` one hypothesis at a time (the slow, obvious version)."""
    thr = _inlier_distance(A, cfg)
    best_T, best_cost, best_inl = np.eye(4), np.inf, np.zeros(len(A), bool)
    for _ in range(cfg.iterations):
        s = rng.choice(len(A), 3, replace=False)
        T = kabsch(A[s], B[s])
        cost, inl = _ransac_cost(np.linalg.norm(se3.transform_points(T, A) - B, axis=1), thr, cfg.estimator)
        if cost < best_cost:
            best_T, best_cost, best_inl = T, float(cost), inl
    if np.count_nonzero(best_inl) >= 3:
        best_T = kabsch(A[best_inl], B[best_inl])
    return best_T, best_inl


def _rigid_subset(A: np.ndarray, B: np.ndarray, cfg: RigidMotionConfig, max_n: int = 400) -> np.ndarray:
    """Mask of matches whose pairwise distances agree in both frames with most others."""
    from scipy.spatial.distance import cdist

    n = len(A)
    if n < 3:
        return np.ones(n, bool)
    idx = np.linspace(0, n - 1, min(n, max_n)).astype(int)
    DA, DB = cdist(A[idx], A[idx]), cdist(B[idx], B[idx])
    z = A[idx, 2]
    tol = cfg.rigidity_abs_m + cfg.rigidity_rel * DA + 0.002 * (z[:, None] ** 2 + z[None, :] ** 2) / 10
    votes = (np.abs(DA - DB) < tol).mean(axis=1)
    ref = np.median(votes)
    # every match votes against the sample; keep those that agree with at least half as many as the median one
    da, db = cdist(A, A[idx]), cdist(B, B[idx])
    tol_all = cfg.rigidity_abs_m + cfg.rigidity_rel * da + 0.002 * (A[:, 2:3] ** 2 + z[None, :] ** 2) / 10
    good_ref = votes >= 0.5 * ref
    v_all = ((np.abs(da - db) < tol_all) & good_ref[None]).mean(axis=1) / max(good_ref.mean(), 1e-9)
    return v_all >= 0.5


def follow_stereo_points(
    prev8: tuple[np.ndarray, np.ndarray],
    cur8: tuple[np.ndarray, np.ndarray],
    cloud: SparseCloud,
    rig: StereoRig,
    max_reproj_px: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The previous pair's stereo points followed into the current pair: each point's left and right
    pixels (``cloud.uv_left``, ``uv_right``) tracked by pyramidal Lucas-Kanade in their own eye's
    8-bit images (``prev8``, ``cur8``: (left, right), unrectified), then triangulated again from the
    two new pixels (linear, on undistorted rays). Unlike matching to the current pair's own sparse
    points, this needs no second detection of the same edge pixel: with thousands of edge pixels at
    close range and 2000 points sampled from them, fewer than 10 of 250 tracked points fell within
    1.5 px of a current point on mv_radarsat_vbar_backlit at 4.3-2 m. Returns (indices into
    ``cloud`` (M,), the points in the current left camera frame (M, 3), metres) for the tracks that
    both eyes kept, in front of both cameras, whose point reprojects within ``max_reproj_px`` of
    both new pixels."""
    if not len(cloud):
        return np.zeros(0, dtype=np.intp), np.zeros((0, 3))
    lk = {"winSize": (15, 15), "maxLevel": 3}
    p0, q0 = (cloud.uv_left.astype(np.float32).reshape(-1, 1, 2), cloud.uv_right.astype(np.float32).reshape(-1, 1, 2))
    p1, sl, _ = cv2.calcOpticalFlowPyrLK(prev8[0], cur8[0], p0, None, **lk)
    q1, sr, _ = cv2.calcOpticalFlowPyrLK(prev8[1], cur8[1], q0, None, **lk)
    p1, q1 = p1.reshape(-1, 2).astype(float), q1.reshape(-1, 2).astype(float)
    idx = np.flatnonzero((sl.ravel() == 1) & (sr.ravel() == 1))
    if not len(idx):
        return idx, np.zeros((0, 3))
    xl = cv2.undistortPoints(p1[idx].reshape(-1, 1, 2), rig.left.K, np.asarray(rig.left.dist)).reshape(-1, 2)
    xr = cv2.undistortPoints(q1[idx].reshape(-1, 1, 2), rig.right.K, np.asarray(rig.right.dist)).reshape(-1, 2)
    T_right_left = se3.invert(rig.T_left_right)
    X = cv2.triangulatePoints(np.eye(3, 4), T_right_left[:3], xl.T, xr.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        pts = (X[:3] / X[3]).T
    pr = se3.transform_points(T_right_left, pts)
    ok = np.isfinite(pts).all(axis=1) & (pts[:, 2] > 0) & (pr[:, 2] > 0)
    e_l = np.full(len(idx), np.inf)
    e_r = np.full(len(idx), np.inf)
    e_l[ok] = np.linalg.norm(rig.left.project(pts[ok]) - p1[idx[ok]], axis=1)
    e_r[ok] = np.linalg.norm(rig.right.project(pr[ok]) - q1[idx[ok]], axis=1)
    good = ok & (e_l <= max_reproj_px) & (e_r <= max_reproj_px)
    return idx[good], pts[good]


def _evenly(cloud: SparseCloud, n: int) -> SparseCloud:
    """``cloud`` with at most ``n`` of its points, spread evenly through it (all where n is 0)."""
    if n <= 0 or len(cloud) <= n:
        return cloud
    return cloud.subset(np.unique(np.linspace(0, len(cloud) - 1, n).astype(int)))


class StereoOdometry:
    """The target's rigid motion from one stereo pair to the next during tracking: the previous
    pair's points followed into this one (``follow_stereo_points``), pruned by rigidity and fitted
    by ``robust_rigid_fit`` (the model-free motion stage's settings). ``step`` returns
    ``T_cur_prev`` (4, 4) or None (no previous pair, or fewer than ``MIN_MATCHES`` inliers).
    ``max_points``: at most this many of a pair's points are followed, spread evenly through the
    cloud (0: all); the tracking, pruning and fit all scale with it."""

    def __init__(self, config: RigidMotionConfig, rig: StereoRig, max_points: int = 0):
        self.cfg, self.rig, self.max_points = config, rig, max_points
        self.rng = np.random.default_rng(config.seed)
        self.prev: tuple[tuple[np.ndarray, np.ndarray], SparseCloud] | None = None

    def reset(self) -> None:
        self.prev = None

    def step(self, frame: StereoFrame, cloud: SparseCloud) -> np.ndarray | None:
        cur8 = (to_uint8(frame.left, robust_max(frame.left)), to_uint8(frame.right, robust_max(frame.right)))
        prev, self.prev = self.prev, (cur8, _evenly(cloud, self.max_points))
        if prev is None:
            return None
        idx, pts = follow_stereo_points(prev[0], cur8, prev[1], self.rig)
        if len(idx) < MIN_MATCHES:
            return None
        A = prev[1].points_cam_m[idx]
        keep = _rigid_subset(A, pts, self.cfg)
        if np.count_nonzero(keep) < MIN_MATCHES:
            return None
        T, inl = robust_rigid_fit(A[keep], pts[keep], self.cfg, self.rng)
        return T if np.count_nonzero(inl) >= MIN_MATCHES else None
