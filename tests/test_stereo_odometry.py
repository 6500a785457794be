"""Stereo odometry for tracking's prediction: the previous pair's points followed into the next pair
in both eyes (``algorithms.motion.follow_stereo_points``) and the rigid motion fitted to them."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from algorithms.motion import RigidMotionConfig, StereoOdometry, follow_stereo_points
from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.estimates import SparseCloud, Status
from harness.core.types import StereoFrame

W, H, TEX_PX_PER_M = 320, 240, 400.0


def _texture(rng: np.random.Generator) -> np.ndarray:
    """A smooth random texture (1.5 m square at TEX_PX_PER_M), blobs a few pixels wide."""
    n = int(1.5 * TEX_PX_PER_M)
    return cv2.GaussianBlur(rng.uniform(0, 255, (n, n)).astype(np.float32), (0, 0), 3.0)


def _view(tex: np.ndarray, cam: CameraIntrinsics, T_cam_plane: np.ndarray) -> np.ndarray:
    """The plane z = 0 (texture centred on its origin) seen by ``cam`` at ``T_cam_plane``."""
    c = tex.shape[0] / 2
    S_plane_tex = np.array(
        [[1 / TEX_PX_PER_M, 0, -c / TEX_PX_PER_M], [0, 1 / TEX_PX_PER_M, -c / TEX_PX_PER_M], [0, 0, 1]]
    )
    H_img_plane = cam.K @ np.c_[T_cam_plane[:3, :2], T_cam_plane[:3, 3]]
    img = cv2.warpPerspective(tex, H_img_plane @ S_plane_tex, (W, H), flags=cv2.INTER_LINEAR)
    return np.clip(img, 0, 255).astype(np.uint8)


def _pair(tex, rig: StereoRig, T_left_plane: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _view(tex, rig.left, T_left_plane), _view(tex, rig.right, se3.invert(rig.T_left_right) @ T_left_plane)


def _cloud(rig: StereoRig, T_left_plane: np.ndarray, rng) -> SparseCloud:
    """Points on the plane's central part, with their exact pixels in both eyes."""
    xy = rng.uniform(-0.35, 0.35, (300, 2))
    p = se3.transform_points(T_left_plane, np.c_[xy, np.zeros(300)])
    uv_l = rig.left.project(p)
    uv_r = rig.right.project(se3.transform_points(se3.invert(rig.T_left_right), p))
    return SparseCloud(status=Status.OK, points_cam_m=p, uv_left=uv_l, uv_right=uv_r, quality=np.ones(300))


@pytest.fixture(scope="module")
def world():
    rng = np.random.default_rng(0)
    rig = StereoRig.parallel(CameraIntrinsics.from_hfov(W, H, 50.0), 0.3)
    tilt = se3.so3_exp(np.radians(20.0) * np.array([0.0, 1.0, 0.0]))
    T0 = se3.make_T(tilt, [0.05, -0.03, 1.6])
    turn = se3.so3_exp(np.radians(1.5) * np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2]))
    T_cur_prev = se3.make_T(turn, [0.03, -0.02, -0.06])  # 7 cm and 1.5 deg between the pairs
    return rig, _texture(rng), T0, T_cur_prev, rng


def test_followed_points_are_where_the_motion_took_them(world):
    rig, tex, T0, T_cur_prev, rng = world
    T1 = T_cur_prev @ T0
    cloud = _cloud(rig, T0, rng)
    idx, pts = follow_stereo_points(_pair(tex, rig, T0), _pair(tex, rig, T1), cloud, rig)
    assert len(idx) > 200
    moved = se3.transform_points(T_cur_prev, cloud.points_cam_m[idx])
    err = np.linalg.norm(pts - moved, axis=1)
    assert np.median(err) < 0.005 and np.percentile(err, 90) < 0.015


@pytest.mark.parametrize("max_points", [0, 100])
def test_odometry_recovers_the_motion_between_pairs(world, max_points):
    """On all the pair's points, and on 100 of them spread through the cloud (``max_points``)."""
    rig, tex, T0, T_cur_prev, rng = world
    T1 = T_cur_prev @ T0
    odo = StereoOdometry(RigidMotionConfig(), rig, max_points)
    frames = []
    for i, T in enumerate((T0, T1)):
        L, R = _pair(tex, rig, T)
        frames.append((StereoFrame(i, 0.5 * i, L.astype(np.uint16), R.astype(np.uint16), 2.0, 8), _cloud(rig, T, rng)))
    assert odo.step(*frames[0]) is None  # no previous pair
    n0 = len(frames[0][1])
    assert len(odo.prev[1]) == (min(max_points, n0) if max_points else n0) and n0 > 100
    if max_points:  # spread through the cloud: its first and last points are among them
        np.testing.assert_array_equal(odo.prev[1].points_cam_m[[0, -1]], frames[0][1].points_cam_m[[0, -1]])
    T = odo.step(*frames[1])
    E = se3.invert(T_cur_prev) @ T
    assert se3.rotation_angle_deg(E[:3, :3]) < 0.3 and np.linalg.norm(E[:3, 3]) < 0.01
    odo.reset()
    assert odo.step(*frames[1]) is None


def test_nothing_to_follow_in_a_blank_pair(world):
    rig = world[0]
    blank = (np.zeros((H, W), np.uint8), np.zeros((H, W), np.uint8))
    idx, pts = follow_stereo_points(blank, blank, SparseCloud(status=Status.OK), rig)
    assert len(idx) == 0 and pts.shape == (0, 3)


def test_tracking_predicts_by_odometry_from_a_frame_tracked_just_before(world):
    """With ``odometry_predict`` (the default; not ``variants/velocity.yaml``) the prediction is the previous frame's
    tracked pose moved by the odometry; without a tracked previous frame, the predictor's."""
    from algorithms.config import load_variant
    from algorithms.medium import MediumRange
    from renderers.assets import build_target_model

    rig, tex, T0, T_cur_prev, rng = world
    model = build_target_model("cubesat", n_surface_points=500)
    assert MediumRange(load_variant("velocity"), rig, model).odometry is None
    med = MediumRange(load_variant("default"), rig, model)
    T_track = se3.make_T(np.eye(3), [0.0, 0.0, 1.5])  # any pose: the odometry moves whatever was tracked
    frames = []
    for i, T in enumerate((T0, T_cur_prev @ T0)):
        L, R = _pair(tex, rig, T)
        frames.append((StereoFrame(i, 0.5 * i, L.astype(np.uint16), R.astype(np.uint16), 2.0, 8), _cloud(rig, T, rng)))
    med.seed_track(0.0, T_track)
    ms: dict = {}
    np.testing.assert_allclose(med._odometry_prediction(*frames[0], ms), T_track)  # nothing to follow yet
    assert "tracking.odometry" in ms
    med._last_tracked = (0, T_track)
    T_pred = med._odometry_prediction(*frames[1], ms)
    E = se3.invert(T_cur_prev @ T_track) @ T_pred
    assert se3.rotation_angle_deg(E[:3, :3]) < 0.3 and np.linalg.norm(E[:3, 3]) < 0.01
    med.seed_track(0.0, T_track)
    med._odometry_prediction(*frames[0], {})
    med._last_tracked = None  # the previous frame was not tracked
    np.testing.assert_allclose(med._odometry_prediction(*frames[1], {}), med.predictor.predict(0.5))


@pytest.mark.parametrize("match", ["follow", "redetect", "redetect_or_follow"])
def test_the_motion_stage_follows_points_the_next_pair_did_not_detect_again(world, match):
    """``motion.config.match``: the next pair's stereo points are other pixels of the same surface
    (no point within 1.5 px of a followed one, as with thousands of edge pixels sampled to 2000 at
    close range): following the previous points in both eyes finds the motion, matching them to the
    next pair's own points finds too few, and ``redetect_or_follow`` falls back to following."""
    from algorithms.motion import RigidMotion

    rig, tex, T0, T_cur_prev, rng = world
    T1 = T_cur_prev @ T0
    motion = RigidMotion(RigidMotionConfig(match=match), rig)
    c0 = _cloud(rig, T0, rng)
    c1 = _cloud(rig, T1, rng)
    moved = rig.right.project(se3.transform_points(se3.invert(rig.T_left_right) @ T_cur_prev, c0.points_cam_m))
    gap = np.linalg.norm(c1.uv_right[:, None] - moved[None], axis=2).min(axis=1)
    far = gap > 3.0  # none of the next pair's points where a followed one lands
    c1 = SparseCloud(status=Status.OK, points_cam_m=c1.points_cam_m[far], uv_left=c1.uv_left[far],
                     uv_right=c1.uv_right[far], quality=c1.quality[far])  # fmt: skip
    frames = []
    for i, (T, c) in enumerate(((T0, c0), (T1, c1))):
        L, R = _pair(tex, rig, T)
        frames.append((StereoFrame(i, 0.5 * i, L.astype(np.uint16), R.astype(np.uint16), 2.0, 8), c))
    assert motion.update(*frames[0]).reason == "first frame: no motion yet"
    r = motion.update(*frames[1])
    if match != "redetect":
        E = se3.invert(T_cur_prev) @ r.T_cur_prev
        assert r.ok and se3.rotation_angle_deg(E[:3, :3]) < 0.3 and np.linalg.norm(E[:3, 3]) < 0.01
    else:
        assert not r.ok and "rigid matches" in r.reason


def test_redetect_or_follow_is_the_seeds_matching_where_that_finds_the_motion(world):
    """Where the next pair's own points hold the previous ones, ``redetect_or_follow`` computes what
    ``redetect`` computes (the same matches, the same seeded fit), following nothing."""
    from algorithms.motion import RigidMotion

    rig, tex, T0, T_cur_prev, rng = world
    T1 = T_cur_prev @ T0
    clouds = [_cloud(rig, T0, rng), _cloud(rig, T1, rng)]
    out = {}
    for match in ("redetect", "redetect_or_follow"):
        motion = RigidMotion(RigidMotionConfig(match=match), rig)
        for i, (T, c) in enumerate(zip((T0, T1), clouds, strict=True)):
            L, R = _pair(tex, rig, T)
            r = motion.update(StereoFrame(i, 0.5 * i, L.astype(np.uint16), R.astype(np.uint16), 2.0, 8), c)
        out[match] = r
    assert out["redetect"].ok and out["redetect"].n_matches >= 10
    np.testing.assert_array_equal(out["redetect_or_follow"].T_cur_prev, out["redetect"].T_cur_prev)


def test_a_reset_motion_stage_computes_what_a_fresh_one_does(world):
    """``RigidMotion.reset`` starts the sampling generator again from its seed: a start after other
    work gives the same motion as a new stage (the fresh-start benchmark's starts are independent)."""
    from algorithms.motion import RigidMotion

    rig, tex, T0, T_cur_prev, rng = world
    T1 = T_cur_prev @ T0
    frames = []
    for i, T in enumerate((T0, T1)):
        L, R = _pair(tex, rig, T)
        frames.append((StereoFrame(i, 0.5 * i, L.astype(np.uint16), R.astype(np.uint16), 2.0, 8), _cloud(rig, T, rng)))
    used = RigidMotion(RigidMotionConfig(iterations=50), rig)
    for f in (*frames, *frames[::-1]):  # other work first: the generator moves on
        used.update(*f)
    used.reset()
    fresh = RigidMotion(RigidMotionConfig(iterations=50), rig)
    out = [[m.update(*f) for f in frames][-1] for m in (used, fresh)]
    assert out[0].ok and np.array_equal(out[0].T_cur_prev, out[1].T_cur_prev)
