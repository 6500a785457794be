"""The medium-range chain (20 m to 2 m): sparse stereo, motion estimation, acquisition, tracking.

Modes follow the seed's Figure 5: ``motion`` (accumulate points and check the motion is safe),
``acquire`` (pose from the model with no prior; retried until confident), ``track`` (ICP from the
predicted pose). Repeated rejected tracks send it back to ``motion``.
"""

from __future__ import annotations

import numpy as np

from algorithms.base import ACQUISITION, MOTION, PREDICTORS, STEREO, TRACKING
from algorithms.components import build
from algorithms.config import VariantSpec
from harness.core import se3
from harness.core.camera import StereoRig
from harness.core.estimates import PoseEstimate, PoseResult, SparseCloud, Status
from harness.core.types import StereoFrame, TargetModel


class MediumRange:
    def __init__(self, variant: VariantSpec, rig: StereoRig, model: TargetModel, cache_dir=None):
        self.v = variant
        self.cfg = variant.medium
        self.stereo = build(STEREO, variant.stereo.name, variant.stereo.config, rig=rig)
        self.motion = build(MOTION, variant.motion.name, variant.motion.config)
        self.tracker = build(TRACKING, variant.tracking.name, variant.tracking.config, model=model, cache_dir=cache_dir)
        self.acquirer = build(
            ACQUISITION,
            variant.acquisition.name,
            variant.acquisition.config,
            model=model,
            icp=self.tracker,
            cache_dir=cache_dir,
            intrinsics=rig.left,
        )
        self.predictor = build(PREDICTORS, variant.predictor.name, variant.predictor.config)
        self.mode = "motion"
        self.lost = 0
        self.motion_unsafe = False
        self.last_cloud: SparseCloud | None = None
        self.prev_t_s: float | None = None

    def reset(self) -> None:
        self.mode, self.lost = "motion", 0
        self.stereo.reset()
        self.motion.reset()
        self.predictor.reset()

    def seed_track(self, t_s: float, T_cam_target: np.ndarray) -> None:
        """Start tracking from a pose known from elsewhere (the short range, on a departure)."""
        self.predictor.reset()
        self.predictor.update(t_s, T_cam_target)
        self.mode, self.lost = "track", 0

    @property
    def tracking(self) -> bool:
        return self.mode == "track"

    def step(self, frame: StereoFrame) -> PoseEstimate:
        est = self._step(frame)
        self.prev_t_s = frame.t_s
        return est

    def _step(self, frame: StereoFrame) -> PoseEstimate:
        ms: dict[str, float] = {}
        # sparse 3D from the stereo pair
        cloud = self.stereo.compute(frame)
        self.last_cloud = cloud
        _add(ms, "stereo", cloud.stage_ms)
        if not cloud.ok:
            return self._estimate(frame, Status.NO_ESTIMATE, ms, reason=f"stereo: {cloud.reason}")
        if self.mode == "track":
            return self._track(frame, cloud, ms)
        # model-free motion: accumulate the target's points, check the motion is safe
        mot = self.motion.update(frame, cloud)
        _add(ms, "motion", mot.stage_ms)
        extras = {"speed_mps": mot.speed_mps, "rate_dps": mot.rate_dps} if mot.ok else {}
        if not mot.ok or mot.n_frames < self.cfg.motion_frames:
            why = mot.reason or f"accumulating ({mot.n_frames}/{self.cfg.motion_frames} frames)"
            return self._estimate(frame, Status.NO_ESTIMATE, ms, reason=f"motion: {why}", extras=extras)
        self.motion_unsafe = not mot.safe
        if self.cfg.require_safe and not mot.safe:
            return self._estimate(
                frame,
                Status.NO_ESTIMATE,
                ms,
                extras=extras,
                reason=f"motion too fast ({mot.speed_mps:.2f} m/s, {mot.rate_dps:.2f} deg/s)",
            )
        # model-based acquisition on the accumulated points; retried until confident
        self.mode = "acquire"
        acq = self.acquirer.acquire(mot.points_cam_m, frame.left)
        _add(ms, "acquisition", acq.stage_ms)
        if not acq.ok:
            return self._estimate(frame, acq.status, ms, reason=f"acquisition: {acq.reason}", conf=acq.confidence)
        # the acquired pose is polished on this frame's cloud before tracking starts
        res = self.tracker.track(cloud, acq.T_cam_target)
        _add(ms, "tracking", res.stage_ms)
        T = res.T_cam_target if res.ok else acq.T_cam_target
        # the predictor starts with the model-free motion's velocity, not at rest
        self.predictor.reset()
        if mot.T_cur_prev is not None and self.prev_t_s is not None:
            self.predictor.update(self.prev_t_s, se3.invert(mot.T_cur_prev) @ T)
        self.predictor.update(frame.t_s, T)
        self.mode, self.lost = "track", 0
        return self._estimate(frame, Status.OK, ms, T, acq.confidence, source="acquisition", res=res)

    def _track(self, frame: StereoFrame, cloud: SparseCloud, ms: dict[str, float]) -> PoseEstimate:
        # predicted pose from the velocity tracker, refined by ICP against the model
        T_pred = self.predictor.predict(frame.t_s)
        res = self.tracker.track(cloud, T_pred)
        _add(ms, "tracking", res.stage_ms)
        why = res.reason
        if res.ok:
            jump = se3.invert(T_pred) @ res.T_cam_target
            dt_m, dr = np.linalg.norm(res.T_cam_target[:3, 3] - T_pred[:3, 3]), se3.rotation_angle_deg(jump[:3, :3])
            if dt_m > self.cfg.max_jump_m or dr > self.cfg.max_jump_deg:
                why = f"jump of {dt_m:.2f} m / {dr:.1f} deg from the prediction"
            else:
                self.lost = 0
                self.predictor.update(frame.t_s, res.T_cam_target)
                return self._estimate(frame, Status.OK, ms, res.T_cam_target, res.confidence, "tracking", res)
        self.lost += 1
        if self.lost >= self.cfg.max_lost:
            self.reset()
            return self._estimate(frame, Status.LOST, ms, reason=f"tracking: {why}; re-acquiring")
        return self._estimate(frame, Status.REJECTED, ms, reason=f"tracking: {why}")

    def _estimate(
        self, frame, status, ms, T=None, conf=0.0, source="", res: PoseResult | None = None, reason="", extras=None
    ) -> PoseEstimate:
        ex = dict(extras or {})
        if res is not None:
            ex |= {"icp_rms_m": res.rms_m, "icp_inliers": res.inlier_fraction, "icp_iterations": res.iterations}
        if self.last_cloud is not None:
            ex["n_points"] = len(self.last_cloud)
        mode = f"medium_{self.mode}"
        return PoseEstimate(
            index=frame.index,
            t_s=frame.t_s,
            status=status,
            mode=mode,
            T_cam_target=T,
            confidence=conf,
            reason=reason,
            source=source,
            stage_ms=ms,
            extras=ex,
        )


def _add(ms: dict[str, float], prefix: str, stage_ms: dict[str, float]) -> None:
    for k, v in stage_ms.items():
        ms[f"{prefix}.{k}"] = ms.get(f"{prefix}.{k}", 0.0) + v
