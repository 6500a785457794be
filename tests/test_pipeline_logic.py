"""The pipeline's control logic without rendering: fake components registered by name play a
scripted world (poses, failures, flips) and the tests check the supervisor's modes, the output's
source, agreement and re-seeding, losses and re-acquisition, handover and departure, and the
fault-injection knobs. Table-driven: each case is a script and the expected events."""

from __future__ import annotations

import dataclasses
import itertools
import time
from dataclasses import dataclass, field

import numpy as np
import pytest

from algorithms.base import ACQUISITION, MOTION, STEREO, TARGETS, TRACKING, ComponentConfig
from algorithms.config import StageChoice, VariantSpec
from algorithms.motion import MotionResult
from algorithms.pipeline import Pipeline
from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.estimates import Mode, PoseResult, SparseCloud, Status, TargetResult
from harness.core.types import StereoFrame


@dataclass
class World:
    """The script: per frame the interface range, and what each fake module does."""

    ranges_m: list[float]
    stereo_fails: set[int] = field(default_factory=set)
    unsafe: set[int] = field(default_factory=set)
    acq_rejects: set[int] = field(default_factory=set)
    track_rejects: set[int] = field(default_factory=set)
    track_jumps: set[int] = field(default_factory=set)
    medium_flipped: set[int] = field(default_factory=set)  # medium range's pose turned 180 deg
    wobble_deg: float = 0.0  # tracked poses turned about the camera's y axis by +- this, alternately
    short_visible_below_m: float = 2.4
    short_fails: set[int] = field(default_factory=set)
    short_rot_sd_deg: float = float("nan")  # the dots' pose's rotation standard deviation
    short_flipped: set[int] = field(default_factory=set)  # the dots' pose turned 180 deg (glints taken for dots)
    T_target_interface: np.ndarray = field(default_factory=lambda: np.eye(4))
    seen_hints: list = field(default_factory=list)
    tracked_from: dict = field(default_factory=dict)
    acquired: list = field(default_factory=list)
    acq_hints: dict = field(default_factory=dict)  # frame -> the hints its acquisition was given

    def T(self, i: int) -> np.ndarray:
        """Truth: the interface on the optical axis at the scripted range."""
        return se3.make_T(np.eye(3), [0.0, 0.0, self.ranges_m[i]]) @ se3.invert(self.T_target_interface)


WORLD: World | None = None
FLIP = se3.make_T(se3.so3_exp(np.array([0.0, np.pi, 0.0])), np.zeros(3))


class _Cfg(ComponentConfig):
    pass


@STEREO.register("fake_stereo")
class FakeStereo:
    Config = _Cfg

    def __init__(self, config: _Cfg, rig: StereoRig):
        self.rig = rig

    def reset(self) -> None: ...

    def compute(self, frame: StereoFrame) -> SparseCloud:
        if frame.index in WORLD.stereo_fails:
            return SparseCloud(status=Status.NO_ESTIMATE, reason="too few edges")
        pts = (WORLD.T(frame.index) @ np.c_[np.random.default_rng(0).normal(size=(50, 3)) * 0.3, np.ones(50)].T).T
        return SparseCloud(status=Status.OK, points_cam_m=pts[:, :3], stage_ms={"match": 1.0})


@MOTION.register("fake_motion")
class FakeMotion:
    Config = _Cfg

    def __init__(self, config: _Cfg):
        self.n = 0

    def reset(self) -> None:
        self.n = 0

    def update(self, frame: StereoFrame, cloud: SparseCloud) -> MotionResult:
        self.n += 1
        safe = frame.index not in WORLD.unsafe
        return MotionResult(status=Status.OK, T_cur_prev=np.eye(4), v_mps=np.zeros(3), omega_dps=np.zeros(3),
                            safe=safe, n_frames=self.n, points_cam_m=cloud.points_cam_m)  # fmt: skip


@ACQUISITION.register("fake_acquisition")
class FakeAcquisition:
    Config = _Cfg

    def __init__(self, config: _Cfg, model):
        self.model = model

    def acquire(self, points, image=None, bit_depth=12, hints=(), hint_cloud=None) -> PoseResult:
        i = WORLD.current
        WORLD.acquired.append(i)
        WORLD.acq_hints[i] = list(hints)
        if i in WORLD.acq_rejects:
            return PoseResult(status=Status.REJECTED, reason="confidence 0.10 below 0.5", confidence=0.1)
        T = WORLD.T(i) @ FLIP if i in WORLD.medium_flipped else WORLD.T(i)
        return PoseResult(status=Status.OK, confidence=0.9, T_cam_target=T, inlier_fraction=0.9)


@TRACKING.register("fake_tracking")
class FakeTracking:
    Config = _Cfg

    def __init__(self, config: _Cfg, model):
        self.model = model

    def track(self, cloud, T_pred) -> PoseResult:
        i = WORLD.current
        WORLD.tracked_from[i] = T_pred
        if i in WORLD.track_rejects:
            return PoseResult(status=Status.REJECTED, reason="inlier fraction 0.20 below 0.5", confidence=0.2)
        T = WORLD.T(i) @ FLIP if i in WORLD.medium_flipped else WORLD.T(i)
        if i in WORLD.track_jumps:
            T = se3.make_T(np.eye(3), [2.0, 0.0, 0.0]) @ T
        if WORLD.wobble_deg:
            T = _turned_about_centre(T, (-1) ** i * WORLD.wobble_deg)
        return PoseResult(status=Status.OK, confidence=0.8, T_cam_target=T, rms_m=0.01, inlier_fraction=0.8)


class _Predictor:
    T = None


@TARGETS.register("fake_targets")
class FakeTargets:
    Config = _Cfg

    def __init__(self, config: _Cfg, model):
        self.predictor = _Predictor()

    def reset(self) -> None:
        self.predictor.T = None

    def step(self, left, bit_depth, t_s, right, hint) -> TargetResult:
        i = WORLD.current
        WORLD.seen_hints.append(hint is not None)
        if WORLD.ranges_m[i] > WORLD.short_visible_below_m or i in WORLD.short_fails:
            return TargetResult(status=Status.NO_ESTIMATE, reason="no dots")
        T = WORLD.T(i) @ FLIP if i in WORLD.short_flipped else WORLD.T(i)
        self.predictor.T = T
        return TargetResult(status=Status.OK, confidence=0.95, T_cam_target=T, reproj_rms_px=0.2, n_dots=5,
                            rot_sd_deg=WORLD.short_rot_sd_deg)  # fmt: skip


def _turned_about_centre(T: np.ndarray, deg: float) -> np.ndarray:
    """``T`` with the target turned by ``deg`` about the camera's y axis through its origin."""
    R = se3.so3_exp(np.radians(deg) * np.array([0.0, 1.0, 0.0]))
    return se3.make_T(R @ T[:3, :3], T[:3, 3])


FAKE = {stage: StageChoice(name=f"fake_{stage}") for stage in ("stereo", "motion", "acquisition", "tracking")}


def _variant(**over) -> VariantSpec:
    return VariantSpec(name="fake", targets=StageChoice(name="fake_targets"), **(FAKE | over))


@pytest.fixture(scope="module")
def model():
    from renderers.assets import build_target_model

    return build_target_model("cubesat", n_surface_points=200)


def _run(world: World, model, variant: VariantSpec | None = None, faults=None) -> list:
    """Step a pipeline of fakes through the script; (estimate, supervisor state after) per frame."""
    global WORLD
    WORLD = dataclasses.replace(world, T_target_interface=model.T_target_interface)
    rig = StereoRig.parallel(CameraIntrinsics.from_hfov(64, 48, 40.0), 0.3)
    p = Pipeline(variant or _variant(), rig, model)
    stepper = p
    if faults is not None:
        from harness.experiment import with_faults

        stepper = with_faults(p, faults)
    out = []
    img = np.zeros((48, 64), np.uint16)
    for i in range(len(world.ranges_m)):
        WORLD.current = i
        est = stepper.step(StereoFrame(i, 0.5 * i, img, img, 2.0, 12))
        out.append((est, p.supervisor.state))
    return out


def _approach(n: int = 80, start: float = 20.0, end: float = 0.05) -> list[float]:
    """A closing at constant speed (steps well inside the tracker's jump gate)."""
    return list(np.linspace(start, end, n))


def test_approach_runs_the_modes_in_order_and_hands_over(model):
    world = World([*_approach(), 0.2, 0.15, 0.1, 0.08])
    out = _run(world, model)
    modes = [str(e.mode) for e, _ in out]
    order = [m.value for m in Mode]
    seen = list(dict.fromkeys(modes))
    assert seen == ["mr_acquire", "mr_track", "overlap", "sr_track", "contact"], seen
    assert all(order.index(a) <= order.index(b) for a, b in itertools.pairwise(modes))
    # medium range: motion frames without a pose, one acquisition, then tracking
    first = next(k for k, (e, _) in enumerate(out) if e.status is Status.OK)
    assert all("motion: accumulating" in e.reason for e, _ in out[:first])
    assert WORLD.acquired == [first] and out[first][0].source == "medium" and first + 1 in WORLD.tracked_from
    # in the overlap the short-range pose is the output; both agree, so the handover happens
    assert {e.source for e, _ in out if str(e.mode) == "overlap" and e.status is Status.OK} == {"short"}
    assert all(e.status is Status.OK for e, _ in out[first:])
    assert all(np.allclose(e.T_cam_target, WORLD.T(k)) for k, (e, _) in enumerate(out) if e.status is Status.OK)


@pytest.mark.parametrize(
    ("sd_deg", "limit_deg", "source"), [(2.0, 0.0, "short"), (0.5, 1.0, "short"), (2.0, 1.0, "medium")]
)
def test_the_overlap_outputs_the_dots_pose_only_where_its_rotation_holds(model, sd_deg, limit_deg, source):
    """``overlap_short_sd_deg``: in the overlap the dots' pose is output before medium range's only
    where its rotation standard deviation is at most that (0: always); the handover to short range
    (agreement) and short range's own output after it are the same either way."""
    from algorithms.supervisor import SupervisorConfig

    world = dataclasses.replace(World([*_approach(), 0.2, 0.15, 0.1, 0.08]), short_rot_sd_deg=sd_deg)
    out = _run(world, model, _variant(supervisor=SupervisorConfig(overlap_short_sd_deg=limit_deg)))
    assert {e.source for e, _ in out if str(e.mode) == "overlap" and e.status is Status.OK} == {source}
    short = [e for e, _ in out if str(e.mode) == "sr_track"]
    assert short and all(e.source == "short" for e in short)
    assert out[-1][0].mode == Mode.CONTACT
    assert all(e.extras.get("dots_rot_sd_deg") == sd_deg for e, _ in out if e.source == "short")


@pytest.mark.parametrize("within_m", [0.0, 5.0])
def test_close_in_the_dots_pose_is_handed_to_the_acquisition(model, within_m):
    """``acquire_hints_within_m``: while medium range acquires (every attempt rejected here) and the
    last stereo points lie within that depth, the dots' pose of the frame is the acquisition's one
    hint; farther out, with the dots unseen, or with the limit at 0, there is none."""
    from algorithms.supervisor import SupervisorConfig

    ranges = list(np.linspace(8.0, 3.0, 16))
    world = World(ranges, acq_rejects=set(range(16)), short_visible_below_m=4.0)
    _run(world, model, _variant(supervisor=SupervisorConfig(acquire_hints_within_m=within_m)))
    assert sorted(WORLD.acq_hints) == list(range(2, 16))  # every frame after the motion frames
    for i, hints in WORLD.acq_hints.items():
        expected = within_m > 0 and ranges[i - 1] < within_m and ranges[i] <= 4.0  # the last cloud's depth
        assert len(hints) == int(expected), (i, ranges[i], hints)
        if hints:
            assert np.allclose(hints[0], WORLD.T(i))


@ACQUISITION.register("fake_scored_acquisition")
class ScoredAcquisition(FakeAcquisition):
    """The fake acquisition with a points fit: 0.9 at the frame's truth, 0.05 elsewhere."""

    def score_poses(self, points, poses, image, silhouette=True, **kw) -> list[float]:
        return [0.9 if np.allclose(T, WORLD.T(WORLD.current)) else 0.05 for T in poses]


@pytest.mark.parametrize("limit", [0.0, 0.3])
def test_a_dots_pose_that_the_stereo_points_do_not_fit_is_refused_while_medium_range_has_none(model, limit):
    """``short_confirm_inliers``: in the overlap, with every medium-range attempt rejected, a dots'
    pose turned half round (glints taken for dots) is output at limit 0 and refused at 0.3 (0.05 of
    the points fit it), where the right one (0.9) stands either way."""
    from algorithms.supervisor import SupervisorConfig

    ranges = list(np.linspace(3.0, 1.8, 14))
    world = World(ranges, acq_rejects=set(range(14)), short_visible_below_m=2.4, short_flipped={7, 8, 9})
    v = _variant(acquisition=StageChoice(name="fake_scored_acquisition"))
    out = _run(world, model, v.model_copy(update={"supervisor": SupervisorConfig(short_confirm_inliers=limit)}))
    assert [str(e.mode) for e, _ in out[7:10]] == ["overlap"] * 3
    for i in (7, 8, 9):  # the first dots seen, medium range without a pose
        e = out[i][0]
        if limit:
            assert e.status is not Status.OK and "fit the dots' pose" in e.reason, e.reason
        else:
            assert _ok(e) and e.source == "short" and np.allclose(e.T_cam_target, WORLD.T(i) @ FLIP)
    e = out[10][0]  # the right dots: they stand either way
    assert _ok(e) and e.source == "short" and np.allclose(e.T_cam_target, WORLD.T(10)), e.reason


def _ok(e) -> bool:
    return e.status is Status.OK and e.T_cam_target is not None


CASES = {
    # name: (world, check)
    "stereo failure": (
        World(_approach(12, 12.0, 10.0), stereo_fails={5}),
        lambda o: o[5][0].reason == "medium: stereo: too few edges",
    ),
    "acquisition rejected, retried": (
        World(_approach(12, 12.0, 10.0), acq_rejects={2, 3}),
        lambda o: (
            o[2][0].status is Status.REJECTED
            and "medium: acquisition: confidence" in o[2][0].reason
            and WORLD.acquired == [2, 3, 4]
            and _ok(o[4][0])
        ),
    ),
    "jump rejected": (
        World(_approach(14, 12.0, 10.0), track_jumps={8}),
        lambda o: o[8][0].status is Status.REJECTED and "jump of 2.00 m" in o[8][0].reason and _ok(o[9][0]),
    ),
    "lost after max_lost, re-acquired": (
        World(_approach(20, 12.0, 10.0), track_rejects={6, 7, 8}),
        lambda o: (
            o[8][0].status is Status.LOST
            and "re-acquiring" in o[8][0].reason
            and any(k > 8 for k in WORLD.acquired[1:])
        ),
    ),
    "unsafe motion holds": (
        World([15.0] * 10, unsafe={2, 3, 4, 5}),
        lambda o: "hold" in [s for _, s in o] and "motion too fast" in o[3][0].reason,
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_medium_range_events(case, model):
    world, check = CASES[case]
    out = _run(world, model)
    assert check(out), [(k, e.status.value, str(e.mode), e.source, e.reason) for k, (e, _) in enumerate(out)]


def test_a_flipped_medium_pose_is_reseeded_from_the_visual_target(model):
    """A near-symmetric view: medium range tracks a half-turned pose; once the short range sees
    the dots, the gross conflict re-seeds medium range from the short-range pose."""
    r = _approach(50, 4.0, 1.0)
    k_vis = next(k for k, x in enumerate(r) if x < 2.4)
    world = World(r, medium_flipped=set(range(len(r))))
    world.short_visible_below_m = 2.4
    out = _run(world, model)
    # after the re-seed the tracker is started from the short-range (true) pose
    later = [k for k in WORLD.tracked_from if k > k_vis + 1]
    assert later and np.allclose(WORLD.tracked_from[later[0]][:3, :3], WORLD.T(later[0])[:3, :3], atol=1e-6)
    assert any(s == "overlap" for _, s in out)


def test_departure_hands_the_pose_back_to_medium_range(model):
    r = list(np.linspace(0.5, 6.0, 40))
    world = World(r)
    from algorithms.supervisor import Supervisor

    out = []
    global WORLD
    WORLD = dataclasses.replace(world, T_target_interface=model.T_target_interface)
    rig = StereoRig.parallel(CameraIntrinsics.from_hfov(64, 48, 40.0), 0.3)
    p = Pipeline(_variant(), rig, model)
    p.supervisor = Supervisor(p.variant.supervisor, initial=Mode.SR_TRACK)
    img = np.zeros((48, 64), np.uint16)
    for i in range(len(r)):
        WORLD.current = i
        out.append((p.step(StereoFrame(i, 0.5 * i, img, img, 2.0, 12)), p.supervisor.state))
    states = list(dict.fromkeys(s for _, s in out))
    assert states[:3] == ["sr_track", "overlap", "mr_track"], states
    k = next(i for i, (_, s) in enumerate(out) if s == "overlap")
    # medium range was seeded with the short-range pose, so it tracks at once (no re-acquisition)
    assert not WORLD.acquired
    assert any(e.source == "medium" for e, _ in out[k:]) and any(i > k for i in WORLD.tracked_from)


def test_fault_injection_wraps_the_pipeline(model):
    """The harness's faults: output noise and a per-frame slowdown, the pipeline left unchanged."""
    from harness.experiment import with_faults
    from harness.faults import FaultInjection

    world = World(_approach(10, 12.0, 10.0))
    clean = _run(world, model)
    assert with_faults("p", FaultInjection()) == "p"  # nothing active: the pipeline itself
    noisy = _run(world, model, faults=FaultInjection(pose_noise_m=0.1, seed=3))
    k = next(i for i, (e, _) in enumerate(clean) if e.status is Status.OK)
    d = np.linalg.norm(noisy[k][0].T_cam_target[:3, 3] - clean[k][0].T_cam_target[:3, 3])
    assert 0.01 < d < 1.0
    assert [e.status for e, _ in noisy] == [e.status for e, _ in clean]
    biased = _run(world, model, faults=FaultInjection(pose_bias_m=(0.0, 0.02, 0.0)))
    d = biased[k][0].T_cam_target[:3, 3] - clean[k][0].T_cam_target[:3, 3]
    np.testing.assert_allclose(d, [0.0, 0.02, 0.0], atol=1e-12)  # exactly the bias, camera frame
    t0 = time.perf_counter()
    _run(world, model, faults=FaultInjection(delay_factor=3.0))
    slow = time.perf_counter() - t0
    t0 = time.perf_counter()
    _run(world, model)
    assert slow > time.perf_counter() - t0  # slower, never a timing figure


class _RivalCfg(ComponentConfig):
    max_rivals: int = 1


@ACQUISITION.register("fake_acq_rivals")
class FakeRivalAcquisition:
    """Acquisition whose winner is the half turn, with the truth handed on as the rival; the image
    scores the truth a little higher every frame (0.90 against 0.87, below the early margin)."""

    Config = _RivalCfg

    def __init__(self, config: _RivalCfg, model):
        self.cfg = config

    def acquire(self, points, image=None, bit_depth=12, hints=(), hint_cloud=None) -> PoseResult:
        i = WORLD.current
        WORLD.acquired.append(i)
        T = WORLD.T(i)
        return PoseResult(status=Status.OK, confidence=0.9, T_cam_target=T @ FLIP, alternatives=(T,))

    def score_poses(self, points, poses, image, silhouette=True) -> list[float]:
        return [0.87 if _flipped(T) else 0.90 for T in poses]


def _flipped(T) -> bool:
    return se3.rotation_angle_deg(T[:3, :3].T @ WORLD.T(WORLD.current)[:3, :3]) > 90


@TRACKING.register("fake_tracking_follow")
class FollowTracking(FakeTracking):
    """Converges to whichever of the truth and its half turn is nearer the prediction."""

    def track(self, cloud, T_pred) -> PoseResult:
        i = WORLD.current
        T = WORLD.T(i) @ FLIP if _flipped(T_pred) else WORLD.T(i)
        return PoseResult(status=Status.OK, confidence=0.8, T_cam_target=T, rms_m=0.01, inlier_fraction=0.8)


def test_rival_hypotheses_are_decided_on_the_image_over_frames(model):
    """The half turn wins acquisition by a hair; tracked beside it for 4 frames, the truth's higher
    image score decides, and no half-turned pose is ever output."""
    from algorithms.config import MediumRangeSettings

    world = World([15.0 - 0.1 * k for k in range(14)])
    v = _variant(
        acquisition=StageChoice(name="fake_acq_rivals", config={"max_rivals": 1}),
        tracking=StageChoice(name="fake_tracking_follow"),
        medium=MediumRangeSettings(rival_frames=4),
    )
    out = _run(world, model, v)
    ok = [(k, e) for k, (e, _) in enumerate(out) if e.status is Status.OK]
    assert ok and not any(_flipped_at(k, e.T_cam_target) for k, e in ok)
    k_acq = WORLD.acquired[0]
    deciding = [k for k, (e, _) in enumerate(out) if "deciding between 2 hypotheses" in e.reason]
    assert deciding == list(range(k_acq, k_acq + 3))  # 3 frames without a pose, the 4th decides
    assert ok[0][0] == k_acq + 3 and len(WORLD.acquired) == 1  # then tracking goes on, no re-acquisition
    # without rival frames the winner is output at once: the half turn
    with pytest.raises(ValueError, match="rival_frames"):
        _run(world, model, v.model_copy(update={"medium": MediumRangeSettings(rival_frames=0)}))


def _run_rivals(model, acquisition: str, world: World, **medium) -> list:
    """``_run`` with a fake acquisition that hands on one rival, the follow tracker and 4 rival frames."""
    from algorithms.config import MediumRangeSettings

    v = _variant(
        acquisition=StageChoice(name=acquisition, config={"max_rivals": 1}),
        tracking=StageChoice(name="fake_tracking_follow"),
        medium=MediumRangeSettings(rival_frames=4, **medium),
    )
    return _run(world, model, v)


PROVISIONAL_CASES = [
    ("fake_acq_rivals", 0.0),
    ("fake_acq_rivals", 0.02),
    ("fake_acq_rivals", 0.04),
    ("fake_acq_tie", 0.02),
]


@pytest.mark.parametrize(("acquisition", "provisional"), PROVISIONAL_CASES)
def test_the_leader_is_output_as_provisional_while_rivals_are_decided(model, acquisition, provisional):
    """``rival_provisional``: while the rivals are decided (the truth leads the half turn by 0.03 a
    frame, under the 0.05 that decides at once) the leader is output, marked provisional, where it
    leads by at least that; at 0 or above the lead, and in a tie, no pose until the 4th frame."""
    out = _run_rivals(model, acquisition, World([15.0 - 0.1 * k for k in range(14)]), rival_provisional=provisional)
    k_acq = WORLD.acquired[0]
    shown = acquisition == "fake_acq_rivals" and provisional == 0.02
    for k in range(k_acq, k_acq + 3):  # the 3 frames of deciding
        e = out[k][0]
        assert (e.status is Status.OK) is shown and (e.extras.get("provisional") == 1.0) is shown
        if shown:
            assert e.extras["rival_lead"] == pytest.approx(0.03) and not _flipped_at(k, e.T_cam_target)
        else:
            assert "deciding between 2 hypotheses" in e.reason
    decided = out[k_acq + 3][0]
    assert decided.status is Status.OK and "provisional" not in decided.extras


def _flipped_at(k: int, T) -> bool:
    return se3.rotation_angle_deg(T[:3, :3].T @ WORLD.T(k)[:3, :3]) > 90


@TRACKING.register("fake_tracking_sticky")
class StickyTracking(FakeTracking):
    """ICP that stays where it starts unless the start is within 2 cm sideways of the truth (a
    flat face that does not constrain a slide); ``fit_cost`` is the squared distance to the truth."""

    def track(self, cloud, T_pred) -> PoseResult:
        i = WORLD.current
        T = WORLD.T(i)
        if np.linalg.norm(T_pred[:2, 3] - T[:2, 3]) > 0.02:
            T = se3.make_T(T[:3, :3], np.r_[T_pred[:2, 3], T[2, 3]])  # range right, sideways stuck
        return PoseResult(status=Status.OK, confidence=0.8, T_cam_target=T, rms_m=0.01, inlier_fraction=0.8)

    def fit_cost(self, cloud, T) -> float:
        return float(np.sum((T[:3, 3] - WORLD.T(WORLD.current)[:3, 3]) ** 2))


@pytest.mark.parametrize("starts", [0, 4])
def test_lateral_starts_pull_a_stuck_track_back_to_the_better_fit(model, starts):
    """A track 5 cm off sideways stays there from the prediction; with lateral starts (4 cm steps
    at 10 m) the fit nearest the truth is kept every frame until the slide is gone."""
    from algorithms.config import MediumRangeSettings

    world = World([10.0] * 12)
    v = _variant(
        tracking=StageChoice(name="fake_tracking_sticky"),
        medium=MediumRangeSettings(lateral_starts=starts, lateral_step_frac=0.004),
    )
    global WORLD
    WORLD = dataclasses.replace(world, T_target_interface=model.T_target_interface)
    rig = StereoRig.parallel(CameraIntrinsics.from_hfov(64, 48, 40.0), 0.3)
    p = Pipeline(v, rig, model)
    med = p.medium
    errs = []
    T_pred = se3.make_T(np.eye(3), [0.05, 0.0, 0.0]) @ WORLD.T(0)
    for i in range(4):
        WORLD.current = i
        ms: dict = {}
        res, _ = med._track_from(SparseCloud(status=Status.OK, points_cam_m=np.zeros((50, 3))), T_pred, ms)
        errs.append(float(np.linalg.norm(res.T_cam_target[:3, 3] - WORLD.T(i)[:3, 3])))
        T_pred = res.T_cam_target
    if starts:
        assert errs[0] < 0.05 and errs[-1] < 0.02 and "starts.fit" in ms
    else:
        assert errs == pytest.approx([0.05] * 4)


# scored frames after acquisition, as measured on seed set 6 of the CI suite (medium entry): the
# truth's hypothesis starts 20 deg off and scores low until it has converged; the half turn leads
# on the mean of the first four frames, the truth on the last four
TRUTH_SCORES = [0.565, 0.662, 0.587, 0.729, 0.739, 0.765, 0.786, 0.827, 0.806, 0.868]
FLIP_SCORES = [0.559, 0.659, 0.662, 0.723, 0.718, 0.746, 0.778, 0.810, 0.809, 0.856]


@ACQUISITION.register("fake_acq_scripted_rivals")
class ScriptedRivalAcquisition(FakeRivalAcquisition):
    def acquire(self, points, image=None, bit_depth=12, hints=(), hint_cloud=None) -> PoseResult:
        self.k = 0
        return super().acquire(points, image)

    def score_poses(self, points, poses, image, silhouette=True) -> list[float]:
        k = min(self.k, len(TRUTH_SCORES) - 1)
        self.k += 1
        return [FLIP_SCORES[k] if _flipped(T) else TRUTH_SCORES[k] for T in poses]


@pytest.mark.parametrize("statistic", ["mean", "paired_median"])
def test_the_paired_median_decides_for_the_truth_that_one_bad_frame_costs_the_mean(model, statistic):
    """On the fourth scored frame the mean of all frames picks the half turn (the truth's one bad
    frame while it converged: 0.587 against 0.662); the median of the per-frame differences
    picks the truth, which led on three of the four frames."""
    out = _run_rivals(model, "fake_acq_scripted_rivals", World([16.0 - 0.1 * k for k in range(20)]),
                      rival_statistic=statistic)  # fmt: skip
    ok = [(k, e) for k, (e, _) in enumerate(out) if e.status is Status.OK]
    flipped = statistic == "mean"
    assert ok and all(_flipped_at(k, e.T_cam_target) == flipped for k, e in ok)
    assert ok[0][0] == WORLD.acquired[0] + 3  # the fourth scored frame decides, either way


@ACQUISITION.register("fake_acq_flipped")
class FlippedAcquisition(FakeRivalAcquisition):
    """Acquisition that outputs the half turn alone; its half turn is the truth, which the crease
    score rates higher (0.9 against 0.6)."""

    def acquire(self, points, image=None, bit_depth=12, hints=(), hint_cloud=None) -> PoseResult:
        WORLD.acquired.append(WORLD.current)
        return PoseResult(status=Status.OK, confidence=0.9, T_cam_target=WORLD.T(WORLD.current) @ FLIP)

    def half_turns(self, T_cam_target, points, through_points=False) -> list[np.ndarray]:
        return [T_cam_target @ FLIP]

    def score_poses(self, points, poses, image, silhouette=True, edges=False, bit_depth=12) -> list[float]:
        assert edges, "the flip check scores creases"
        return [0.6 if _flipped(T) else 0.9 for T in poses]


def _turned_round(out: list, expected: bool) -> tuple[list, int | None]:
    """(the frames with a pose, the frame the half-turned track turned round at): with
    ``expected``, exactly one turn and no half turn from it on; without, half turned throughout."""
    ok = [(k, e) for k, (e, _) in enumerate(out) if e.status is Status.OK]
    flipped = [_flipped_at(k, e.T_cam_target) for k, e in ok]
    if not expected:
        assert all(flipped)
        return ok, None
    turned = [k for k, e in ok if e.extras.get("flipped") == 1.0]
    assert len(turned) == 1 and not any(f for (k, _), f in zip(ok, flipped, strict=True) if k >= turned[0])
    return ok, turned[0]


@pytest.mark.parametrize("every", [0, 3])
def test_the_flip_check_turns_a_half_turned_track_round(model, every):
    """A track that started half turned: with ``flip_check_every`` the third tracked frame compares
    the pose with its half turn, which fits the image better, and takes it (recorded as
    ``flipped``); without it the half turn is output to the end."""
    from algorithms.config import MediumRangeSettings

    world = World([15.0 - 0.1 * k for k in range(16)])
    v = _variant(
        acquisition=StageChoice(name="fake_acq_flipped"),
        tracking=StageChoice(name="fake_tracking_follow"),
        medium=MediumRangeSettings(flip_check_every=every),
    )
    ok, _ = _turned_round(_run(world, model, v), expected=bool(every))
    if every:
        assert sum(e.extras.get("flip_check", 0.0) for _, e in ok) >= 2  # checked again later, kept


@TRACKING.register("fake_tracking_coarse_on_few")
class CoarseOnFewTracking(FollowTracking):
    """As ``fake_tracking_follow``, but 5 cm off along x when given a bare array of points (the
    flip check's quick first ICP on a few of them) instead of the frame's cloud."""

    def track(self, cloud, T_pred) -> PoseResult:
        r = super().track(cloud, T_pred)
        if isinstance(cloud, np.ndarray):
            T = r.T_cam_target.copy()
            T[0, 3] += 0.05
            r = dataclasses.replace(r, T_cam_target=T)
        return r


def test_a_quick_flip_check_tracks_the_half_turn_it_takes_afresh_on_all_the_points(model):
    """With ``flip_points`` the half turns' first ICP runs on a few points; the one that takes over
    is the best of them tracked again on the whole cloud (here 5 cm nearer the truth), not the
    quick result."""
    from algorithms.config import MediumRangeSettings

    world = World([15.0 - 0.1 * k for k in range(16)])
    v = _variant(
        acquisition=StageChoice(name="fake_acq_flipped"),
        tracking=StageChoice(name="fake_tracking_coarse_on_few"),
        medium=MediumRangeSettings(flip_check_every=3, flip_points=10),
    )
    out = _run(world, model, v)
    turned = [(k, e) for k, (e, _) in enumerate(out) if e.extras.get("flipped") == 1.0]
    assert len(turned) == 1
    k, e = turned[0]
    np.testing.assert_allclose(e.T_cam_target, WORLD.T(k), atol=1e-9)


SLIP = se3.make_T(np.eye(3), np.array([0.03, 0.0, 0.0]))  # a track slid 3 cm off the truth


def _at_truth(T) -> bool:
    return bool(np.abs(T - WORLD.T(WORLD.current)).max() < 1e-9)


@ACQUISITION.register("fake_acq_slipped")
class SlippedAcquisition(FlippedAcquisition):
    """Acquisition 3 cm off the truth; the image scores the truth 0.85, its half turn 0.80 and any
    other pose (the slid track) 0.70: a half turn beats the slid track by more than the margin."""

    def acquire(self, points, image=None, bit_depth=12, hints=(), hint_cloud=None) -> PoseResult:
        WORLD.acquired.append(WORLD.current)
        return PoseResult(status=Status.OK, confidence=0.9, T_cam_target=SLIP @ WORLD.T(WORLD.current))

    def score_poses(self, points, poses, image, silhouette=True, edges=False, bit_depth=12) -> list[float]:
        return [0.80 if _flipped(T) else 0.85 if _at_truth(T) else 0.70 for T in poses]


@TRACKING.register("fake_tracking_slipping")
class SlippingTracking(FollowTracking):
    """From a half-turned start: the half-turned truth; from a start at the truth: the truth; from
    any other start: 3 cm off the truth (a track that slid and stays slid)."""

    def track(self, cloud, T_pred) -> PoseResult:
        T = WORLD.T(WORLD.current)
        T = T @ FLIP if _flipped(T_pred) else T if _at_truth(T_pred) else SLIP @ T
        return PoseResult(status=Status.OK, confidence=0.8, T_cam_target=T, rms_m=0.01, inlier_fraction=0.8)


@pytest.mark.parametrize("turn_back", [False, True])
def test_a_slid_track_is_not_turned_round_when_its_turn_back_fits_better(model, turn_back):
    """A slid track (0.70) loses the flip check to its half turn (0.80); turned back, that half
    turn converges on the truth (0.85), which it does not beat by the margin: with
    ``flip_turn_back`` the flip is refused and the truth goes on; without, the half turn is taken."""
    from algorithms.config import MediumRangeSettings

    world = World([15.0 - 0.1 * k for k in range(16)])
    v = _variant(
        acquisition=StageChoice(name="fake_acq_slipped"),
        tracking=StageChoice(name="fake_tracking_slipping"),
        medium=MediumRangeSettings(flip_check_every=3, flip_turn_back=turn_back),
    )
    out = _run(world, model, v)
    ok = [(k, e) for k, (e, _) in enumerate(out) if e.status is Status.OK]
    checked = [k for k, e in ok if e.extras.get("flip_check") == 1.0]
    assert checked
    k0 = checked[0]
    if not turn_back:
        assert out[k0][0].extras.get("flipped") == 1.0 and _flipped_at(k0, out[k0][0].T_cam_target)
        return
    assert not any(_flipped_at(k, e.T_cam_target) for k, e in ok)
    assert out[k0][0].extras.get("flip_refused") == 1.0
    np.testing.assert_allclose(out[k0][0].T_cam_target, WORLD.T(k0), atol=1e-9)


@TRACKING.register("fake_tracking_turned")
class TurnedTracking(FakeTracking):
    """ICP that stays where it starts unless the start is turned less than 1 deg from the truth (a
    basin turned about the visible face); ``fit_cost`` grows with the turn from the truth, 1e-4
    below the start's cost for a start that did not move (the margin test)."""

    def track(self, cloud, T_pred) -> PoseResult:
        T = WORLD.T(WORLD.current)
        if se3.rotation_angle_deg(T_pred[:3, :3].T @ T[:3, :3]) > 1.0:
            T = T_pred
        return PoseResult(status=Status.OK, confidence=0.8, T_cam_target=T, rms_m=0.01, inlier_fraction=0.8)

    def fit_cost(self, cloud, T) -> float:
        return 1.0 + se3.rotation_angle_deg(T[:3, :3].T @ WORLD.T(WORLD.current)[:3, :3])


@pytest.mark.parametrize("starts", [0, 2])
def test_rotation_starts_turn_a_stuck_track_into_the_better_basin(model, starts):
    """A track turned 1.8 deg about the camera's vertical through the points stays there from the
    prediction; with two starts turned +-2 deg about the points' centroid, the one that reaches the
    truth's basin is kept, and the turn is about the points (the translation follows it)."""
    from algorithms.config import MediumRangeSettings

    global WORLD
    WORLD = dataclasses.replace(World([10.0] * 4), T_target_interface=model.T_target_interface)
    v = _variant(
        tracking=StageChoice(name="fake_tracking_turned"),
        medium=MediumRangeSettings(rotation_starts=starts, rotation_step_deg=2.0),
    )
    med = Pipeline(v, StereoRig.parallel(CameraIntrinsics.from_hfov(64, 48, 40.0), 0.3), model).medium
    WORLD.current = 0
    T = WORLD.T(0)
    c = T[:3, 3] + np.array([0.0, 0.0, -1.0])  # the stereo points: a face 1 m in front of the origin
    R = se3.so3_exp(np.radians(1.8) * np.array([0.0, 1.0, 0.0]))
    T_pred = se3.make_T(R, c - R @ c) @ T
    pts = c + np.random.default_rng(0).normal(0.0, 0.01, (50, 3))
    ms: dict = {}
    res, _ = med._track_from(SparseCloud(status=Status.OK, points_cam_m=pts), T_pred, ms)
    err_deg = se3.rotation_angle_deg(res.T_cam_target[:3, :3].T @ T[:3, :3])
    err_m = float(np.linalg.norm(res.T_cam_target[:3, 3] - T[:3, 3]))
    if starts:
        assert err_deg < 1e-9 and err_m < 1e-9 and "starts.fit" in ms
    else:
        assert err_deg == pytest.approx(1.8) and err_m == pytest.approx(np.radians(1.8) * 1.0, rel=0.01)


class _EdgesAt:
    """An edge scorer whose crease score is 1 at ``T_best`` and falls by 0.1 per degree away."""

    def __init__(self, T_best: np.ndarray):
        self.T_best = T_best

    def distance_map(self, image, bit_depth):
        return None

    def score(self, T, dist) -> float:
        return 1.0 - 0.1 * se3.rotation_angle_deg(T[:3, :3].T @ self.T_best[:3, :3])


@pytest.mark.parametrize("edges_at", ["truth", "prediction"])
def test_start_edges_keeps_a_start_only_where_the_image_agrees(model, edges_at):
    """``start_edges``: a start that fits the points better (the truth's basin, 1.8 deg from the
    prediction) replaces the prediction's pose where its creases score at least as well on the
    image, and not where the image prefers the prediction's pose (on a few dozen points a start
    8 deg off fitted 5 % better: mv_radarsat_rbar_sun70 at 3.2 m)."""
    from algorithms.config import MediumRangeSettings

    global WORLD
    WORLD = dataclasses.replace(World([10.0] * 4), T_target_interface=model.T_target_interface)
    v = _variant(
        tracking=StageChoice(name="fake_tracking_turned"),
        medium=MediumRangeSettings(rotation_starts=2, rotation_step_deg=2.0, start_edges=True),
    )
    med = Pipeline(v, StereoRig.parallel(CameraIntrinsics.from_hfov(64, 48, 40.0), 0.3), model).medium
    WORLD.current = 0
    T = WORLD.T(0)
    c = T[:3, 3] + np.array([0.0, 0.0, -1.0])
    R = se3.so3_exp(np.radians(1.8) * np.array([0.0, 1.0, 0.0]))
    T_pred = se3.make_T(R, c - R @ c) @ T
    med.acquirer.edge_scorer = _EdgesAt(T if edges_at == "truth" else T_pred)
    pts = c + np.random.default_rng(0).normal(0.0, 0.01, (50, 3))
    img = np.zeros((48, 64), np.uint16)
    ms: dict = {}
    res, moved = med._track_from(
        SparseCloud(status=Status.OK, points_cam_m=pts), T_pred, ms, StereoFrame(0, 0.0, img, img, 2.0, 12)
    )
    err_deg = se3.rotation_angle_deg(res.T_cam_target[:3, :3].T @ T[:3, :3])
    assert "starts.edges" in ms
    if edges_at == "truth":
        assert err_deg < 1e-9 and moved is not None
    else:
        assert err_deg == pytest.approx(1.8) and moved is None


def test_a_start_that_fits_only_marginally_better_does_not_take_over(model):
    """``start_margin``: a start's fit must beat the prediction's by that fraction."""
    from algorithms.config import MediumRangeSettings

    global WORLD
    WORLD = dataclasses.replace(World([10.0] * 4), T_target_interface=model.T_target_interface)
    rig = StereoRig.parallel(CameraIntrinsics.from_hfov(64, 48, 40.0), 0.3)
    WORLD.current = 0
    T = WORLD.T(0)
    R = se3.so3_exp(np.radians(1.8) * np.array([0.0, 1.0, 0.0]))
    T_pred = se3.make_T(R, np.zeros(3)) @ T  # cost 2.8; a start reaching the truth costs 1.0
    cloud = SparseCloud(status=Status.OK, points_cam_m=T[:3, 3] + np.zeros((50, 3)))
    for margin, taken in ((0.5, True), (0.7, False)):  # 1.0 < (1 - 0.5) * 2.8, 1.0 > (1 - 0.7) * 2.8
        v = _variant(
            tracking=StageChoice(name="fake_tracking_turned"),
            medium=MediumRangeSettings(rotation_starts=2, start_margin=margin),
        )
        med = Pipeline(v, rig, model).medium
        res, _ = med._track_from(cloud, T_pred, {})
        assert (se3.rotation_angle_deg(res.T_cam_target[:3, :3].T @ T[:3, :3]) < 1e-9) is taken


@pytest.mark.parametrize("alpha", [1.0, 0.5])
def test_track_alpha_smooths_the_tracked_poses_beyond_its_range(model, alpha):
    """Tracked poses that wobble by +-2 deg from frame to frame come out steadier through the
    alpha filter beyond ``track_alpha_from_m``, and raw nearer than that (or with alpha 1)."""
    world = World(ranges_m=_approach(60, 16.0, 2.0), wobble_deg=2.0)
    v = _variant(medium={"track_alpha": alpha, "track_alpha_from_m": 8.0})
    out = _run(world, model, v)
    far, near = [], []
    for i, (est, _) in enumerate(out):
        if est.status != Status.OK or est.mode != Mode.MR_TRACK:
            continue
        err = se3.rotation_angle_deg(est.T_cam_target[:3, :3].T @ WORLD.T(i)[:3, :3])
        (far if world.ranges_m[i] > 9.0 else near if world.ranges_m[i] < 7.5 else []).append(err)
    assert len(far) > 10 and len(near) > 10
    np.testing.assert_allclose(near, 2.0, atol=1e-6)  # raw: the filter is off nearer than 8 m
    if alpha == 1.0:
        np.testing.assert_allclose(far, 2.0, atol=1e-6)
    else:
        assert np.median(far[3:]) < 1.0, far


@ACQUISITION.register("fake_acq_flipped_close")
class CloseFlippedAcquisition(FlippedAcquisition):
    """As ``fake_acq_flipped``, but the truth leads its half turn by 0.03 only, short of the
    0.05 flip margin (measured on mv_comms_rbar_highsun at 18.9-14.1 m: 0.026, 0.041, 0.044)."""

    def score_poses(self, points, poses, image, silhouette=True, edges=False, bit_depth=12) -> list[float]:
        return [0.70 if _flipped(T) else 0.73 for T in poses]


@pytest.mark.parametrize("watch_lead", [0.0, 0.02])
def test_a_half_turn_that_keeps_leading_by_less_than_the_margin_takes_over(model, watch_lead):
    """A half-turned track whose turn leads by 0.03 at every check: one check never reaches the
    0.05 margin, so without ``flip_watch_lead`` the half turn is tracked to the end; with it the
    first lead starts a watch, the next check's lead adds to it, and the track turns round."""
    from algorithms.config import MediumRangeSettings

    world = World([15.0 - 0.1 * k for k in range(16)])
    medium = MediumRangeSettings(
        flip_check_every=3, flip_turn_back=True, flip_evidence_frames=4, flip_watch_lead=watch_lead
    )
    v = _variant(
        acquisition=StageChoice(name="fake_acq_flipped_close"),
        tracking=StageChoice(name="fake_tracking_follow"),
        medium=medium,
    )
    ok, turned = _turned_round(_run(world, model, v), expected=bool(watch_lead))
    if watch_lead:
        checks = [k for k, e in ok if e.extras.get("flip_check") == 1.0]
        assert turned == checks[1]  # the second check: 0.03 + 0.03 >= 0.05


@ACQUISITION.register("fake_acq_sideways")
class SidewaysAcquisition(FakeAcquisition):
    """Acquisition 5 cm off the truth sideways (camera x)."""

    def acquire(self, points, image=None, bit_depth=12, hints=(), hint_cloud=None) -> PoseResult:
        WORLD.acquired.append(WORLD.current)
        T = se3.make_T(np.eye(3), [0.05, 0.0, 0.0]) @ WORLD.T(WORLD.current)
        return PoseResult(status=Status.OK, confidence=0.9, T_cam_target=T, inlier_fraction=0.9)


@pytest.mark.parametrize("starts", [0, 4])
def test_a_start_that_takes_over_is_recorded_on_the_estimate(model, starts):
    """The estimate of a frame where an extra start beat the prediction's ICP says so
    (``start_won``); no other frame does."""
    from algorithms.config import MediumRangeSettings

    v = _variant(
        acquisition=StageChoice(name="fake_acq_sideways"),
        tracking=StageChoice(name="fake_tracking_sticky"),
        medium=MediumRangeSettings(lateral_starts=starts, lateral_step_frac=0.004),
    )
    out = _run(World([10.0] * 10), model, v)
    won = [i for i, (e, _) in enumerate(out) if e.extras.get("start_won") == 1.0]
    if not starts:
        assert not won
        return
    assert won == [WORLD.acquired[-1] + 1]  # the first tracked frame leaves the acquisition's slide
    final = out[-1][0].T_cam_target
    assert np.linalg.norm(final[:3, 3] - WORLD.T(9)[:3, 3]) < 0.02


@ACQUISITION.register("fake_acq_flipped_close_rival")
class CloseFlippedRivalAcquisition(CloseFlippedAcquisition):
    """As ``fake_acq_flipped_close`` (the winner is the half turn, the truth leads it by 0.03 only),
    with a rival 1 m off, so that the first pose comes from deciding between hypotheses."""

    def acquire(self, points, image=None, bit_depth=12, hints=(), hint_cloud=None) -> PoseResult:
        res = super().acquire(points, image, bit_depth)
        far = se3.make_T(np.eye(3), [1.0, 0.0, 0.0]) @ res.T_cam_target
        return dataclasses.replace(res, alternatives=(far,))

    def score_poses(self, points, poses, image, silhouette=True, edges=False, bit_depth=12) -> list[float]:
        near = [np.linalg.norm(T[:3, 3] - WORLD.T(WORLD.current)[:3, 3]) < 0.5 for T in poses]
        return [s if n else 0.3 for s, n in zip(super().score_poses(points, poses, image), near, strict=True)]


@pytest.mark.parametrize("holds", [False, True])
def test_a_first_pose_whose_half_turn_leads_it_is_held_while_watched(model, holds):
    """The hypotheses are decided for the half turn; the decision's flip check finds the truth
    leading it by 0.03, short of the margin, and starts a watch. Without ``flip_watch_holds`` that
    half-turned first pose is output, and the next check turns the track round; with it, the first
    frame gives no pose ("watching") and no half-turned pose is ever output (measured on
    mv_cubesat_rbar_backlit: one flipped frame at 3.6 m, turned round the next frame)."""
    from algorithms.config import MediumRangeSettings

    medium = MediumRangeSettings(
        rival_frames=4,
        flip_check_every=3,
        flip_turn_back=True,
        flip_evidence_frames=4,
        flip_watch_lead=0.02,
        flip_watch_holds=holds,
    )
    v = _variant(
        acquisition=StageChoice(name="fake_acq_flipped_close_rival", config={"max_rivals": 1}),
        tracking=StageChoice(name="fake_tracking_follow"),
        medium=medium,
    )
    out = _run(World([15.0 - 0.1 * k for k in range(12)]), model, v)
    k_dec = next(k for k in range(WORLD.acquired[0], 12) if "deciding" not in out[k][0].reason)
    ok, turned = _turned_round(out, expected=True)
    watching = [k for k, (e, _) in enumerate(out) if "watching" in e.reason]
    if holds:
        assert watching == [k_dec] and out[k_dec][0].status is Status.REJECTED
        assert not any(_flipped_at(k, e.T_cam_target) for k, e in ok) and ok[0][0] == k_dec + 1
    else:
        assert not watching and ok[0][0] == k_dec and _flipped_at(k_dec, ok[0][1].T_cam_target)
    assert turned == k_dec + 1


@ACQUISITION.register("fake_acq_tie")
class FakeTieAcquisition(FakeRivalAcquisition):
    """The half turn wins acquisition and the truth is its rival, and the image scores both the same
    every frame: nothing can tell them apart."""

    def score_poses(self, points, poses, image, silhouette=True) -> list[float]:
        return [0.9 for _ in poses]


@pytest.mark.parametrize("runout", ["leader", "reacquire"])
def test_a_tie_to_the_end_of_the_rival_frames_outputs_no_pose_when_asked_to_reacquire(model, runout):
    """``rival_runout``: ``leader`` outputs the leader of a tie once the frames run out (here the
    half turn, a coin toss); ``reacquire`` outputs nothing and acquires again from fresh motion."""
    out = _run_rivals(model, "fake_acq_tie", World([15.0 - 0.1 * k for k in range(14)]), rival_runout=runout)
    k_acq = WORLD.acquired[0]
    ok = [k for k, (e, _) in enumerate(out) if e.status is Status.OK]
    if runout == "leader":
        assert ok[0] == k_acq + 3 and _flipped_at(ok[0], out[ok[0]][0].T_cam_target)
        return
    assert "re-acquiring" in out[k_acq + 3][0].reason and out[k_acq + 3][0].status is Status.REJECTED
    assert not any(_flipped_at(k, out[k][0].T_cam_target) for k in ok)
    assert len(WORLD.acquired) >= 2 and WORLD.acquired[1] > k_acq + 3  # acquired again, after fresh motion


@ACQUISITION.register("fake_acq_poor_fit")
class FakePoorFitAcquisition(FakeRivalAcquisition):
    """Acquires the truth, no rival; the frame's own points fit it at 0.2 (a stale accumulated cloud)."""

    def acquire(self, points, image=None, bit_depth=12, hints=(), hint_cloud=None) -> PoseResult:
        WORLD.acquired.append(WORLD.current)
        return PoseResult(status=Status.OK, confidence=0.9, T_cam_target=WORLD.T(WORLD.current))

    def score_poses(self, points, poses, image, silhouette=True) -> list[float]:
        return [0.2 for _ in poses]


@pytest.mark.parametrize("confirm", [0.0, 0.1, 0.3])
def test_an_acquired_pose_the_frames_points_do_not_fit_is_not_output(model, confirm):
    """``confirm_inliers``: the acquired pose is output only where that share of the frame's points
    fits it; under it the attempt is rejected with the share in the reason, and acquisition retried."""
    from algorithms.config import MediumRangeSettings

    world = World([15.0 - 0.1 * k for k in range(8)])
    v = _variant(
        acquisition=StageChoice(name="fake_acq_poor_fit", config={"max_rivals": 0}),
        medium=MediumRangeSettings(confirm_inliers=confirm),
    )
    out = _run(world, model, v)
    first = WORLD.acquired[0]
    est = out[first][0]
    if confirm <= 0.2:
        assert est.status is Status.OK and len(WORLD.acquired) == 1
    else:
        assert est.status is Status.REJECTED and "0.20 of this frame's points fit" in est.reason
        assert not any(e.status is Status.OK for e, _ in out) and WORLD.acquired == list(range(first, len(out)))


@pytest.mark.parametrize(("n_points", "factor"), [(2000, 1.0), (500, 1.0), (125, 2.0), (20, 5.0)])
def test_the_flip_margin_grows_as_the_points_thin(n_points, factor):
    """``flip_margin_points``: the margin a half turn needs grows as sqrt(n0 / n) below n0 points;
    off (0), it is the same at any count."""
    from types import SimpleNamespace

    from algorithms.config import MediumRangeSettings
    from algorithms.medium import MediumRange

    on = SimpleNamespace(cfg=MediumRangeSettings(flip_margin=0.07, flip_margin_points=500))
    off = SimpleNamespace(cfg=MediumRangeSettings(flip_margin=0.07))
    assert MediumRange._flip_margin(on, n_points) == pytest.approx(0.07 * factor)
    assert MediumRange._flip_margin(off, n_points) == 0.07
