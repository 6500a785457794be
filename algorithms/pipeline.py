"""The vision system (paper Figure 2): the supervisor's active configurations on each frame.

``Pipeline.step(frame)`` runs medium range (sparse stereo -> motion -> acquisition -> tracking)
and/or short range (visual-target detection -> pose -> tracking) as the supervisor's state says,
checks their agreement, picks the output and lets the supervisor reconfigure for the next frame.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from algorithms.base import TARGETS
from algorithms.components import build
from algorithms.config import VariantSpec
from algorithms.medium import MediumRange
from algorithms.model_index import mesh_hash
from algorithms.rectify import Rectifier
from algorithms.supervisor import Signals, Supervisor
from harness.core import se3
from harness.core.camera import StereoRig
from harness.core.checkpoint import mark_static
from harness.core.estimates import SHORT_RANGE_MODES, Mode, PoseEstimate, PoseResult, Status
from harness.core.types import StereoFrame, TargetModel


class Pipeline:
    def __init__(self, variant: VariantSpec, rig: StereoRig, model: TargetModel, cache_dir=None):
        self.variant = variant
        self.model = mark_static(model, f"model-{mesh_hash(model)}")  # rebuilt, not stored, in checkpoints
        self.rectifier = Rectifier(rig)  # the stages below see an ideal, row-aligned pair
        rig = self.rectifier.rig
        self.medium = MediumRange(variant, rig, model, cache_dir)
        self.short = build(
            TARGETS, variant.targets.name, variant.targets.config, model=model, intrinsics=rig.left, rig=rig
        )
        self.supervisor = Supervisor(variant.supervisor)
        self.agreed = 0
        self.disagreed = 0

    looks_ahead = True  # step() takes the next frame, to begin its stereo beside this frame's work

    def step(self, frame: StereoFrame, next_frame: StereoFrame | None = None) -> PoseEstimate:
        """The pose of ``frame``. ``next_frame`` (untimed runs): the frame that will follow, whose
        medium-range stereo may then run on a worker thread beside this frame's tracking (the
        same estimates; the worker's ms come back as the next estimate's ``ahead_ms``)."""
        # rectification with the given calibration (a pass-through for an ideal rig)
        if self.rectifier.identity:
            return self._step(frame, next_frame)
        t0 = time.perf_counter()
        rectified = self.rectifier.frame(frame)
        rect_ms = 1000 * (time.perf_counter() - t0)
        est = self._step(rectified)
        return dataclasses.replace(
            est, T_cam_target=self.rectifier.to_camera(est.T_cam_target), stage_ms={"rectify": rect_ms} | est.stage_ms
        )

    def _step(self, frame: StereoFrame, next_frame: StereoFrame | None = None) -> PoseEstimate:
        sup = self.supervisor
        mode = sup.state
        # close in, before a medium-range pose: the visual target's pose as an acquisition hypothesis
        hints, ms = self.acquisition_hints(frame, self._rough_range())
        # medium range: sparse stereo, motion, acquisition, tracking
        mr = self.medium.step(frame, next_frame, hints) if sup.runs_medium else None
        if mr is not None:
            ms |= {f"medium.{k}": v for k, v in mr.stage_ms.items()}
            if self.medium.ahead_ms:
                mr.extras["ahead_ms"] = self.medium.ahead_ms
        # short range: visual-target detection and pose, windows from the last pose
        sr = None
        if sup.runs_short:
            hint = mr.T_cam_target if mr is not None and mr.status is Status.OK else None
            sr = self.short.step(frame.left, frame.bit_depth, frame.t_s, frame.right, hint)
            ms |= {f"short.{k}": v for k, v in sr.stage_ms.items()}
            sr = self._confirmed_short(sr, mr)
        elif self.short.predictor.T is not None:
            self.short.reset()
        # agreement of the two estimates, then the output
        agree = self._agree(mr, sr)
        self.agreed = self.agreed + 1 if agree else 0
        if sr is not None and sr.ok:  # frames without a short-range pose neither confirm nor clear a conflict
            self.disagreed = 0 if agree else self.disagreed + 1
        gross = self._gross_conflict(mr, sr)
        conflict = gross or self.disagreed >= self.variant.supervisor.agree_frames
        if mr is not None and sr is not None and sr.ok and sr.confidence > 0.5 and conflict:
            # the visual target is unambiguous where the model-based pose may not be (a near-symmetric
            # view): medium range restarts its track from the short-range pose
            self.medium.seed_track(frame.t_s, sr.T_cam_target)
            self.disagreed = 0
        est = self._output(frame, mode, mr, sr, ms)
        # reconfiguration for the next frame
        range_m = self.interface_range_m(est.T_cam_target) if est.T_cam_target is not None else self._rough_range()
        mr_ok = mr is not None and mr.status is Status.OK
        sig = Signals(
            range_m,
            mr_ok and self.medium.tracking,
            mr is not None and mr.status is Status.LOST,
            mr is not None and self.medium.motion_unsafe,
            sr is not None and sr.ok,
            self.agreed,
        )
        new = sup.update(sig)
        if new != mode and not sup.runs_medium:
            self.medium.reset()
        if new != mode and sup.runs_medium and mode in SHORT_RANGE_MODES and est.T_cam_target is not None:
            self.medium.seed_track(frame.t_s, est.T_cam_target)  # departure: medium range takes over the pose
        return est

    def reset(self) -> None:
        """A fresh start: medium range back to motion estimation, no dots tracked, the supervisor
        in its first state."""
        self.medium.reset()
        self.short.reset()
        self.supervisor = Supervisor(self.variant.supervisor)
        self.agreed = self.disagreed = 0

    def acquisition_hints(self, frame: StereoFrame, range_m: float | None) -> tuple[list[np.ndarray], dict[str, float]]:
        """(hints, stage ms): with ``acquire_hints_within_m``, while medium range acquires alone
        and ``range_m`` (a model-free depth: the last stereo points' median) is within that, the
        visual target's pose from a whole-image search (the right camera confirming it as in the
        short range) as the acquisition's one hint; none otherwise."""
        limit = self.variant.supervisor.acquire_hints_within_m
        if not limit or self.supervisor.runs_short or self.medium.tracking or range_m is None or range_m >= limit:
            return [], {}
        self.short.reset()  # a whole-image search: no track of the dots is kept while medium range acquires
        sr = self.short.step(frame.left, frame.bit_depth, frame.t_s, frame.right, None)
        self.short.reset()
        ms = {f"hint.{k}": v for k, v in sr.stage_ms.items()}
        return ([sr.T_cam_target] if sr.ok and sr.T_cam_target is not None else []), ms

    def _rough_range(self) -> float | None:
        """Model-free range: the median depth of this frame's stereo points (None without them)."""
        c = self.medium.last_cloud if self.supervisor.runs_medium else None
        return float(np.median(c.points_cam_m[:, 2])) if c is not None and c.ok else None

    def interface_range_m(self, T_cam_target: np.ndarray) -> float:
        return float(np.linalg.norm((T_cam_target @ self.model.T_target_interface)[:3, 3]))

    @staticmethod
    def _gross_conflict(mr: PoseEstimate | None, sr: PoseResult | None, deg: float = 20.0) -> bool:
        """Both have a pose and their attitudes differ by more than ``deg``: one of them is wrong."""
        if mr is None or sr is None or mr.status is not Status.OK or not sr.ok:
            return False
        return se3.rotation_angle_deg(mr.T_cam_target[:3, :3].T @ sr.T_cam_target[:3, :3]) > deg

    def _agree(self, mr: PoseEstimate | None, sr: PoseResult | None) -> bool:
        if mr is None or sr is None or mr.status is not Status.OK or not sr.ok:
            return False
        c = self.variant.supervisor
        d = np.linalg.norm(mr.T_cam_target[:3, 3] - sr.T_cam_target[:3, 3])
        tol = max(c.agree_m, c.agree_fraction * self.interface_range_m(sr.T_cam_target))
        dr = se3.rotation_angle_deg(mr.T_cam_target[:3, :3].T @ sr.T_cam_target[:3, :3])
        return bool(d < tol and dr < c.agree_deg)

    def _confirmed_short(self, sr: PoseResult, mr: PoseEstimate | None) -> PoseResult:
        """With ``short_confirm_inliers``: a dots' pose in a frame where medium range ran (``mr``)
        but has no pose stands only where that share of this frame's stereo points fit it;
        otherwise it is refused and the dots' track dropped. Glints found as dots gave
        mv_comms_vbar_backlit poses 64-96 deg off at 2.3-2.5 m, with nothing to disagree with them."""
        limit = self.variant.supervisor.short_confirm_inliers
        if not limit or mr is None or mr.status is Status.OK or not sr.ok or self.medium.last_cloud is None:
            return sr
        fit = self.medium.points_fit(self.medium.last_cloud, sr.T_cam_target)
        if fit is None or fit >= limit:
            return sr
        self.short.reset()
        why = f"{fit:.2f} of the stereo points fit the dots' pose (under {limit}), and medium range has no pose"
        return dataclasses.replace(sr, status=Status.REJECTED, reason=why)

    def _short_holds(self, sr: PoseResult | None) -> bool:
        """The overlap's short-range pose is certain enough to come first (``overlap_short_sd_deg``)."""
        limit = self.variant.supervisor.overlap_short_sd_deg
        return not limit or sr is None or not sr.ok or not getattr(sr, "rot_sd_deg", 0.0) > limit

    def _output(self, frame, mode, mr, sr, ms) -> PoseEstimate:
        # short range is mm-accurate where it sees the target, medium range cm-accurate: in the overlap the
        # short-range pose is the output whenever there is one (the handover itself waits for agreement), or,
        # with overlap_short_sd_deg, where its dots hold the rotation that well: a small pattern seen head-on at
        # its far range holds its tilt weakly (mv_radarsat_interface_highsun at 2.8-2.0 m: 8 dots, reprojection
        # 0.06-0.10 px, rotation 1.2-5.1 deg off, standard deviation 1.7-4.5 deg)
        short_first = mode in SHORT_RANGE_MODES or (mode == Mode.OVERLAP and self._short_holds(sr))
        order = [("short", sr), ("medium", mr)] if short_first else [("medium", mr), ("short", sr)]
        for source, r in order:
            if r is not None and r.status is Status.OK and r.T_cam_target is not None:
                ex = dict(mr.extras) if mr is not None else {}
                if sr is not None:
                    ex |= {"dots": float(sr.n_dots), "reproj_px": sr.reproj_rms_px, "dots_rot_sd_deg": sr.rot_sd_deg}
                return PoseEstimate(
                    index=frame.index,
                    t_s=frame.t_s,
                    status=Status.OK,
                    mode=mode,
                    T_cam_target=r.T_cam_target,
                    confidence=r.confidence,
                    source=source,
                    stage_ms=ms,
                    extras=ex,
                )
        reasons = [f"{n}: {r.reason}" for n, r in (("medium", mr), ("short", sr)) if r is not None and r.reason]
        status = next((r.status for r in (mr, sr) if r is not None and r.status is not Status.OK), Status.NO_ESTIMATE)
        return PoseEstimate(
            index=frame.index,
            t_s=frame.t_s,
            status=status,
            mode=mode,
            reason="; ".join(reasons) or "no module ran",
            stage_ms=ms,
            extras=dict(mr.extras) if mr is not None else {},
        )
