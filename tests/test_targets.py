"""Short range: dot detection, identification, robust planar pose, tracking through glints and
occlusions (synthetic images with exactly known dots)."""

import cv2
import numpy as np
import pytest

from algorithms.imageops import to_uint8
from algorithms.target_detect import blobs, identify, identify_in_clutter
from algorithms.targets import DotTracker, DotTrackerConfig
from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.estimates import Status
from tests.target_images import facing_pose, target_image

INTR = CameraIntrinsics.from_hfov(1024, 768, 40.0)


def errors(T, T_true):
    return 1e3 * np.linalg.norm(T[:3, 3] - T_true[:3, 3]), se3.rotation_angle_deg(T[:3, :3].T @ T_true[:3, :3])


def tracker(model, **over):
    return DotTracker(DotTrackerConfig(**over), model, INTR)


def test_blob_centroids_are_subpixel(radarsat, rng):
    T = facing_pose(radarsat, 0.8, rng)
    img = target_image(radarsat, INTR, T, rng)
    uv, _ = blobs(to_uint8(img, float(img.max())))
    truth, _ = tracker(radarsat).project_dots(T)
    d = np.linalg.norm(uv[:, None] - truth[None], axis=2).min(axis=0)
    assert len(uv) == 8 and d.max() < 0.25


def test_identification_is_invariant_to_blob_order(radarsat, rng):
    T = facing_pose(radarsat, 1.0, rng)
    truth, _ = tracker(radarsat).project_dots(T)
    perm = rng.permutation(8)
    dot, blob = identify(truth[perm], radarsat.visual_target.dots_vt_m[:, :2])
    assert len(dot) == 8 and np.array_equal(perm[blob], dot)


def test_irregular_glints_are_not_dots(rng):
    img = np.zeros((100, 100), np.uint8)
    img[20:24, 10:60] = 250  # a streak
    tri = np.array([[60, 60], [90, 62], [62, 90]], np.int32)
    cv2.fillPoly(img, [tri], 250)  # a triangle is not an ellipse either
    yy, xx = np.mgrid[:100, :100]
    img[(xx - 30) ** 2 + (yy - 80) ** 2 < 36] = 250
    uv, _ = blobs(img)
    assert len(uv) == 1 and np.allclose(uv[0], [30, 80], atol=0.3)


# Tilt of a small planar target is ill-conditioned: sigma ~ (sigma_px / f) * (range / size)^2, about
# 0.15 / 1407 * (1.5 / 0.12)^2 = 0.017 rad = 1 deg at 1.5 m with these synthetic centroids (~0.15 px).
@pytest.mark.parametrize(("range_m", "max_mm", "max_deg"), [(0.3, 1.0, 0.2), (0.7, 3.0, 0.5), (1.5, 10.0, 1.2)])
def test_full_image_acquisition(radarsat, rng, range_m, max_mm, max_deg):
    T = facing_pose(radarsat, range_m, rng)
    r = tracker(radarsat).step(target_image(radarsat, INTR, T, rng), 12, 0.0)
    assert r.ok, r.reason
    et, er = errors(r.T_cam_target, T)
    assert et < max_mm and er < max_deg


@pytest.mark.parametrize("robust", ["ransac", "lmeds"])
def test_two_glints_in_place_of_dots(radarsat, rng, robust):
    """Two dots hidden, a glint beside each inside its search window: the track keeps < 1 deg."""
    T = facing_pose(radarsat, 0.6, rng)
    trk = tracker(radarsat, robust=robust)
    assert trk.step(target_image(radarsat, INTR, T, rng), 12, 0.0).ok
    uv, r_px = trk.project_dots(T)
    glints = [(uv[k, 0] + 2.2 * r_px[k], uv[k, 1] - 1.5 * r_px[k], r_px[k]) for k in (2, 5)]
    r = trk.step(target_image(radarsat, INTR, T, rng, hide=(2, 5), glints=glints), 12, 0.1)
    assert r.ok, r.reason
    assert errors(r.T_cam_target, T)[1] < 1.0
    assert r.inlier_fraction <= 6 / 8 + 1e-9  # the glints were found and rejected


def test_track_continues_with_three_dots_occluded(radarsat, rng):
    T = facing_pose(radarsat, 0.5, rng)
    trk = tracker(radarsat)
    assert trk.step(target_image(radarsat, INTR, T, rng), 12, 0.0).ok
    for k in range(1, 6):
        r = trk.step(target_image(radarsat, INTR, T, rng, hide=(0, 4, 7)), 12, 0.1 * k)
        assert r.ok and r.n_dots == 5
        et, er = errors(r.T_cam_target, T)
        assert et < 2.0 and er < 0.5


def test_blank_and_lost_frames(radarsat, rng):
    trk = tracker(radarsat)
    blank = np.zeros((768, 1024), np.uint16)
    r = trk.step(blank, 12, 0.0)
    assert r.status is Status.NO_ESTIMATE and "blank" in r.reason
    T = facing_pose(radarsat, 0.5, rng)
    img = target_image(radarsat, INTR, T, rng, hide=tuple(range(5)))  # only 3 dots
    r = trk.step(img, 12, 0.1)
    assert r.status is Status.NO_ESTIMATE and "dots" in r.reason


# ---- identification against clutter and dark frames (the failures seen on rendered gate runs) -----
def test_dim_dots_in_a_dark_frame_are_found(radarsat, rng):
    """A dark frame's Otsu level falls under the 8-bit noise floor; the floor is searched instead
    (on a rendered frame at 1.25 m the 8 dots at 47 DN were missed and 7 glint specks taken)."""
    T = facing_pose(radarsat, 1.2, rng)
    img = (target_image(radarsat, INTR, T, rng) * (47 / 3500)).astype(np.uint16)  # dots ~47 DN of 4095
    r = tracker(radarsat).step(img, 12, 0.0)
    assert r.ok and r.n_dots == 8, r.reason
    assert errors(r.T_cam_target, T)[1] < 2.0


def test_a_noisy_rim_pixel_keeps_a_dot_round():
    img = np.zeros((40, 40), np.uint8)
    yy, xx = np.mgrid[:40, :40]
    img[(xx - 20) ** 2 + (yy - 20) ** 2 <= 5**2] = 200
    img[26, 21] = img[14, 22] = 200  # one-pixel spurs on the rim, as read noise makes them
    uv, _ = blobs(img, level=100)
    assert len(uv) == 1


@pytest.mark.parametrize("aspect", [1.0, 1.5, 2.0, 2.5, 3.0])
def test_a_dot_seen_at_a_slant_is_a_dot(rng, aspect):
    """A disc seen 60 deg off its normal is a 2:1 ellipse (the right camera's dots at 1.5-1.0 m on
    mv_cubesat_rbar_backlit): the shape test whitens the blob before it asks for roundness, so
    ellipses pass at any angle and sub-pixel centre while polygons still fail."""
    yy, xx = np.mgrid[:80, :80]
    for _ in range(20):
        a = rng.uniform(4.0, 14.0) * np.sqrt(aspect)
        b, ang = a / aspect, rng.uniform(0, np.pi)
        cx, cy = 40 + rng.uniform(-0.5, 0.5, 2)
        u = (xx - cx) * np.cos(ang) + (yy - cy) * np.sin(ang)
        v = -(xx - cx) * np.sin(ang) + (yy - cy) * np.cos(ang)
        img = np.where((u / a) ** 2 + (v / b) ** 2 <= 1, 200, 0).astype(np.uint8)
        uv, _ = blobs(img, level=100)
        assert len(uv) == 1 and np.allclose(uv[0], [cx, cy], atol=0.3), (a, b, ang)


def test_polygons_are_not_dots_however_they_are_stretched():
    for pts in (
        [[10, 10], [60, 14], [14, 60]],
        [[10, 10], [70, 20], [15, 30]],
        [[10, 20], [70, 20], [70, 50], [10, 50]],
    ):
        img = np.zeros((80, 80), np.uint8)
        cv2.fillPoly(img, [np.array(pts, np.int32)], 200)
        assert len(blobs(img, level=100)[0]) == 0, pts


def test_a_mirrored_layout_is_no_view_of_the_plate(radarsat, rng):
    """The dots are seen from the plate's front: the layout's mirror image (which a mirrored
    hypothesis would match dot for dot) is not taken for the whole target."""
    T = facing_pose(radarsat, 1.0, rng)
    truth, _ = tracker(radarsat).project_dots(T)
    layout = radarsat.visual_target.dots_vt_m[:, :2]
    assert len(identify(truth, layout)[0]) == 8
    mirrored = truth * [-1, 1] + [2 * truth[:, 0].mean(), 0]
    assert len(identify(mirrored, layout)[0]) < 8


def test_clutter_of_the_wrong_size_loses_to_the_target(radarsat, rng):
    """A constellation of specks shaped like six of the dots, found first, but with blobs a third
    of the size its homography predicts: the target wins."""
    T = facing_pose(radarsat, 1.0, rng)
    trk = tracker(radarsat)
    truth, r_px = trk.project_dots(T)
    fake = (truth[2:] - truth.mean(axis=0)) * 0.9 + [150, 150]
    uv = np.vstack([fake, truth])
    rad = np.concatenate([np.full(len(fake), r_px[0] / 3), r_px])
    dot, blob = identify_in_clutter(uv, rad, radarsat.visual_target.dots_vt_m[:, :2], trk.radius_m)
    assert len(dot) == 8 and np.all(blob >= len(fake)) and np.array_equal(blob - len(fake), dot)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_batched_identification_equals_the_one_at_a_time_reference(radarsat, seed):
    """``_identify_scored`` (each blob quadruple's homographies solved and scored in one batch)
    against ``_identify_scored_reference`` (OpenCV, one at a time): the same score and the same dot
    to blob pairs, on seeded views of the layout with dots missing, jitter and clutter."""
    from algorithms.target_detect import TOL_REL, _identify_scored, _identify_scored_reference

    rng = np.random.default_rng(seed)
    trk = tracker(radarsat)
    layout = radarsat.visual_target.dots_vt_m[:, :2]
    for _ in range(6):
        T = facing_pose(radarsat, float(rng.uniform(0.6, 2.0)), rng)
        uv, r_px = trk.project_dots(T)
        keep = rng.random(len(uv)) > 0.15
        uv, r_px = uv[keep] + rng.normal(size=(keep.sum(), 2)) * 0.3, r_px[keep]
        n_clutter = int(rng.integers(0, 3))
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        uv = np.vstack([uv, rng.uniform(lo, hi, size=(n_clutter, 2))])
        rad = np.concatenate([r_px, rng.uniform(0.7, 1.3, n_clutter) * np.median(r_px)])
        fast = _identify_scored(uv, layout, TOL_REL, rad, trk.radius_m)
        ref = _identify_scored_reference(uv, layout, TOL_REL, rad, trk.radius_m)
        assert fast[0][0] == ref[0][0] and np.isclose(fast[0][1], ref[0][1], rtol=1e-6, atol=0)  # two solvers
        assert all(np.array_equal(a, b) for a, b in zip(fast[1], ref[1], strict=True))


# ---- stereo confirmation: the right camera must see the dots where the pose puts them ----------
def test_the_right_camera_confirms_or_rejects_the_pose(radarsat, rng):
    rig = StereoRig.parallel(INTR, 0.3)
    trk = DotTracker(DotTrackerConfig(), radarsat, INTR, rig)
    T = facing_pose(radarsat, 1.0, rng)
    T_right = se3.invert(rig.T_left_right) @ T
    left, right = target_image(radarsat, INTR, T, rng), target_image(radarsat, rig.right, T_right, rng)
    r = trk.step(left, 12, 0.0, right)
    assert r.ok and errors(r.T_cam_target, T)[0] < 5.0
    trk.reset()
    blank = target_image(radarsat, rig.right, T_right, rng, hide=tuple(range(8)))
    r = trk.step(left, 12, 0.0, blank)
    assert r.status is Status.REJECTED and "right camera sees 0 of" in r.reason


def test_a_pose_at_the_wrong_range_for_the_dots_size_is_rejected(radarsat, rng):
    T = facing_pose(radarsat, 1.0, rng)
    trk = tracker(radarsat)
    ids = np.arange(8)
    _, r_px = trk.project_dots(T)
    assert 0.9 < trk._size_ratio(T, ids, r_px) < 1.1
    T_far = T.copy()
    T_far[:3, 3] *= 30  # a four-dot fit can put the target 30x as far away
    assert trk._size_ratio(T_far, ids, r_px) > 20


# ---- the first detection with medium range's pose as a hint ---------------------------------
def _spied(trk):
    calls = []
    full = trk._detect_full

    def spy(img8, hint=None):
        calls.append(hint is not None)
        return full(img8, hint)

    trk._detect_full = spy
    return calls


@pytest.mark.parametrize("hint_windows", [True, False])
def test_a_hint_is_first_looked_at_dot_by_dot(radarsat, rng, hint_windows):
    """With ``hint_windows`` and a hint 1 deg / 5 mm off the truth, the dots come from windows where
    the hint puts each of them and no region or whole-image search runs (on mv_comms_vbar_backlit
    at 3.1 m the region search found none of the dots and the whole image gave six glints at its
    edge: a pose 96 deg off); without it, the region search runs as before."""
    T = facing_pose(radarsat, 1.0, rng)
    hint = T @ se3.make_T(se3.so3_exp(np.radians(1.0) * np.array([0.0, 1.0, 0.0])), [0.005, 0, 0])
    trk = tracker(radarsat, hint_windows=hint_windows)
    calls = _spied(trk)
    r = trk.step(target_image(radarsat, INTR, T, rng), 12, 0.0, hint=hint)
    assert r.ok and errors(r.T_cam_target, T)[0] < 5.0
    assert calls == ([] if hint_windows else [True])


def test_a_hint_whose_windows_miss_the_dots_falls_back_to_the_search(radarsat, rng):
    T = facing_pose(radarsat, 1.0, rng)
    hint = T.copy()
    hint[:3, 3] += [0.12, 0.0, 0.0]  # the windows fall beside the dots; the hint's region still holds them
    trk = tracker(radarsat, hint_windows=True)
    calls = _spied(trk)
    r = trk.step(target_image(radarsat, INTR, T, rng), 12, 0.0, hint=hint)
    assert r.ok and errors(r.T_cam_target, T)[0] < 5.0
    assert calls[0] is True  # the hint's region, after the windows


@pytest.mark.parametrize(("hint_deg", "hidden", "ok"), [(40.0, 0, True), (40.0, 5, False), (1.0, 5, True)])
def test_a_first_pose_far_from_the_hint_needs_the_right_camera(radarsat, rng, hint_deg, hidden, ok):
    """``hint_gate_deg``: a first pose 40 deg from the hint stands where the right camera confirms
    it (the visual target overrules a wrong medium-range pose) and is rejected where the right
    camera finds only 3 of its 8 dots (on mv_radarsat_vbar_backlit at 2.5 m, five glints gave a pose
    63 deg off that the right camera matched with 3 of 8); near the hint, 3 of 8 still do."""
    rig = StereoRig.parallel(INTR, 0.1)  # all 8 dots in the right image too
    trk = DotTracker(DotTrackerConfig(hint_gate_deg=20.0), radarsat, INTR, rig)
    T = facing_pose(radarsat, 1.0, rng)
    hint = T @ se3.make_T(se3.so3_exp(np.radians(hint_deg) * np.array([0.0, 0.0, 1.0])), [0.0, 0.0, 0.0])
    T_right = se3.invert(rig.T_left_right) @ T
    right = target_image(radarsat, rig.right, T_right, rng, hide=tuple(range(hidden)))
    r = trk.step(target_image(radarsat, INTR, T, rng), 12, 0.0, right, hint=hint)
    if ok:
        assert r.ok and errors(r.T_cam_target, T)[1] < 1.0
    else:
        assert r.status is Status.REJECTED and "from the hint that the right camera does not confirm" in r.reason
        ungated = DotTracker(DotTrackerConfig(), radarsat, INTR, rig)  # the gate is what rejects it
        assert ungated.step(target_image(radarsat, INTR, T, rng), 12, 0.0, right, hint=hint).ok


@pytest.mark.parametrize(("range_m", "tilt_deg"), [(2.3, 0.0), (1.0, 0.0), (2.3, 40.0)])
def test_rotation_sd_matches_the_spread_of_pnp_poses_under_pixel_noise(range_m, tilt_deg):
    """``rotation_sd_deg`` against Monte Carlo: 8 dots in a 9 cm square (radarsat's pattern), pixel
    noise 0.1 px, the pose refitted by solvePnP from the truth 300 times. Where the rotation is well
    held (1 m head-on, 2.3 m at 40 deg) the spread of its error along the worst axis is within 25 % of
    the prediction; head-on at 2.3 m the first-order covariance overstates it (5.1 deg against 3.2: the
    tilt's error is far from linear there), and both lie far above the 1 deg at which the overlap
    turns to medium range. The prediction grows with range."""
    import cv2

    from algorithms.targets import rotation_sd_deg
    from harness.core import se3
    from harness.core.camera import CameraIntrinsics

    intr = CameraIntrinsics.from_hfov(1024, 768, 40.0)
    dots = np.array([[-0.043, -0.043, 0], [0.043, -0.043, 0], [0.043, 0.036, 0], [-0.043, 0.043, 0],
                     [0.0, -0.017, 0], [0.019, 0.01, 0], [-0.022, 0.005, 0], [0.007, 0.043, 0]])  # fmt: skip
    T = se3.make_T(se3.so3_exp(np.radians(tilt_deg) * np.array([0.0, 1.0, 0.0])), [0.02, -0.01, range_m])
    sd = rotation_sd_deg(intr, T, dots, 0.1)
    rng = np.random.default_rng(0)
    uv = intr.project(se3.transform_points(T, dots))
    errs = []
    for _ in range(300):
        noisy = (uv + rng.normal(0, 0.1, uv.shape)).astype(np.float64)
        rv0, t0 = cv2.Rodrigues(T[:3, :3])[0], T[:3, 3].copy()
        ok, rv, _tv = cv2.solvePnP(dots, noisy, intr.K, None, rv0, t0, True, cv2.SOLVEPNP_ITERATIVE)
        assert ok
        errs.append(se3.so3_log(cv2.Rodrigues(rv)[0] @ T[:3, :3].T))
    cov = np.cov(np.degrees(np.array(errs)).T)
    spread = float(np.sqrt(np.max(np.linalg.eigvalsh(cov))))
    if tilt_deg == 0.0 and range_m > 2:
        assert sd > spread > 2.0
    else:
        assert spread == pytest.approx(sd, rel=0.25)
    if tilt_deg == 0.0 and range_m > 2:
        assert sd > 2 * rotation_sd_deg(intr, se3.make_T(T[:3, :3], [0.02, -0.01, 1.0]), dots, 0.1)
