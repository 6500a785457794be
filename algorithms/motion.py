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
from algorithms.registration import kabsch
from harness.core import se3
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
    max_speed_mps: float = Field(1.0, gt=0, description="'safe to approach' limits")
    max_rate_dps: float = Field(3.0, gt=0)
    max_accumulated: int = Field(8000, ge=100)
    seed: int = Field(0, description="seed of the sampling's numpy Generator")


@MOTION.register("rigid_3d")
class RigidMotion:
    Config = RigidMotionConfig

    def __init__(self, config: RigidMotionConfig):
        self.cfg = config
        self.rng = np.random.default_rng(config.seed)
        self.reset()

    def reset(self) -> None:
        self.prev: tuple[StereoFrame, SparseCloud, np.ndarray] | None = None
        self.points = np.zeros((0, 3))
        self.n_frames = 0

    def update(self, frame: StereoFrame, cloud: SparseCloud) -> MotionResult:
        t = StageTimer()
        if not cloud.ok or len(cloud) < MIN_MATCHES:
            self.reset()
            return MotionResult(Status.NO_ESTIMATE, cloud.reason or "too few stereo points", stage_ms=t.ms)
        right8 = to_uint8(frame.right, robust_max(frame.right))
        if self.prev is None:
            self._start(frame, cloud, right8)
            return MotionResult(
                Status.NO_ESTIMATE,
                "first frame: no motion yet",
                stage_ms=t.ms,
                n_frames=1,
                points_cam_m=self.points.copy(),
            )
        prev_frame, prev_cloud, prev8 = self.prev
        with t("match"):  # 1. right-image features across the pairs, with 3D in both
            i_prev, i_cur = self._match(prev8, right8, prev_cloud, cloud)
        with t("rigidity"):  # 2. prune false matches by rigidity
            keep = _rigid_subset(prev_cloud.points_cam_m[i_prev], cloud.points_cam_m[i_cur], self.cfg)
            i_prev, i_cur = i_prev[keep], i_cur[keep]
        if len(i_prev) < MIN_MATCHES:
            self._start(frame, cloud, right8)
            return MotionResult(
                Status.NO_ESTIMATE, f"only {len(i_prev)} rigid matches", stage_ms=t.ms, n_matches=len(i_prev)
            )
        with t("robust_fit"):  # 3. rigid motion with true scale, RANSAC or LMedS
            A, B = prev_cloud.points_cam_m[i_prev], cloud.points_cam_m[i_cur]
            T, inl = self._robust(A, B)
        dt = frame.t_s - prev_frame.t_s
        with t("accumulate"):  # 4. the target's points, carried into the current frame
            c_prev = self.points.mean(axis=0)
            self.points = np.vstack([se3.transform_points(T, self.points), cloud.points_cam_m])
            if len(self.points) > self.cfg.max_accumulated:
                self.points = self.points[-self.cfg.max_accumulated :]
        self.n_frames += 1
        self.prev = (frame, cloud, right8)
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

    def _start(self, frame: StereoFrame, cloud: SparseCloud, right8: np.ndarray) -> None:
        self.prev = (frame, cloud, right8)
        self.points = cloud.points_cam_m.copy()
        self.n_frames = 1

    def _match(self, prev8, cur8, prev_cloud: SparseCloud, cloud: SparseCloud) -> tuple[np.ndarray, np.ndarray]:
        from scipy.spatial import cKDTree

        p0 = prev_cloud.uv_right.astype(np.float32).reshape(-1, 1, 2)
        p1, st, _ = cv2.calcOpticalFlowPyrLK(prev8, cur8, p0, None, winSize=(15, 15), maxLevel=3)
        ok = st.ravel() == 1
        d, j = cKDTree(cloud.uv_right).query(p1.reshape(-1, 2)[ok], distance_upper_bound=self.cfg.match_px)
        good = np.isfinite(d)
        return np.flatnonzero(ok)[good], j[good]

    def _robust(self, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.maximum(A[:, 2], 0.1)
        thr = self.cfg.inlier_m * (z / 10.0) ** 2 + 1e-3  # stereo depth error grows with range^2
        best_T, best_cost, best_inl = np.eye(4), np.inf, np.zeros(len(A), bool)
        for _ in range(self.cfg.iterations):
            s = self.rng.choice(len(A), 3, replace=False)
            T = kabsch(A[s], B[s])
            r = np.linalg.norm(se3.transform_points(T, A) - B, axis=1)
            if self.cfg.estimator == "ransac":
                inl = r < thr
                cost = -np.count_nonzero(inl)
            else:  # LMedS: the median of the squared (range-normalised) residuals
                cost = float(np.median((r / thr) ** 2))
                inl = r < 2.5 * 1.4826 * np.sqrt(cost) * thr
            if cost < best_cost:
                best_T, best_cost, best_inl = T, cost, inl
        if np.count_nonzero(best_inl) >= 3:
            best_T = kabsch(A[best_inl], B[best_inl])
        return best_T, best_inl


def _rigid_subset(A: np.ndarray, B: np.ndarray, cfg: RigidMotionConfig, max_n: int = 400) -> np.ndarray:
    """Mask of matches whose pairwise distances agree in both frames with most others."""
    n = len(A)
    if n < 3:
        return np.ones(n, bool)
    idx = np.linspace(0, n - 1, min(n, max_n)).astype(int)
    DA = np.linalg.norm(A[idx, None] - A[None, idx], axis=2)
    DB = np.linalg.norm(B[idx, None] - B[None, idx], axis=2)
    z = A[idx, 2]
    tol = cfg.rigidity_abs_m + cfg.rigidity_rel * DA + 0.002 * (z[:, None] ** 2 + z[None, :] ** 2) / 10
    votes = (np.abs(DA - DB) < tol).mean(axis=1)
    ref = np.median(votes)
    # every match votes against the sample; keep those that agree with at least half as many as the median one
    da = np.linalg.norm(A[:, None] - A[None, idx], axis=2)
    db = np.linalg.norm(B[:, None] - B[None, idx], axis=2)
    tol_all = cfg.rigidity_abs_m + cfg.rigidity_rel * da + 0.002 * (A[:, 2:3] ** 2 + z[None, :] ** 2) / 10
    good_ref = votes >= 0.5 * ref
    v_all = ((np.abs(da - db) < tol_all) & good_ref[None]).mean(axis=1) / max(good_ref.mean(), 1e-9)
    return v_all >= 0.5
