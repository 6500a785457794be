"""The medium-range chain (20 m to 2 m): sparse stereo, motion estimation, acquisition, tracking.

Modes follow the seed's Figure 5: ``motion`` (accumulate points and check the motion is safe),
``acquire`` (pose from the model with no prior; retried until confident), ``track`` (ICP from the
predicted pose). Repeated rejected tracks send it back to ``motion``.

With ``rival_frames`` (proxbench's default), acquisition's rival hypotheses (a near-symmetric
target turned half round fits one view's points almost as well as the truth) are tracked beside
the winner for up to that many frames, each with its own predictor, and scored every frame against
the image (``score_poses``); no pose is output until one hypothesis leads every rival by
``rival_margin`` or the frames run out, when the leader is kept. The lead (``rival_statistic``):
the gap of mean scores, or the median of the per-frame differences to each distinct rival. One
frame rarely separates the truth from the half turn (measured: 0.005-0.06 in the shared-gate inlier fraction on the CI's
medium approaches); a few frames do.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from algorithms.base import ACQUISITION, MOTION, PREDICTORS, STEREO, TRACKING
from algorithms.components import build
from algorithms.config import VariantSpec
from algorithms.degeneracy import held_pose, surface_normals
from algorithms.edge_refine import refine_on_image
from algorithms.lookahead import StereoLookahead
from algorithms.motion import RigidMotion, RigidMotionConfig, StereoOdometry
from algorithms.predictors import alpha_filter
from algorithms.registration import MIN_POINTS
from algorithms.tracking import GridICP
from algorithms.verification import LitMask, SilhouetteScorer, near_visible_surface
from harness.core import se3
from harness.core.camera import StereoRig
from harness.core.estimates import PoseEstimate, PoseResult, SparseCloud, Status
from harness.core.types import StereoFrame, TargetModel

SLIDE_MARGIN_PX = 0.1  # a slide must bring the creases this much nearer the image's edges (mean px)
SLIDE_CONTRAST = 0.9  # and end at a chamfer this fraction of the search's median (a clear minimum)
LATERAL_STARTS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (1, -1), (-1, 1))  # camera x, y
ROTATION_STARTS = ((0, 1, 0), (0, -1, 0), (1, 0, 0), (-1, 0, 0), (0, 0, 1), (0, 0, -1))  # camera axes


@dataclass
class Hypothesis:
    """A pose hypothesis tracked while the rivals are scored: its predictor, latest pose, score sum."""

    predictor: object
    T_cam_target: np.ndarray
    scores: list[float] = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.scores)

    def mean(self, window: int = 0) -> float:
        """Mean score over the last ``window`` scored frames (0: all of them)."""
        s = self.scores[-window:] if window else self.scores
        return float(np.mean(s)) if s else 0.0


class MediumRange:
    def __init__(self, variant: VariantSpec, rig: StereoRig, model: TargetModel, cache_dir=None):
        self.v = variant
        self.cfg = variant.medium
        self.intr = rig.left
        self.view_scorer = SilhouetteScorer(model, rig.left)  # how much of the model a pose puts in view
        stereo = build(STEREO, variant.stereo.name, variant.stereo.config, rig=rig)
        self.stereo = StereoLookahead(stereo) if getattr(stereo, "shallow_copy_state", False) else stereo
        self.motion = build(MOTION, variant.motion.name, variant.motion.config, rig=rig)
        self.tracker = build(TRACKING, variant.tracking.name, variant.tracking.config, model=model, cache_dir=cache_dir)
        self.capped = None  # the tracker with its gate capped (capped_alternative)
        if self.cfg.capped_alternative:
            if not isinstance(self.tracker, GridICP):
                raise ValueError(f"medium.capped_alternative needs the grid_icp tracker, not {variant.tracking.name!r}")
            capped_cfg = self.tracker.cfg.model_copy(update={"max_gate_frac": self.cfg.capped_alternative})
            self.capped = GridICP(capped_cfg, model, grid=self.tracker.grid)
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
        self.odometry = None
        if self.cfg.odometry_predict:
            motion_cfg = self.motion.cfg if isinstance(self.motion, RigidMotion) else RigidMotionConfig()
            self.odometry = StereoOdometry(motion_cfg, rig, self.cfg.odometry_points)
        self._last_tracked: tuple[int, np.ndarray] | None = None  # (frame index, pose) of the last tracked frame
        if variant.acquisition.config.get("max_rivals", 0) and not self.cfg.rival_frames:
            raise ValueError(
                "acquisition.config.max_rivals hands on rival hypotheses, which need medium.rival_frames > 0"
            )
        if self.cfg.flip_check_every and not hasattr(self.acquirer, "half_turns"):
            raise ValueError(
                f"medium.flip_check_every needs an acquirer with half_turns ('{variant.acquisition.name}')"
            )
        if (self.cfg.lateral_starts or self.cfg.rotation_starts) and not hasattr(self.tracker, "fit_cost"):
            raise ValueError(
                f"medium.lateral_starts and rotation_starts need a tracker with fit_cost"
                f" ('{variant.tracking.name}': none)"
            )
        self.mode = "motion"
        self.lost = 0
        self.motion_unsafe = False
        self.last_cloud: SparseCloud | None = None
        self.prev_t_s: float | None = None
        self.hyps: list[Hypothesis] = []  # [winner, rivals...] while deciding
        self.tracked = 0  # frames tracked since the track began (the flip check's clock)
        self.flip_watch, self.flip_sum = 0, 0.0  # refused flips: checks left, summed leads

    def reset(self, keep_stereo: bool = False) -> None:
        """Back to motion estimation. ``keep_stereo`` (after a lost track): the stereo keeps its
        disparity window, since the target is still where the last frames put it; a cold window
        settled at about 3.6x the true disparity after a loss (16-29 % gross mismatches, measured
        in ../shared/notes/medium-flip-diagnosis.md)."""
        self.mode, self.lost, self.tracked = "motion", 0, 0
        self.flip_watch, self.flip_sum = 0, 0.0
        self.hyps = []
        self._reset_odometry()
        if not keep_stereo:
            self.stereo.reset()
        self.motion.reset()
        self.predictor.reset()

    def _reset_odometry(self) -> None:
        self._last_tracked = None
        if self.odometry is not None:
            self.odometry.reset()

    def seed_track(self, t_s: float, T_cam_target: np.ndarray) -> None:
        """Start tracking from a pose known from elsewhere (the short range, on a departure)."""
        self._reset_odometry()
        self.predictor.reset()
        self.predictor.update(t_s, T_cam_target)
        self.mode, self.lost, self.tracked = "track", 0, 0
        self.flip_watch, self.flip_sum = 0, 0.0

    @property
    def tracking(self) -> bool:
        return self.mode == "track"

    def step(
        self, frame: StereoFrame, next_frame: StereoFrame | None = None, hints: Sequence[np.ndarray] = ()
    ) -> PoseEstimate:
        """One frame; with ``next_frame`` (untimed runs), that frame's stereo and distance map
        start on a worker thread as soon as this frame's cloud is out (``algorithms.lookahead``:
        the same estimates). ``hints``: poses from independent evidence (the visual target) that an
        acquisition on this frame refines and scores beside its own hypotheses."""
        est = self._step(frame, next_frame, hints)
        self.prev_t_s = frame.t_s
        return est

    def _step(
        self, frame: StereoFrame, next_frame: StereoFrame | None = None, hints: Sequence[np.ndarray] = ()
    ) -> PoseEstimate:
        ms: dict[str, float] = {}
        # sparse 3D from the stereo pair (the next frame's begun beside this one's tracking)
        cloud = self.stereo.compute(frame)
        if next_frame is not None and isinstance(self.stereo, StereoLookahead):
            self.stereo.ahead(next_frame, self._images_ahead())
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
        acq = self.acquirer.acquire(mot.points_cam_m, frame.left, frame.bit_depth, hints=hints, hint_cloud=cloud)
        _add(ms, "acquisition", acq.stage_ms)
        if not acq.ok:
            return self._estimate(frame, acq.status, ms, reason=f"acquisition: {acq.reason}", conf=acq.confidence)
        # the acquired pose is polished on this frame's cloud before tracking starts
        res = self.polish_acquired(cloud, acq.T_cam_target, hints, ms)
        if (why := self._unconfirmed(cloud, res.T_cam_target if res.ok else acq.T_cam_target)) is not None:
            return self._estimate(frame, Status.REJECTED, ms, reason=f"acquisition: {why}", conf=acq.confidence)
        rivals = bool(self.cfg.rival_frames and acq.alternatives)
        if res.ok and not rivals:  # with rivals, the decided one is refined (every hypothesis is scored as tracked)
            res = self._edge_refine(frame, cloud, res, ms)
        T = res.T_cam_target if res.ok else acq.T_cam_target
        self._seed(self.predictor, frame.t_s, T, mot.T_cur_prev)
        self.mode, self.lost = "track", 0
        if rivals:
            # rival hypotheses: tracked beside the winner and scored on the image until one leads
            self._begin_rivals(frame, cloud, T, acq.alternatives, mot.T_cur_prev)
            return self._decide(frame, cloud, ms, acq.confidence, "acquisition", res)
        return self._estimate(frame, Status.OK, ms, T, acq.confidence, source="acquisition", res=res)

    def polish_acquired(
        self, cloud: SparseCloud, T_acq: np.ndarray, hints: Sequence[np.ndarray], ms: dict[str, float]
    ) -> PoseResult:
        """The acquired pose tracked on this frame's cloud; where a hint led to it, held at it along
        the twists the cloud pins least (``_held``: the dots' slide and turn on a face that fills
        the view are the estimate there, not the fit's)."""
        res = self.tracker.track(cloud, T_acq)
        _add(ms, "tracking", res.stage_ms)
        if res.ok and any(se3.pose_distance(T_acq, np.asarray(T, float)) <= HINT_DISTANCE for T in hints):
            res = self._held(cloud, res, T_acq, ms)
        return res

    def points_fit(self, cloud: SparseCloud, T: np.ndarray) -> float | None:
        """The share of the cloud's points within the acquisition's shared gate of the model at
        ``T`` (not hidden by it): how well the stereo supports a pose; None where the acquirer
        cannot say (no ``score_poses``) or the cloud is empty."""
        if not hasattr(self.acquirer, "score_poses") or not cloud.ok or not len(cloud.points_cam_m):
            return None
        return self.acquirer.score_poses(cloud, [T], None, silhouette=False)[0]

    def _unconfirmed(self, cloud: SparseCloud, T: np.ndarray) -> str | None:
        """``confirm_inliers``: why this frame's points do not confirm the acquired pose, or None.
        Measured on mv_radarsat_vbar_backlit at 4.5-4.4 m: poses 133-147 deg off, acquired on the
        accumulated points, fitted 7 % of the frame's own points (the truth 18-23 %)."""
        fit = self.points_fit(cloud, T) if self.cfg.confirm_inliers else None
        if fit is None or fit >= self.cfg.confirm_inliers:
            return None
        return f"{fit:.2f} of this frame's points fit the acquired pose (under {self.cfg.confirm_inliers})"

    def _seed(self, predictor, t_s: float, T: np.ndarray, T_cur_prev: np.ndarray | None) -> None:
        """Start a predictor at ``T`` with the model-free motion's velocity, not at rest."""
        predictor.reset()
        if T_cur_prev is not None and self.prev_t_s is not None:
            predictor.update(self.prev_t_s, se3.invert(T_cur_prev) @ T)
        predictor.update(t_s, T)

    def _begin_rivals(self, frame, cloud, T: np.ndarray, alternatives, T_cur_prev) -> None:
        self.hyps = [Hypothesis(self.predictor, T)]
        for T_alt in alternatives:
            res = self.tracker.track(cloud, T_alt)
            pred = build(PREDICTORS, self.v.predictor.name, self.v.predictor.config)
            T_h = res.T_cam_target if res.ok else T_alt
            self._seed(pred, frame.t_s, T_h, T_cur_prev)
            self.hyps.append(Hypothesis(pred, T_h))

    def _track_rivals(self, frame, cloud, ms: dict[str, float]) -> None:
        """Each rival tracked from its own prediction (a rejected track keeps the prediction)."""
        for h in self.hyps[1:]:
            T_pred = h.predictor.predict(frame.t_s)
            res = self.tracker.track(cloud, T_pred)
            _add(ms, "rivals", res.stage_ms)
            h.T_cam_target = T_pred
            if res.ok:  # no jump gate while deciding: a coarse hypothesis converges by more than it
                h.T_cam_target = res.T_cam_target
                h.predictor.update(frame.t_s, res.T_cam_target)

    def _decide(self, frame, cloud, ms, conf: float, source: str, res: PoseResult | None) -> PoseEstimate:
        """Score every hypothesis on this frame; output the leader once it leads every rival by
        ``rival_margin`` (or the frames run out), else no pose yet."""
        if self.cfg.rival_refine:  # each hypothesis at its best fit to the image before it is compared
            for h in self.hyps:
                h.T_cam_target = self._rival_fit(frame, cloud, h.T_cam_target, ms)
        t0 = time.perf_counter()
        poses = [h.T_cam_target for h in self.hyps]
        if self.cfg.rival_score == "inliers_x_edges":
            scores = self.acquirer.score_poses(cloud, poses, frame.left, False, edges=True, bit_depth=frame.bit_depth)
        else:
            scores = self.acquirer.score_poses(cloud, poses, frame.left, self.cfg.rival_score == "inliers_x_silhouette")
        ms["rivals.verify"] = ms.get("rivals.verify", 0.0) + (time.perf_counter() - t0) * 1e3
        for h, s in zip(self.hyps, scores, strict=True):
            h.scores.append(float(s))
        lead, gap = self._leader()
        if self._tied(gap, self.hyps[0].n):  # a tie to the end: no pose from a coin toss
            self.reset(keep_stereo=True)
            why = f"no hypothesis of {len(scores)} led by {self.cfg.rival_margin} in {self.cfg.rival_frames} frames"
            return self._estimate(frame, Status.REJECTED, ms, reason=f"{why} (lead {gap:.3f}): re-acquiring", conf=conf)
        if not self._decided(gap, self.hyps[0].n):
            left = self.cfg.rival_frames - self.hyps[0].n
            why = f"deciding between {len(self.hyps)} hypotheses (lead {gap:.3f}, {left} frames left)"
            if self.cfg.rival_provisional and gap >= self.cfg.rival_provisional:  # the leader, marked as such
                T, extras = self.hyps[lead].T_cam_target, {"provisional": 1.0, "rival_lead": gap}
                return self._estimate(frame, Status.OK, ms, T, conf, source, res, why, extras)
            return self._estimate(frame, Status.REJECTED, ms, reason=why, conf=conf)
        winner = self.hyps[lead]
        self.predictor, self.hyps = winner.predictor, []
        T, extras = winner.T_cam_target, {}
        if self.cfg.flip_check_every:  # the decided hypothesis against its half turns, once more
            T, extras = self._flip_check(frame, cloud, T, ms)
            if self.cfg.flip_watch_holds and self.flip_watch and not extras.get("flipped"):
                # a half turn leads the decided pose, short of the margin: no first pose until the watch ends
                why = f"the decided pose's half turn leads it by {extras.get('flip_lead', 0.0):.3f}: watching"
                return self._estimate(frame, Status.REJECTED, ms, reason=why, conf=conf, extras=extras)
        T = self.refine_pose(frame, cloud, T, ms)
        return self._estimate(frame, Status.OK, ms, T, conf, source=source, res=res, extras=extras)

    def _rival_fit(self, frame, cloud: SparseCloud, T: np.ndarray, ms: dict[str, float]) -> np.ndarray:
        """``rival_refine``: a hypothesis' pose slid along the translation its points leave free
        (``slide_ratio``, as a tracked pose is) and refined on its points and the image's edges
        (``refine_pose``). Measured on mv_comms_interface_lowsun from 13 m: the right hypothesis,
        tracked 4.2 cm off along the image's vertical, scored 0.52 against its half turns' 0.48-0.53;
        slid and refined it led on each of 4 frames (0.57-0.64 against at most 0.56-0.62; refined
        without the slide it stayed 4 cm off and trailed), issue 9's note."""
        if self.cfg.slide_ratio and hasattr(self.acquirer, "edge_scorer") and hasattr(self.tracker, "grid"):
            dT = self._slide_move(frame, surface_normals(self.tracker.grid, cloud.points_cam_m, T)[1], T)
            T = T if dT is None else dT @ T
        return self.refine_pose(frame, cloud, T, ms)

    def _leader(self) -> tuple[int, float]:
        """(index of the leading hypothesis, its lead). ``mean``: the highest mean score over the
        window, led by its gap to the next. ``paired_median``: the hypothesis whose per-frame score
        beats each distinct rival's by the largest median (the rival nearest to it in the worst
        case), which one bad frame of a converging hypothesis does not swing; rivals within 5 deg
        and 5 % of the range of it are the same hypothesis and are not compared."""
        w = self.cfg.rival_window
        if self.cfg.rival_statistic == "mean":
            means = np.array([h.mean(w) for h in self.hyps])
            lead = int(np.argmax(means))
            return lead, float(means[lead] - np.max(np.delete(means, lead)))
        S = np.array([h.scores[-w:] if w else h.scores for h in self.hyps])
        worst = []
        for i, h in enumerate(self.hyps):
            d = [np.median(S[i] - S[j]) for j, r in enumerate(self.hyps) if j != i and not _same(h, r)]
            worst.append(min(d) if d else np.inf)
        lead = int(np.argmax(worst))
        return lead, float(worst[lead])

    def _decided(self, gap: float, n_scored: int) -> bool:
        """A lead of ``rival_margin`` decides at once; after ``rival_frames`` the leader is taken."""
        return gap >= self.cfg.rival_margin or n_scored >= self.cfg.rival_frames

    def _tied(self, gap: float, n_scored: int) -> bool:
        """``rival_runout: reacquire``: the frames ran out with no lead of ``rival_margin``."""
        ran_out = n_scored >= self.cfg.rival_frames
        return self.cfg.rival_runout == "reacquire" and ran_out and gap < self.cfg.rival_margin

    def _within_jump(self, T_pred: np.ndarray, T: np.ndarray) -> bool:
        """The track is within the jump gate of its prediction; always, while hypotheses are being
        decided: acquisition's hypotheses are coarse (one 20 deg off, the nearest to the truth, was
        held back by the 10 deg gate and lost to a half turn: seed set 6 of the CI suite)."""
        if self.hyps:
            return True
        dt_m = np.linalg.norm(T[:3, 3] - T_pred[:3, 3])
        return (
            dt_m <= self.cfg.max_jump_m
            and se3.rotation_angle_deg(T_pred[:3, :3].T @ T[:3, :3]) <= self.cfg.max_jump_deg
        )

    def _track(self, frame: StereoFrame, cloud: SparseCloud, ms: dict[str, float]) -> PoseEstimate:
        # predicted pose from the velocity tracker (or the stereo odometry), refined by ICP against the model
        T_pred = self._odometry_prediction(frame, cloud, ms)
        res, moved_by = self._track_from(cloud, T_pred, ms, frame=frame)
        seen = cloud
        if not (res.ok and self._within_jump(T_pred, res.T_cam_target)):
            # failed or jumped: again on the points near a surface the predicted pose shows
            seen = self._visible(cloud, T_pred, ms)
            if seen is not cloud:
                res, moved_by = self._track_from(seen, T_pred, ms, frame=frame)
        started = moved_by is not None  # an extra start beat the prediction's ICP
        why = res.reason
        if res.ok:
            dt_m, dr = _jump(T_pred, res.T_cam_target)
            if not self._within_jump(T_pred, res.T_cam_target):
                why = f"jump of {dt_m:.2f} m / {dr:.1f} deg from the prediction"
            else:
                self.lost = 0
                if self.hyps:  # still deciding between hypotheses
                    self.predictor.update(frame.t_s, res.T_cam_target)
                    self.hyps[0].T_cam_target = res.T_cam_target
                    self._track_rivals(frame, cloud, ms)
                    return self._decide(frame, cloud, ms, res.confidence, "tracking", res)
                T_from = T_pred if moved_by is None else moved_by @ T_pred
                res, moved_by = self._slide(frame, seen, res, moved_by, T_from, ms)
                res = self._edge_refine(frame, seen, res, ms)
                if moved_by is not None and hasattr(self.predictor, "shift"):
                    self.predictor.shift(moved_by)  # a start took the track elsewhere: no velocity from it
                res = self._smoothed(res, T_pred if moved_by is None else moved_by @ T_pred)
                self.predictor.update(frame.t_s, res.T_cam_target)
                self.tracked += 1
                T, extras = res.T_cam_target, ({"start_won": 1.0} if started else {})
                if seen is not cloud:
                    extras["visible_points"] = float(len(seen))
                every = self.cfg.flip_check_every
                if every and (self.tracked % every == 0 or self.flip_watch):
                    T, flip = self._flip_check(frame, cloud, T, ms)  # a half turn that fits better takes over
                    extras |= flip
                self._last_tracked = (frame.index, T)
                return self._estimate(frame, Status.OK, ms, T, res.confidence, "tracking", res, extras=extras)
        if self.hyps:
            self.hyps[0].T_cam_target = T_pred
        self.lost += 1
        if self.lost >= self.cfg.max_lost:
            self.reset(keep_stereo=True)
            return self._estimate(frame, Status.LOST, ms, reason=f"tracking: {why}; re-acquiring")
        return self._estimate(frame, Status.REJECTED, ms, reason=f"tracking: {why}")

    def _odometry_prediction(self, frame: StereoFrame, cloud: SparseCloud, ms: dict[str, float]) -> np.ndarray:
        """The predictor's pose; with ``odometry_predict``, the previous frame's tracked pose moved by
        the stereo odometry between the two pairs where the previous frame was tracked and the
        odometry found the motion (the odometry steps on every tracked frame)."""
        T_pred = self.predictor.predict(frame.t_s)
        if self.odometry is None or self.hyps:
            return T_pred
        t0 = time.perf_counter()
        T_cur_prev = self.odometry.step(frame, cloud)
        ms["tracking.odometry"] = (time.perf_counter() - t0) * 1e3
        last, self._last_tracked = self._last_tracked, None
        if T_cur_prev is None or last is None or last[0] != frame.index - 1:
            return T_pred
        return T_cur_prev @ last[1]

    def _visible(self, cloud: SparseCloud, T_pred: np.ndarray, ms: dict[str, float]) -> SparseCloud:
        """With ``visibility_gate``, the points within the gate of the model's visible surface at the
        predicted pose (``near_visible_surface`` on the scorer's depth buffer at the cloud's working
        resolution): a track that failed or jumped on all the points is tracked again on these. The
        whole cloud while rival hypotheses are tracked, or where fewer than ``MIN_POINTS`` would be
        left. Measured on mv_radarsat_vbar_backlit at 4.7-4.4 m, ICP from the truth turned 3 deg and
        slid 1.3 % of the range: 36-56 deg and 10-17 % off on the whole cloud (153 of its 263 points
        0.13-0.9 m off the model: the bus's specular foil reflects), 0.3-1.6 deg and 0.1-1.7 % on the
        47-84 points the gate keeps at 2 %. Gating every frame instead cost flips on three of the
        eight mv_* views (a track on 30-50 points that the flip check then turned wrongly)."""
        if not self.cfg.visibility_gate or self.hyps:
            return cloud
        t0 = time.perf_counter()
        p = cloud.points_cam_m
        range_m = float(np.median(p[:, 2]))
        K, size = self.view_scorer.working(range_m)
        depth = self.view_scorer.depth_buffer(T_pred, K, size)
        tol = max(self.cfg.visibility_gate_min_m, self.cfg.visibility_gate * range_m)
        keep = near_visible_surface(p, depth, K, tol)
        ms["tracking.visibility"] = (time.perf_counter() - t0) * 1e3
        if np.count_nonzero(keep) < MIN_POINTS or keep.all():
            return cloud
        return cloud.subset(keep)

    def _slide(
        self,
        frame,
        cloud: SparseCloud,
        res: PoseResult,
        moved_by: np.ndarray | None,
        T_pred: np.ndarray,
        ms: dict[str, float],
    ) -> tuple[PoseResult, np.ndarray | None]:
        """With ``slide_ratio``: the tracked pose slid along the translation its points leave free.

        Sparse stereo on a horizontal baseline finds no points on horizontal edges, so a flat face
        seen head-on, with wings seen edge-on along one direction, pins the pose in depth and across
        the wings but not along them: on mv_comms_rbar_highsun the track slid along the wings by
        7 cm at 6.8 m and 0.6 m at 2.2 m (12.8 % of range, rotation within 1 deg). The weakest
        direction of the normals' scatter (``translation_weakness``) is searched, in steps of image
        pixels out to ``slide_px``, for the pose whose visible creases lie nearest the left image's
        edges (``EdgeScorer.chamfer_px``); a better one replaces the pose (returned with the
        correction composed into ``moved_by`` beyond ``slide_learnt_within_m``; nearer, the velocity
        learns it). Where no slide is made, the pose goes through ``_held`` (about ``T_pred``, the
        prediction the track started from)."""
        if not hasattr(self.tracker, "grid"):
            return res, moved_by
        if not self.cfg.slide_ratio or not hasattr(self.acquirer, "edge_scorer"):
            return self._held(cloud, res, T_pred, ms), moved_by
        t0 = time.perf_counter()
        normals = surface_normals(self.tracker.grid, cloud.points_cam_m, res.T_cam_target)  # the hold's too
        dT = self._slide_move(frame, normals[1], res.T_cam_target)
        ms["slide"] = (time.perf_counter() - t0) * 1e3
        if dT is None:
            return self._held(cloud, res, T_pred, ms, normals), moved_by
        T = dT @ res.T_cam_target
        if float(np.linalg.norm(T[:3, 3])) >= self.cfg.slide_learnt_within_m:
            moved_by = dT if moved_by is None else dT @ moved_by
        return dataclasses.replace(res, T_cam_target=T), moved_by

    def _held(
        self,
        cloud: SparseCloud,
        res: PoseResult,
        T_pred: np.ndarray,
        ms: dict[str, float],
        normals: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> PoseResult:
        """With ``hold_weak``, below ``hold_weak_within_m``: the tracked pose's move from ``T_pred``
        shrunk along the twists its points pin least (``algorithms.degeneracy.shrunk_pose``): along a
        flat face's slides and turn the fit is noise and the prediction the estimate. ``normals``:
        ``surface_normals`` at the pose where the caller has them already."""
        T = res.T_cam_target
        if not self.cfg.hold_weak or float(np.linalg.norm(T[:3, 3])) >= self.cfg.hold_weak_within_m:
            return res
        t0 = time.perf_counter()
        p, n = normals if normals is not None else surface_normals(self.tracker.grid, cloud.points_cam_m, T)
        if len(p) < MIN_POINTS:
            return res
        T = held_pose(T, T_pred, p, n, self.cfg.hold_weak)
        ms["hold"] = (time.perf_counter() - t0) * 1e3
        return dataclasses.replace(res, T_cam_target=T)

    def _smoothed(self, res: PoseResult, T_pred: np.ndarray) -> PoseResult:
        """With ``track_alpha`` < 1: the tracked pose pulled towards the prediction (an alpha-beta
        tracker with the predictor's velocity update); a jump beyond the gate passes raw."""
        a, range_m = self.cfg.track_alpha, float(np.linalg.norm(res.T_cam_target[:3, 3]))
        if a >= 1.0 or self.predictor.n_updates < 2 or range_m < self.cfg.track_alpha_from_m:
            return res
        gate_m = self.cfg.track_gate * range_m
        return dataclasses.replace(res, T_cam_target=alpha_filter(res.T_cam_target, T_pred, a, gate_m, 5.0))

    @property
    def ahead_ms(self) -> float:
        """The worker's ms for this frame's stereo (and distance map), 0 where it ran in turn."""
        return getattr(self.stereo, "ahead_ms", 0.0)

    def _images_ahead(self):
        """The image work of a frame that can run ahead of it: the crease scorer's distance map
        and its gradient, when the refinement will want them; None otherwise."""
        if not (self.cfg.edge_refine and hasattr(self.acquirer, "edge_scorer") and hasattr(self.tracker, "grid")):
            return None
        scorer = self.acquirer.edge_scorer  # built here, on this thread

        def maps(frame: StereoFrame) -> None:
            scorer.distance_gradient(scorer.distance_map(frame.left, frame.bit_depth))

        return maps

    def _edge_refine(self, frame, cloud: SparseCloud, res: PoseResult, ms: dict[str, float]) -> PoseResult:
        """``res`` with its pose refined (``refine_pose``)."""
        T = self.refine_pose(frame, cloud, res.T_cam_target, ms)
        return res if T is res.T_cam_target else dataclasses.replace(res, T_cam_target=T)

    def refine_pose(self, frame, cloud: SparseCloud, T0: np.ndarray, ms: dict[str, float] | None = None) -> np.ndarray:
        """With ``edge_refine``: the pose refined on its points and the left image's edges together
        (``algorithms.edge_refine``); ``T0`` itself where that does not lower the joint cost."""
        if not self.cfg.edge_refine or not hasattr(self.acquirer, "edge_scorer") or not hasattr(self.tracker, "grid"):
            return T0
        t0 = time.perf_counter()
        out = refine_on_image(
            T0,
            cloud.points_cam_m,
            self.tracker.grid,
            self.acquirer.edge_scorer,
            self.intr,
            frame.left,
            frame.bit_depth,
            sigma_e_px=self.cfg.edge_sigma_px,
            tau_px=self.cfg.edge_tau_px,
            iterations=self.cfg.edge_iterations,
        )
        if ms is not None:
            ms["edge_refine"] = ms.get("edge_refine", 0.0) + (time.perf_counter() - t0) * 1e3
        return out.T_cam_target if out.kept else T0

    def _slide_move(self, frame, normals_cam: np.ndarray, T0: np.ndarray) -> np.ndarray | None:
        """The camera-frame correction (4, 4) ``_slide`` makes, or None (``normals_cam``: the model
        normals at the points' closest model points, ``surface_normals``)."""
        weak, d = normals_weakness(normals_cam)
        d_img = float(np.hypot(d[0], d[1]))  # image motion (px) per pixel's worth of metres along d
        if weak >= self.cfg.slide_ratio or d_img < 0.3:  # pinned, or a direction mostly in depth
            return None
        scorer = self.acquirer.edge_scorer
        dist = scorer.distance_map(frame.left, frame.bit_depth)
        step = float(T0[2, 3]) / self.intr.fx_px / d_img * d  # one pixel of image motion along d
        o = slide_offset(scorer, dist, T0, step, self.cfg.slide_px)
        return None if o is None else se3.make_T(np.eye(3), o * step)

    def _flip_check(self, frame, cloud, T: np.ndarray, ms: dict[str, float]) -> tuple[np.ndarray, dict]:
        """The pose against its half turns (about the line of sight and the model's principal axes,
        each refined by ICP on this frame), scored by inliers x crease score on the left image. A turn
        that scores ``flip_margin`` better replaces the pose, the predictor rebased onto it
        (with ``flip_turn_back``, better than the pose's side converged again from that turn too).
        Only with the target in the image (``flip_view_fraction`` of its silhouette): with much of it
        outside, the creases that are left favour whichever pose puts its out-of-view part where the
        image is cut (measured: 8 of 126 CI runs turned a right track round at 2.7-3.4 m, where the
        target overfills the view).
        Returns (pose, extras: ``flip_check`` 1 when checked, ``flipped`` 1 when replaced,
        ``flip_refused`` 1 when the turn back held)."""
        if not self._in_view(T):
            return T, {"flip_check": 0.0}
        t0 = time.perf_counter()
        try:
            return self._flip_decide(frame, cloud, T, ms)
        finally:
            ms["flip_check.score"] = ms.get("flip_check.score", 0.0) + (time.perf_counter() - t0) * 1e3

    def _flip_rivals(self, frame, cloud, T: np.ndarray, ms: dict[str, float]) -> tuple[list, list[float], bool]:
        """(poses: ``T`` then its half turns tracked by ICP, their scores, whether that ICP was
        ``quick``: short of the tracker's own, on ``flip_points`` or to ``flip_tol_factor``)."""
        results = self._flip_track(cloud, self.acquirer.half_turns(T, cloud.points_cam_m, through_points=True), ms)
        cands = [T] + [r.T_cam_target for r in results if r.ok]
        scores = self._flip_scores(frame, cloud, cands)
        quick = bool(self.cfg.flip_tol_factor) or self.cfg.flip_points > 0
        n_best = self.cfg.flip_refine or (1 if quick else 0)
        if n_best and len(cands) > 1:
            # the best half turns brought to the tracked pose's standard before they are compared
            # with it: ICP to the tracker's own stop (where it stopped early) and edge refinement, as
            # the tracked pose had: ICP alone leaves one slid along the target (measured on
            # mv_comms_rbar_highsun at 15 m: the right turn at 2.8 cm scored below the tracked half
            # turn; refined, to 0.4 cm, above it by 0.07)
            best = [int(j) for j in 1 + np.argsort(scores[1:], kind="stable")[::-1][:n_best]]
            best = [j for j in best if scores[j] >= scores[0] - self.cfg.flip_polish_window]
            better = [self._flip_polish(frame, cloud, cands[j], quick, ms) for j in best]
            for j, T_j, s_j in zip(best, better, self._flip_scores(frame, cloud, better), strict=True):
                if quick or s_j > scores[j]:  # a quick ICP's pose is no tracked pose: replaced whatever it scored
                    cands[j], scores[j] = T_j, s_j
        return cands, scores, quick

    def _flip_decide(self, frame, cloud, T: np.ndarray, ms: dict[str, float]) -> tuple[np.ndarray, dict]:
        cands, scores, quick = self._flip_rivals(frame, cloud, T, ms)
        k, margin = int(np.argmax(scores)), self._flip_margin(len(cloud))
        lead = scores[k] - scores[0]
        watch_from = self.cfg.flip_watch_lead if self.cfg.flip_watch_lead and self.cfg.flip_evidence_frames else margin
        if k == 0 or (lead < min(watch_from, margin) and not self.flip_watch):
            self.flip_watch, self.flip_sum = 0, 0.0
            return T, {"flip_check": 1.0, "flipped": 0.0}
        back = self._turned_back(frame, cloud, T, cands[k], quick, ms) if self.cfg.flip_turn_back else None
        evidence = lead
        if back is not None:
            lead = scores[k] - max(scores[0], back[1])  # against the pose's side at its best
            if self.cfg.flip_evidence_frames:
                self.flip_sum += lead
                evidence = self.flip_sum
            else:
                evidence = lead
            if evidence < margin:
                return self._flip_refused(T, back, scores[0], lead)
        elif lead < margin:  # watching, and no turn comes back: one check of the watch spent
            self._watch_tick()
            return T, {"flip_check": 1.0, "flipped": 0.0}
        self.flip_watch, self.flip_sum = 0, 0.0
        if hasattr(self.predictor, "rebase"):  # the same motion through the turned frame: restarted at
            self.predictor.rebase(cands[k])  # rest, mv_cubesat_rbar_backlit's track was lost 2 frames on
        else:
            self.predictor.reset()
            self.predictor.update(frame.t_s, cands[k])
        return cands[k], {"flip_check": 1.0, "flipped": 1.0, "flip_gain": float(evidence)}

    def _flip_margin(self, n_points: int) -> float:
        """``flip_margin``, grown as sqrt(``flip_margin_points`` / n) below that many points: an inlier
        fraction over n points has a sampling spread of about 1 / (2 sqrt(n)), 0.06 at 70 points."""
        n0 = self.cfg.flip_margin_points
        return self.cfg.flip_margin * (float(np.sqrt(n0 / n_points)) if n0 and 0 < n_points < n0 else 1.0)

    def _flip_refused(self, T: np.ndarray, back: tuple[np.ndarray, float], s0: float, lead: float):
        """The tracked side, converged again from the winner's own half turn, holds its own: the
        track had slipped, not turned (measured on mv_cubesat_rbar_backlit at 3.2 m: the tracked
        pose 2.0 deg / 2.4 cm off scored 0.73, its half turn 0.81, the turn back 0.84). The turn
        back goes on where it scores above the pose, the velocity kept. With
        ``flip_evidence_frames`` the next tracked frames are checked too, the leads summed."""
        self._watch_tick()
        if back[1] > s0:
            if hasattr(self.predictor, "shift"):
                self.predictor.shift(back[0] @ se3.invert(T))
            T = back[0]
        return T, {"flip_check": 1.0, "flipped": 0.0, "flip_refused": 1.0, "flip_lead": float(lead)}

    def _watch_tick(self) -> None:
        """A refused flip starts a watch of ``flip_evidence_frames`` checks, or spends one of it; a
        spent watch forgets its summed leads."""
        self.flip_watch = self.cfg.flip_evidence_frames if not self.flip_watch else self.flip_watch - 1
        if not self.flip_watch:
            self.flip_sum = 0.0

    def _turned_back(
        self, frame, cloud, T: np.ndarray, T_win: np.ndarray, quick: bool, ms: dict[str, float]
    ) -> tuple[np.ndarray, float] | None:
        """The winning half turn's own half turn nearest the tracked pose ``T`` (``se3.pose_distance``,
        among those within 90 deg of it in rotation), tracked and polished as the half turns were,
        with its score; None where no turn comes back or its ICP fails. Nearest in rotation alone
        picked, on a fresh-seed CI full_approach run at 6.7 m, a turn 8.7 deg but 1.2 m from the pose
        that polished to 56 cm off (0.34) and let a half turn (0.46) take the track; the turn 13 deg
        and 16 cm from it polished to 2.5 cm off (0.63)."""
        turns = self.acquirer.half_turns(T_win, cloud.points_cam_m, through_points=True)
        turns = [X for X in turns if se3.rotation_angle_deg(X[:3, :3].T @ T[:3, :3]) <= 90.0]
        if not turns:
            return None
        nearest = min(turns, key=lambda X: se3.pose_distance(X, T))
        results = self._flip_track(cloud, [nearest], ms)
        if not results[0].ok:
            return None
        T_back = self._flip_polish(frame, cloud, results[0].T_cam_target, quick, ms)
        return T_back, self._flip_scores(frame, cloud, [T_back])[0]

    def _flip_track(self, cloud, inits: list[np.ndarray], ms: dict[str, float]) -> list[PoseResult]:
        """The flip check's first ICP of some poses: on ``flip_points`` of the points, to
        ``flip_tol_factor`` (each: the tracker's own where 0)."""
        results, stage_ms = self._track_all(
            _spread(cloud.points_cam_m, self.cfg.flip_points), inits, self.cfg.flip_tol_factor or None
        )
        _add(ms, "flip_check", stage_ms)
        return results

    def _flip_polish(self, frame, cloud, T0: np.ndarray, quick: bool, ms: dict[str, float]) -> np.ndarray:
        """A half turn tracked afresh on all the points at the tracker's own stop when its first
        ICP ran short of that (``quick``: ``flip_tol_factor`` or ``flip_points``), then refined on
        the edges with ``flip_refine``."""
        if quick:
            results, stage_ms = self._track_all(cloud, [T0])
            _add(ms, "flip_check", stage_ms)
            T0 = results[0].T_cam_target if results[0].ok else T0
        return self.refine_pose(frame, cloud, T0, ms) if self.cfg.flip_refine else T0

    def _flip_scores(self, frame, cloud, poses: list[np.ndarray]) -> list[float]:
        return self.acquirer.score_poses(cloud, poses, frame.left, False, edges=True, bit_depth=frame.bit_depth)

    def _in_view(self, T: np.ndarray) -> bool:
        """At least ``flip_view_fraction`` of the model's silhouette at the pose lies inside the left
        image (``view_fraction``). The model's bounding sphere, tested before, is far larger than a
        long-winged target's outline: on mv_comms_rbar_highsun it left the image at every medium
        range, so no flip check ran and a half turn was tracked from 18 m to 2 m."""
        return view_fraction(self.view_scorer, T) >= self.cfg.flip_view_fraction

    def _track_from(
        self, cloud: SparseCloud, T_pred: np.ndarray, ms: dict[str, float], frame: StereoFrame | None = None
    ) -> tuple[PoseResult, np.ndarray | None]:
        """ICP from the prediction and, with ``lateral_starts`` / ``rotation_starts``, from starts
        offset across the line of sight or turned about the points' centroid. The starts run, and are
        compared by ``fit_cost``, on ``start_points`` of the points (4x cheaper at 2000 points); the
        best start that beats the prediction's fit by ``start_margin`` is refined on all of them.

        ICP from the prediction stays in whichever basin the track is in. Measured on full_approach
        (1024x768, 8 spp), 9-6 m: the track sat 5-6 cm and 1.0-1.4 deg off, turned about the camera's
        vertical through the visible face, while ICP from the truth converged within 1 cm and fitted
        the same points 1.3-1.5x better; no ICP setting (point-to-point, 4x the iterations, exact
        passes) left that basin from the track's pose. Starts turned by 2 deg about the centroid of
        the stereo points reach the better basin (on those frames at 10-5 m from the target's
        origin: median 4.9 -> 1.8 cm in one frame); sideways starts alone do not (the slide is
        coupled to the turn). Four starts (+-y, +-x) on every second frame, on 500 points, gave the
        bands of six on every frame on all of them, at 65-88 ms per tracked frame on average (six on
        every frame: 290 ms on 500 points, 693 ms on all of them); `make demo`: 10-5 m 0.761 ->
        0.383 % of range, 5-2 m 1.642 -> 0.217 %. Returns (result, the correction a start made or None).
        A start's win moves the predictor's last pose with it (no velocity is learnt from the move:
        learnt, it sent a 640x480 CI run 11 cm off at 3 m), and must beat the prediction's fit by
        5 %: at 640x480 the fit cannot tell 2 cm apart, and a 2 % margin made 5-2 m worse there.
        With ``capped_alternative`` the prediction's ICP is also run capped, the image choosing
        (``_capped_alternative``) before any start is compared with it."""
        res = self.tracker.track(cloud, T_pred)
        _add(ms, "tracking", res.stage_ms)
        res = self._capped_alternative(frame, cloud, T_pred, res, ms)
        due = self.tracked % self.cfg.starts_every == 0 and not self.hyps  # rivals: each tracked from its own
        starts = self._starts(cloud, T_pred) if due else []
        if not starts or not res.ok:
            return res, None
        T_start = self._best_start(cloud, res, starts, ms)
        if T_start is None:
            return res, None
        polished = self.tracker.track(cloud, T_start)
        _add(ms, "starts.polish", polished.stage_ms)
        if not polished.ok:
            return res, None
        t0 = time.perf_counter()  # the subset's verdict, checked on all the points
        better = self.tracker.fit_cost(cloud, polished.T_cam_target) < self.tracker.fit_cost(cloud, res.T_cam_target)
        ms["starts.fit"] += (time.perf_counter() - t0) * 1e3
        if not better or not self._start_seen(frame, polished.T_cam_target, res.T_cam_target, ms):
            return res, None
        return polished, polished.T_cam_target @ se3.invert(res.T_cam_target)

    def _start_seen(self, frame: StereoFrame | None, T_start: np.ndarray, T_res: np.ndarray, ms) -> bool:
        """``start_edges``: the start's visible creases lie no farther from the left image's edges
        than the prediction's (``EdgeScorer.score``); True where that is off or there is no image."""
        if not self.cfg.start_edges or frame is None or not hasattr(self.acquirer, "edge_scorer"):
            return True
        return _edge_score_gap(self.acquirer.edge_scorer, frame, T_start, T_res, ms, "starts.edges") >= 0

    def _capped_alternative(self, frame, cloud: SparseCloud, T_pred: np.ndarray, res: PoseResult, ms) -> PoseResult:
        """With ``capped_alternative``, below ``capped_within_m`` and while not deciding: ICP from the
        prediction with the gate capped too, and of the two poses the one whose visible creases lie
        nearer the left image's edges (``EdgeScorer.score``). Close in, a third of the edge stereo's
        points on foil can lie centimetres off the surface; the adaptive gate over them lets ICP
        slide (mv_radarsat_rbar_sun70 at 3.8 m: 2.8 cm / 1.3 deg off from the truth), a capped gate
        does not but cannot come back from a slide larger than itself (``variants/gate_cap.yaml``);
        the image decides between them."""
        if self.capped is None or self.hyps or not res.ok or frame is None:  # no image, no choice
            return res
        if float(np.linalg.norm(T_pred[:3, 3])) >= self.cfg.capped_within_m:
            return res
        alt = self.capped.track(cloud, T_pred)
        _add(ms, "capped", alt.stage_ms)
        if not alt.ok or se3.pose_distance(alt.T_cam_target, res.T_cam_target) < 1e-4:
            return res
        better = (
            _edge_score_gap(self.acquirer.edge_scorer, frame, alt.T_cam_target, res.T_cam_target, ms, "capped.edges")
            > 0
        )
        return alt if better else res

    def _best_start(self, cloud: SparseCloud, res: PoseResult, starts, ms: dict[str, float]) -> np.ndarray | None:
        """The extra starts tracked on ``start_points`` of the points; the pose of the one whose fit
        there beats the prediction's result by ``start_margin``, the best such, or None."""
        t0 = time.perf_counter()
        sub = _spread(cloud.points_cam_m, self.cfg.start_points)
        best_T, best_cost = None, self.tracker.fit_cost(sub, res.T_cam_target)
        bar = (1.0 - self.cfg.start_margin) * best_cost
        fit_ms = (time.perf_counter() - t0) * 1e3
        tol = self.cfg.start_tol_factor or None
        results, stage_ms = self._track_all(sub, [T0 for _, T0 in starts], tol)
        _add(ms, "starts", stage_ms)
        for r in results:
            if not r.ok:
                continue
            t0 = time.perf_counter()
            c = self.tracker.fit_cost(sub, r.T_cam_target)
            fit_ms += (time.perf_counter() - t0) * 1e3
            if c < bar and c < best_cost:
                best_T, best_cost = r.T_cam_target, c
        ms["starts.fit"] = ms.get("starts.fit", 0.0) + fit_ms
        return best_T

    def _track_all(
        self, cloud, inits, grid_tol_factor: float | None = None
    ) -> tuple[list[PoseResult], dict[str, float]]:
        """``[tracker.track(cloud, T) for T in inits]``, as one batch where the tracker has one
        (``track_many``: the same poses up to the order of floating-point sums, with the grid
        phase's stop ``grid_tol_factor`` where given; a tracker without a batch uses its own), and
        the stage timings of them all."""
        inits = list(inits)
        many = getattr(self.tracker, "track_many", None)
        if many is not None:
            results = many(cloud, inits, grid_tol_factor)
            return results, (results[0].stage_ms if results else {})  # each carries the whole batch's
        results = [self.tracker.track(cloud, T0) for T0 in inits]
        return results, _summed(r.stage_ms for r in results)

    def _starts(self, cloud: SparseCloud, T_pred: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """The extra ICP starts: (stage name, T_cam_target) offset sideways or turned about the centroid."""
        out = []
        step_m = self.cfg.lateral_step_frac * float(np.linalg.norm(T_pred[:3, 3]))
        for dx, dy in LATERAL_STARTS[: self.cfg.lateral_starts]:
            T0 = T_pred.copy()
            T0[:3, 3] += step_m * np.array([dx, dy, 0.0])
            out.append(("lateral", T0))
        if self.cfg.rotation_starts:
            c = cloud.points_cam_m.mean(axis=0)
            for axis in ROTATION_STARTS[: self.cfg.rotation_starts]:
                R = se3.so3_exp(np.radians(self.cfg.rotation_step_deg) * np.asarray(axis, float))
                out.append(("rotation", se3.make_T(R, c - R @ c) @ T_pred))
        return out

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


def _edge_score_gap(scorer, frame: StereoFrame, T_a: np.ndarray, T_b: np.ndarray, ms: dict, stage: str) -> float:
    """``EdgeScorer.score`` of ``T_a`` minus that of ``T_b`` on the left image (positive: ``T_a``'s
    visible creases lie nearer its edges), timed as ``stage``."""
    t0 = time.perf_counter()
    dist = scorer.distance_map(frame.left, frame.bit_depth)
    gap = scorer.score(T_a, dist) - scorer.score(T_b, dist)
    ms[stage] = ms.get(stage, 0.0) + (time.perf_counter() - t0) * 1e3
    return gap


def translation_weakness(grid, points_cam_m: np.ndarray, T_cam_target: np.ndarray) -> tuple[float, np.ndarray]:
    """How well the points pin the pose's translation under point-to-plane ICP: the smallest over the
    largest eigenvalue of the scatter of the model normals at the points' closest model points
    (sum n n^T, camera frame), and the weakest direction (unit (3,), camera frame). A flat face gives
    about 0 for both directions in its plane; a box corner, 1 / 3 at most."""
    return normals_weakness(surface_normals(grid, points_cam_m, T_cam_target)[1])


def normals_weakness(normals_cam: np.ndarray) -> tuple[float, np.ndarray]:
    """``translation_weakness`` from the normals (M, 3) themselves."""
    if len(normals_cam) < 3:
        return 1.0, np.array([0.0, 0.0, 1.0])
    w, V = np.linalg.eigh(normals_cam.T @ normals_cam)
    return float(w[0] / max(w[-1], 1e-12)), V[:, 0]


def slide_offset(scorer, dist: np.ndarray, T0: np.ndarray, step_cam_m: np.ndarray, reach_px: int) -> float | None:
    """The multiple of ``step_cam_m`` (one pixel of image motion, camera frame) within ``reach_px``
    that brings the pose's visible creases nearest the edges of the distance map ``dist``
    (``scorer.chamfer_px``): every 2nd step, then the neighbours of the best. None unless it is a
    clear minimum away from 0 and inside the search (not at its ends: measured on
    mv_radarsat_interface_highsun at 3.5-2 m, with the bus's ends out of view, the best lay at
    21-33 px of a 32 px reach and slid the track 9 cm off), ``SLIDE_MARGIN_PX`` below the start's
    chamfer and ``SLIDE_CONTRAST`` x the median over the search (flat or noisy edges move nothing)."""
    offsets = np.arange(-reach_px, reach_px + 1, 2)
    costs = scorer.chamfer_shifted_px(T0, offsets[:, None] * step_cam_m, dist)
    k = int(np.argmin(costs))
    o, c = float(offsets[k]), float(costs[k])
    near = np.array([o - 1, o + 1])
    for f, cf in zip(near, scorer.chamfer_shifted_px(T0, near[:, None] * step_cam_m, dist), strict=True):
        if cf < c:
            o, c = float(f), float(cf)
    c0 = float(costs[offsets == 0][0])
    if o == 0 or abs(o) >= reach_px - 2:  # none, or at the end of the search: a slope, not a minimum
        return None
    if c > c0 - SLIDE_MARGIN_PX or c > SLIDE_CONTRAST * float(np.median(costs)):
        return None
    return o


def _same(a: Hypothesis, b: Hypothesis) -> bool:
    """Two hypotheses that have converged to one pose (5 deg, 5 % of the range)."""
    dt_m, dr = _jump(a.T_cam_target, b.T_cam_target)
    return dr < 5.0 and dt_m < 0.05 * float(np.linalg.norm(a.T_cam_target[:3, 3]))


def _jump(T_pred: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    """(metres, degrees) between a prediction and a tracked pose."""
    return float(np.linalg.norm(T[:3, 3] - T_pred[:3, 3])), se3.rotation_angle_deg(T_pred[:3, :3].T @ T[:3, :3])


def _summed(stage_ms) -> dict[str, float]:
    """Stage timings (an iterable of dicts) added up by stage."""
    out: dict[str, float] = {}
    for d in stage_ms:
        for k, v in d.items():
            out[k] = out.get(k, 0.0) + v
    return out


HINT_DISTANCE = 0.3  # m + rad (se3.pose_distance): an acquired pose this near a hint came from it


def _add(ms: dict[str, float], prefix: str, stage_ms: dict[str, float]) -> None:
    for k, v in stage_ms.items():
        ms[f"{prefix}.{k}"] = ms.get(f"{prefix}.{k}", 0.0) + v


def view_fraction(scorer, T_cam_target: np.ndarray) -> float:
    """Share of the model's silhouette at the pose (``SilhouetteScorer``, at its working resolution
    for the pose's range) that lies inside the image, from a canvas three images wide and high
    centred on it (a silhouette beyond the canvas counts as outside)."""
    K, (w, h) = scorer.working(float(np.linalg.norm(T_cam_target[:3, 3])))
    K_canvas = K.copy()
    K_canvas[:2, 2] += (w, h)
    sil = scorer.silhouette(T_cam_target, LitMask(np.zeros((3 * h, 3 * w), bool), 0, K_canvas))
    total = np.count_nonzero(sil)
    return float(np.count_nonzero(sil[h : 2 * h, w : 2 * w]) / total) if total else 0.0


def _spread(points: np.ndarray, n: int) -> np.ndarray:
    """``n`` of the points (N, 3), spread evenly through the array (all of them where n is 0 or
    at least N)."""
    if n <= 0 or n >= len(points):
        return points
    return points[np.unique(np.linspace(0, len(points) - 1, n).astype(int))]
