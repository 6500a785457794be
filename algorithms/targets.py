"""Short range (paper section 4.5): monocular pose of the visual target beside the grapple fixture.

Per frame: (1) dots searched in windows around their predicted positions (the whole image when
there is no prediction), (2) centroids corrected for the perspective bias of ellipse centres,
(3) identification against the asymmetric layout, (4) closed-form planar pose (IPPE, or SQPnP)
inside RANSAC or LMedS, refined by Levenberg-Marquardt, the two-fold planar ambiguity resolved
with the prediction, (5) a constant-velocity tracker predicts the next pose and sizes the windows.
"""

from __future__ import annotations

import itertools
from typing import ClassVar

import cv2
import numpy as np
from pydantic import Field

from algorithms.base import TARGETS, ComponentConfig, StageTimer
from algorithms.imageops import image_problem
from algorithms.predictors import ConstantVelocityConfig, ConstantVelocityPredictor, alpha_filter
from algorithms.target_detect import blobs, blobs_multilevel, highpass, identify_in_clutter
from algorithms.target_stereo import joint_refine
from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.estimates import Status, TargetResult
from harness.core.types import TargetModel


class _LogImage:
    """An 8-bit view of a DN image, log(1 + DN / knee) scaled to 255, converted on slicing (windows
    cost only their own pixels)."""

    _luts: ClassVar[dict[tuple[int, float], np.ndarray]] = {}

    def __init__(self, image: np.ndarray, bit_depth: int, knee_dn: float):
        key = (bit_depth, knee_dn)
        if key not in self._luts:
            dn = np.arange(2**bit_depth, dtype=float)
            self._luts[key] = np.round(255 * np.log1p(dn / knee_dn) / np.log1p(dn[-1] / knee_dn)).astype(np.uint8)
        self.lut, self.image, self.shape = self._luts[key], image, image.shape

    def __getitem__(self, idx) -> np.ndarray:
        return self.lut[self.image[idx]]


class DotTrackerConfig(ComponentConfig):
    solver: str = Field("ippe", pattern="^(ippe|sqpnp)$")
    robust: str = Field("ransac", pattern="^(ransac|lmeds)$")
    inlier_px: float = Field(1.5, gt=0, description="RANSAC reprojection threshold")
    min_dots: int = Field(4, ge=4)
    window_factor: float = Field(3.0, gt=1, description="window half-size in predicted dot radii")
    window_margin_px: int = Field(6, ge=0)
    max_lost: int = Field(3, ge=1, description="frames without a pose before a full-image search")
    hint_gate_deg: float = Field(
        0.0,
        ge=0,
        description="a first pose (no track yet) further than this from the hint is rejected unless the right "
        "camera confirms it (at least half of the dots it should see, and 3, where the pose puts them): a pose "
        "from glints elsewhere cannot overrule medium range, a confirmed one still can (0: off)",
    )
    hint_windows: bool = Field(
        False,
        description="with a hint (medium range's pose) and no track: windows where the hint puts each dot first, "
        "before the search of the hint's region and the whole image",
    )
    bias_correction: bool = Field(True, description="correct ellipse centres for perspective")
    max_subsets: int = Field(35, ge=1, description="4-dot subsets tried by the robust solver")
    highpass_px: int = Field(129, ge=3, description="local-mean box for the full-image search")
    filter_alpha: float = Field(0.35, gt=0, le=1, description="1: raw measurements; lower: smoother")
    filter_gate: float = Field(0.05, gt=0, description="innovation (fraction of range) that resets the filter")
    filter_warmup: int = Field(
        2, ge=1, description="measurements passed raw after a reset, so that the filter starts with a measured velocity"
    )
    stereo: bool = Field(True, description="refine with the right camera's dots where it sees them")
    log_knee_dn: float = Field(8.0, gt=0, description="8-bit view: log(1 + DN / knee), so dim dots keep contrast")
    sd_floor_px: float = Field(
        0.1, gt=0, description="the pixel noise the pose's rotation_sd_deg assumes at least (the fit's RMS above it)"
    )


@TARGETS.register("dots")
class DotTracker:
    """Windowed dot tracking with full-image acquisition, for the left (end-effector) camera."""

    Config = DotTrackerConfig

    def __init__(
        self,
        config: DotTrackerConfig,
        model: TargetModel,
        intrinsics: CameraIntrinsics,
        rig: StereoRig | None = None,
    ):
        self.cfg = config
        self.rig = rig if config.stereo else None
        self.K = intrinsics.K
        self.dist = np.asarray(intrinsics.dist, float)
        self.intr = intrinsics
        vt = model.visual_target
        self.T_target_vt = vt.T_target_vt
        self.dots_vt = vt.dots_vt_m
        self.radius_m = float(vt.dot_radii_m[0])
        self.predictor = ConstantVelocityPredictor(ConstantVelocityConfig(smoothing=0.3))
        self.lost = 0
        self._circle = np.stack(
            [
                np.cos(a) * self.radius_m * np.array([1, 0, 0]) + np.sin(a) * self.radius_m * np.array([0, 1, 0])
                for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)
            ]
        )

    def reset(self) -> None:
        self.predictor.reset()
        self.lost = 0

    # ---- the frame --------------------------------------------------------------------------
    def step(
        self,
        image: np.ndarray,
        bit_depth: int,
        t_s: float,
        right: np.ndarray | None = None,
        hint: np.ndarray | None = None,
    ) -> TargetResult:
        """One frame. ``hint``: a rough T_cam_target from elsewhere (medium range) that limits the
        full-image search to where the target should be."""
        t = StageTimer()
        problem = image_problem(image, bit_depth)
        if problem:
            return self._fail(Status.NO_ESTIMATE, problem, t)
        img8 = _LogImage(image, bit_depth, self.cfg.log_knee_dn)  # dim dots and bright glints in 8 bits
        T_pred = self.predictor.predict(t_s) if self.lost < self.cfg.max_lost else None
        with t("detect"):  # 1-3. windows around predicted dots, or a full-image search
            if T_pred is not None:
                ids, uv, rad = self._detect_windows(img8, T_pred)
            else:
                ids, uv, rad = self._detect_hinted(img8, image, hint)
                if len(ids) < self.cfg.min_dots and hint is not None:  # the hint may be wrong: whole image
                    ids, uv, rad = self._detect_full(img8)
        if len(ids) < self.cfg.min_dots:
            return self._fail(Status.NO_ESTIMATE, f"{len(ids)} dots found (need {self.cfg.min_dots})", t)
        with t("centroid"):  # sub-pixel centroids on the linear DN image, local background removed
            uv = self._refine_centroids(image, uv, ids, T_pred)
        with t("pose"):  # 4. closed-form pose inside RANSAC / LMedS, LM refinement
            T, inl, err = self._robust_pose(ids, uv, T_pred)
            if T is not None and self.cfg.bias_correction:
                uv_c = uv - self._ellipse_bias(T, ids)
                T, inl, err = self._robust_pose(ids, uv_c, T)
        if T is None or inl.sum() < self.cfg.min_dots:
            return self._fail(Status.REJECTED, "no consistent pose from the dots", t)
        uv_fit = uv_c if self.cfg.bias_correction else uv
        size = self._size_ratio(T, ids[inl], rad[inl])
        if not 0.5 < size < 2.0:  # the dots' apparent size says another range than the pose
            return self._fail(Status.REJECTED, f"dots {size:.2f}x the size the pose predicts", t)
        if right is not None and self.rig is not None:
            with t("stereo"):  # 5. the right camera's dots: which planar solution, then one joint fit
                cands = self._planar_candidates(T, ids[inl], uv_fit[inl])
                T, n_seen, n_expected = self._stereo(cands, ids[inl], uv_fit[inl], right, bit_depth)
            if n_expected >= 4 and n_seen < 3:
                why = f"the right camera sees {n_seen} of {n_expected} dots where the pose puts them"
                return self._fail(Status.REJECTED, why, t)
            off = self._off_hint_deg(T, hint) if T_pred is None else 0.0
            confirmed = n_seen >= max(3, (n_expected + 1) // 2)
            if not confirmed and off > self.cfg.hint_gate_deg > 0:
                why = f"a first pose {off:.0f} deg from the hint that the right camera does not confirm"
                return self._fail(Status.REJECTED, why, t)
        self.lost = 0
        T = self._filter(T, T_pred)
        self.predictor.update(t_s, T)  # 6. velocity tracker
        conf = float(inl.mean()) * float(np.exp(-err / (2 * self.cfg.inlier_px)))
        sd = rotation_sd_deg(self.intr, T @ self.T_target_vt, self.dots_vt[ids[inl]], max(err, self.cfg.sd_floor_px))
        return TargetResult(
            rot_sd_deg=sd,
            status=Status.OK,
            confidence=conf,
            stage_ms=t.ms,
            T_cam_target=T,
            reproj_rms_px=err,
            inlier_fraction=float(inl.mean()),
            n_dots=int(inl.sum()),
        )

    @staticmethod
    def _off_hint_deg(T_cam_target: np.ndarray, hint: np.ndarray | None) -> float:
        """The rotation (deg) between a pose and the hint (0 without one)."""
        return 0.0 if hint is None else se3.rotation_angle_deg(T_cam_target[:3, :3].T @ hint[:3, :3])

    def _size_ratio(self, T_cam_target: np.ndarray, ids: np.ndarray, rad_px: np.ndarray) -> float:
        """Median over dots of the blob's radius (px, from its area) over the radius the pose
        predicts: 0.96-1.12 (0.1-99.9th percentile) over 1319 accepted poses on 40 rendered gate
        sequences; a pose at another range (wrong four-dot fits put the target 100-676 m away at
        1.4 m) is off by the ratio of ranges."""
        _, r_pred = self.project_dots(T_cam_target)
        return float(np.median(rad_px / np.maximum(r_pred[ids], 1e-6)))

    def _planar_candidates(self, T_cam_target: np.ndarray, ids: np.ndarray, uv: np.ndarray) -> list[np.ndarray]:
        """The pose and the other solution of the planar two-fold ambiguity (IPPE on the inliers,
        LM-refined), where it fits the left image nearly as well (RMS under 2x + 0.5 px): at 2.4 m
        left-only poses came out 17-29 deg off on rendered gate frames; the right camera decides."""
        obj, img = self.dots_vt[ids].astype(np.float64), uv.astype(np.float64)
        T_vt = T_cam_target @ self.T_target_vt
        rms0 = float(np.sqrt(np.mean(self._reproj(T_vt, ids, uv) ** 2)))
        out = [T_cam_target]
        for T0 in self._solve(obj, img):
            T1 = self._lm(obj, img, T0)
            far = se3.rotation_angle_deg(T1[:3, :3].T @ T_vt[:3, :3]) > 2.0
            rms = float(np.sqrt(np.mean(self._reproj(T1, ids, uv) ** 2)))
            if (
                far
                and rms < 2.0 * rms0 + 0.5
                and all(se3.rotation_angle_deg(T1[:3, :3].T @ (c @ self.T_target_vt)[:3, :3]) > 2.0 for c in out)
            ):
                out.append(T1 @ se3.invert(self.T_target_vt))
        return out

    def _lm(self, obj: np.ndarray, img: np.ndarray, T0: np.ndarray) -> np.ndarray:
        r = cv2.Rodrigues(T0[:3, :3])[0].reshape(3, 1)
        tv = T0[:3, 3].reshape(3, 1).copy()
        r, tv = cv2.solvePnPRefineLM(obj, img, self.K, self.dist, r, tv)
        return se3.make_T(cv2.Rodrigues(r)[0], tv.ravel())

    def _stereo(
        self, cands: list[np.ndarray], ids: np.ndarray, uv_l: np.ndarray, right: np.ndarray, bit_depth: int
    ) -> tuple[np.ndarray, int, int]:
        """Each candidate's dots looked for in the right image where it puts them; the candidate the
        right camera confirms best (most dots within a radius of the prediction, then the lower joint
        RMS), refined in one fit of both cameras. Returns (T_cam_target, dots confirmed, dots the
        right camera should see)."""
        img_r = _LogImage(right, bit_depth, self.cfg.log_knee_dn)
        T_right_left = se3.invert(self.rig.T_left_right)
        best = None
        for T in cands:
            T_rt = T_right_left @ T
            uv_pred, r_px = _project(self.rig.right, T_rt @ self.T_target_vt, self.dots_vt, self.radius_m)
            ids_r, uv_r, _ = _window_blobs(img_r, uv_pred, r_px, self.cfg)
            n_expected = int(np.count_nonzero(_in_view(uv_pred, r_px, self.rig.right, self.cfg)))
            if len(ids_r):
                uv_r = _refine(right, uv_r, r_px[ids_r])
                near = np.linalg.norm(uv_r - uv_pred[ids_r], axis=1) < np.maximum(r_px[ids_r], 2 * self.cfg.inlier_px)
                ids_r, uv_r = ids_r[near], uv_r[near]
            T_out, rms = T, np.inf
            if len(ids_r) >= 4:
                uv_r = uv_r - self._bias_in(self.rig.right, T_rt, ids_r) if self.cfg.bias_correction else uv_r
                args = (self.dots_vt, ids, uv_l, ids_r, uv_r, self.intr, self.rig.right, T_right_left)
                T_vt, rms = joint_refine(T @ self.T_target_vt, *args)
                if rms < 2 * self.cfg.inlier_px:
                    T_out = T_vt @ se3.invert(self.T_target_vt)
            key = (len(ids_r), -rms)
            if best is None or key > best[0]:
                best = (key, T_out, len(ids_r), n_expected)
        return best[1], best[2], best[3]

    def _filter(self, T_meas: np.ndarray, T_pred: np.ndarray | None) -> np.ndarray:
        """Alpha filter about the constant-velocity prediction (with the predictor's velocity update,
        an alpha-beta tracker): noise shrinks by sqrt(alpha / (2 - alpha)); a jump beyond the gate
        resets to the measurement. The first ``filter_warmup`` measurements after a reset pass raw:
        filtered from a prediction at rest, a track that starts while the target approaches lagged
        by up to 6 cm at 2.9 m (full_approach, 6.7 cm per frame), where the raw poses were within 1 cm."""
        if T_pred is None or self.predictor.n_updates < self.cfg.filter_warmup:
            return T_meas
        gate_m = self.cfg.filter_gate * np.linalg.norm(T_meas[:3, 3])
        return alpha_filter(T_meas, T_pred, self.cfg.filter_alpha, gate_m, 5.0)

    def _fail(self, status: Status, reason: str, t: StageTimer) -> TargetResult:
        self.lost += 1
        return TargetResult(status=status, reason=reason, stage_ms=t.ms)

    # ---- detection --------------------------------------------------------------------------
    def project_dots(self, T_cam_target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted dot centres (N, 2) and their radii in pixels (N,)."""
        return _project(self.intr, T_cam_target @ self.T_target_vt, self.dots_vt, self.radius_m)

    def _detect_windows(self, img8: _LogImage, T_pred: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        uv_pred, r_px = self.project_dots(T_pred)
        return _window_blobs(img8, uv_pred, r_px, self.cfg)

    def _detect_hinted(
        self, img8: _LogImage, image: np.ndarray, hint: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The first detection: with ``hint_windows``, windows where the hint puts each dot, kept
        where the dots found there give one consistent pose; otherwise (or where they do not) the
        search of the region where the hint puts the target (``_detect_full``)."""
        if hint is not None and self.cfg.hint_windows:
            ids, uv, rad = self._detect_windows(img8, hint)
            if len(ids) >= self.cfg.min_dots:
                _, inl, _ = self._robust_pose(ids, self._refine_centroids(image, uv, ids, hint), None)
                if inl.sum() >= self.cfg.min_dots:
                    return ids, uv, rad
        return self._detect_full(img8, hint)

    def _detect_full(
        self, img8: _LogImage, hint: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Dot index (M,), centre (M, 2) and radius (M,) px of the dots found in the whole image (or
        in the region where ``hint`` puts the target)."""
        u0, v0, u1, v1 = 0, 0, img8.shape[1], img8.shape[0]
        if hint is not None:  # a region of interest around where the hint puts the dots
            uvh, _ = self.project_dots(hint)
            c, ext = uvh.mean(axis=0), np.ptp(uvh, axis=0).max()
            h = int(max(1.5 * ext, 40))
            u0, v0 = max(int(c[0]) - h, 0), max(int(c[1]) - h, 0)
            u1, v1 = min(int(c[0]) + h, img8.shape[1]), min(int(c[1]) + h, img8.shape[0])
            if u1 - u0 < 16 or v1 - v0 < 16:
                return np.zeros(0, int), np.zeros((0, 2)), np.zeros(0)
        crop = img8[v0:v1, u0:u1]
        uv, rad = blobs_multilevel(highpass(crop, min(self.cfg.highpass_px, 2 * (min(crop.shape) // 2) - 1)))
        dot_idx, blob_idx = identify_in_clutter(uv, rad, self.dots_vt[:, :2], self.radius_m)
        return dot_idx, uv[blob_idx] + [u0, v0], rad[blob_idx]

    def _refine_centroids(self, image: np.ndarray, uv: np.ndarray, ids: np.ndarray, T_pred) -> np.ndarray:
        """Sub-pixel centroids (``_refine``); radii from the prediction, or from the layout's scale."""
        if T_pred is not None:
            r_px = self.project_dots(T_pred)[1][ids]
        else:
            spread = np.ptp(uv, axis=0).max() / max(np.ptp(self.dots_vt[ids, :2], axis=0).max(), 1e-9)
            r_px = np.full(len(ids), spread * self.radius_m)
        return _refine(image, uv, r_px)

    def _ellipse_bias(self, T_cam_target: np.ndarray, ids: np.ndarray) -> np.ndarray:
        return self._bias_in(self.intr, T_cam_target, ids)

    def _bias_in(self, intr: CameraIntrinsics, T_cam_target: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """Image offset (M, 2) between the centroid of each projected disc and the projection of
        its centre (the perspective bias of ellipse centres), from the current pose."""
        T = T_cam_target @ self.T_target_vt
        rim = self.dots_vt[ids][:, None, :] + self._circle[None]  # (M, 24, 3) in the vt frame
        uv = intr.project(se3.transform_points(T, rim.reshape(-1, 3))).reshape(len(ids), -1, 2)
        x, y = uv[..., 0], uv[..., 1]
        x1, y1 = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
        cross = x * y1 - x1 * y
        A = cross.sum(axis=1) / 2
        cx = ((x + x1) * cross).sum(axis=1) / (6 * A)
        cy = ((y + y1) * cross).sum(axis=1) / (6 * A)
        centre = intr.project(se3.transform_points(T, self.dots_vt[ids]))
        return np.column_stack([cx, cy]) - centre

    # ---- pose -------------------------------------------------------------------------------
    def _solve(self, obj: np.ndarray, img: np.ndarray) -> list[np.ndarray]:
        flag = cv2.SOLVEPNP_IPPE if self.cfg.solver == "ippe" else cv2.SOLVEPNP_SQPNP
        try:
            n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, self.K, self.dist, flags=flag)
        except cv2.error:
            return []
        return [se3.make_T(cv2.Rodrigues(r)[0], t.ravel()) for r, t in zip(rvecs[:n], tvecs[:n], strict=True)]

    def _reproj(self, T_cam_vt: np.ndarray, ids: np.ndarray, uv: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self.intr.project(se3.transform_points(T_cam_vt, self.dots_vt[ids])) - uv, axis=1)

    def _robust_pose(self, ids, uv, T_pred):
        """Best T_cam_target over 4-dot subsets (RANSAC: most inliers; LMedS: least median), then
        LM on the inliers. The planar two-fold ambiguity: the solution nearest the prediction."""
        obj = self.dots_vt[ids].astype(np.float64)
        subsets = list(itertools.combinations(range(len(ids)), 4))[: self.cfg.max_subsets]
        T_vt_pred = None if T_pred is None else T_pred @ self.T_target_vt
        best = (np.inf, None)
        for s in subsets:
            s = list(s)
            for T in self._disambiguate(self._solve(obj[s], uv[s].astype(np.float64)), T_vt_pred):
                e = self._reproj(T, ids, uv)
                if self.cfg.robust == "ransac":  # most inliers, ties to the smaller median error
                    n_in = np.count_nonzero(e < self.cfg.inlier_px)
                    cost = -n_in + min(float(np.median(e)), 1e3) * 1e-6
                else:  # LMedS: the least median of squared errors
                    cost = float(np.median(e**2))
                if cost < best[0]:
                    best = (cost, T)
            if self.cfg.robust == "ransac" and best[0] < -len(ids) + 0.5:
                break  # every dot agrees already
        T = best[1]
        if T is None:
            return None, np.zeros(len(ids), bool), np.inf
        e = self._reproj(T, ids, uv)
        thr = self.cfg.inlier_px if self.cfg.robust == "ransac" else max(2.5 * 1.4826 * np.sqrt(best[0]), 0.3)
        inl = e < thr
        if inl.sum() >= 4:  # both planar solutions on all inliers, each refined; keep the better
            T = self._refine_best(obj[inl], uv[inl].astype(np.float64), T, T_vt_pred)
            e = self._reproj(T, ids, uv)
            inl = e < thr
        err = float(np.sqrt(np.mean(e[inl] ** 2))) if inl.any() else np.inf
        return T @ se3.invert(self.T_target_vt), inl, err

    def _refine_best(self, obj, img, T_seed, T_vt_pred):
        """LM from the seed and from both IPPE solutions; the lowest RMS wins, or with a prediction
        the candidate nearest to it among those within 1.5x the lowest RMS."""
        cands = []
        for T0 in [T_seed, *self._solve(obj, img)]:
            T = self._lm(obj, img, T0)
            pr = self.intr.project(se3.transform_points(T, obj))
            cands.append((float(np.sqrt(np.mean(np.sum((pr - img) ** 2, axis=1)))), T))
        low = min(c[0] for c in cands)
        if T_vt_pred is None:
            return min(cands, key=lambda c: c[0])[1]
        ok = [c for c in cands if c[0] <= 1.5 * low + 1e-6]
        return min(ok, key=lambda c: se3.rotation_angle_deg(c[1][:3, :3].T @ T_vt_pred[:3, :3]))[1]

    @staticmethod
    def _disambiguate(sols: list[np.ndarray], T_vt_pred: np.ndarray | None) -> list[np.ndarray]:
        """With a prediction keep the solution nearest to it; otherwise try both."""
        if T_vt_pred is None or len(sols) < 2:
            return sols
        d = [se3.rotation_angle_deg(T[:3, :3].T @ T_vt_pred[:3, :3]) for T in sols]
        return [sols[int(np.argmin(d))]]


def rotation_sd_deg(
    intr: CameraIntrinsics, T_cam_vt: np.ndarray, dots_vt: np.ndarray, sigma_px: float, step: float = 1e-6
) -> float:
    """The pose's rotation standard deviation (deg, along its worst axis) from the dots' projections
    alone: ``sigma_px`` (pixel noise per coordinate) times the rotation block of ``(J^T J)^-1``, J the
    (2N, 6) derivative of the N dots' pixels (``dots_vt`` (N, 3), target frame) with respect to a
    twist of ``T_cam_vt`` (rotation vector, then translation, camera frame), by central differences.
    A small planar pattern seen head-on holds its tilt weakly (the first-order Gauss-Newton covariance,
    e.g. Hartley and Zisserman, ch. 5)."""
    J = np.zeros((2 * len(dots_vt), 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = step
        plus = se3.make_T(se3.so3_exp(d[:3]), d[3:]) @ T_cam_vt
        minus = se3.make_T(se3.so3_exp(-d[:3]), -d[3:]) @ T_cam_vt
        diff = intr.project(se3.transform_points(plus, dots_vt)) - intr.project(se3.transform_points(minus, dots_vt))
        J[:, k] = diff.ravel() / (2 * step)
    info = J.T @ J
    if np.linalg.cond(info) > 1e15:
        return float("inf")
    cov_rot = sigma_px**2 * np.linalg.inv(info)[:3, :3]
    return float(np.degrees(np.sqrt(np.max(np.linalg.eigvalsh(cov_rot)))))


def _project(intr: CameraIntrinsics, T_cam_vt: np.ndarray, dots_vt: np.ndarray, radius_m: float):
    p = se3.transform_points(T_cam_vt, dots_vt)
    return intr.project(p), intr.fx_px * radius_m / np.maximum(p[:, 2], 1e-3)


def _in_view(uv_pred: np.ndarray, r_px: np.ndarray, intr: CameraIntrinsics, cfg: DotTrackerConfig) -> np.ndarray:
    """Which predicted dots (N,) have their whole search window inside the image."""
    h = np.ceil(cfg.window_factor * r_px + cfg.window_margin_px)
    u, v = uv_pred[:, 0], uv_pred[:, 1]
    return (u - h >= 0) & (v - h >= 0) & (u + h + 1 <= intr.width_px) & (v + h + 1 <= intr.height_px)


def _window_blobs(img8: _LogImage, uv_pred: np.ndarray, r_px: np.ndarray, cfg: DotTrackerConfig):
    """In a window around each predicted dot, the blob nearest the prediction: dot index (M,),
    centre (M, 2) and radius (M,) px."""
    H, W = img8.shape
    ids, out, rad = [], [], []
    for k, ((u, v), r) in enumerate(zip(uv_pred, r_px, strict=True)):
        h = int(np.ceil(cfg.window_factor * r + cfg.window_margin_px))
        u0, v0, u1, v1 = int(u) - h, int(v) - h, int(u) + h + 1, int(v) + h + 1
        if u0 < 0 or v0 < 0 or u1 > W or v1 > H:
            continue  # out of view
        c, cr = blobs(img8[v0:v1, u0:u1], (u0, v0), min_area=max(3, int(0.2 * np.pi * r * r)))
        if len(c) == 0:
            continue
        j = int(np.argmin(np.linalg.norm(c - [u, v], axis=1)))
        ids.append(k)
        out.append(c[j])
        rad.append(cr[j])
    return np.array(ids, int), np.array(out).reshape(-1, 2), np.array(rad, float)


def _refine(image: np.ndarray, uv: np.ndarray, r_px: np.ndarray) -> np.ndarray:
    """Intensity-weighted centroid over a disc of 1.6 radii on the linear DN image, the median of
    the ring out to 2.4 radii taken as background."""
    H, W = image.shape
    out = uv.copy()
    for k, ((u, v), r) in enumerate(zip(uv, r_px, strict=True)):
        R = int(np.ceil(2.4 * r)) + 1
        u0, v0 = round(u) - R, round(v) - R
        if u0 < 0 or v0 < 0 or u0 + 2 * R + 1 > W or v0 + 2 * R + 1 > H:
            continue
        win = image[v0 : v0 + 2 * R + 1, u0 : u0 + 2 * R + 1].astype(float)
        yy, xx = np.mgrid[v0 : v0 + 2 * R + 1, u0 : u0 + 2 * R + 1]
        d = np.hypot(xx - u, yy - v)
        ring = (d > 1.6 * r) & (d < 2.4 * r)
        bg = np.median(win[ring]) if ring.any() else 0.0
        w = np.where(d <= 1.6 * r, np.maximum(win - bg, 0.0), 0.0)
        if w.sum() > 0:
            out[k] = (w * xx).sum() / w.sum(), (w * yy).sum() / w.sum()
    return out
