"""Degeneracy-aware tracking (``algorithms.degeneracy``, ``medium.hold_weak``): the information a
point-to-plane fit has on planes and corners, the twist round trip, and the tracked pose's move from
the prediction shrunk by a prior there (against the regularised least-squares solve it stands for)."""

import numpy as np
import pytest

from algorithms.config import load_variant
from algorithms.degeneracy import apply_twist, pose_information, shrunk_pose, twist_between
from algorithms.medium import MediumRange, surface_normals
from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.estimates import PoseResult, SparseCloud, Status


def _random_T(rng, t_scale=3.0) -> np.ndarray:
    return se3.make_T(se3.random_rotation(rng), rng.normal(0, t_scale, 3))


def _plane(rng, n=800, z=3.0):
    """Points on the plane z = ``z`` (camera frame) facing the camera, and their normals."""
    p = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), np.full(n, z)])
    return p, np.tile([0.0, 0.0, -1.0], (n, 1))


def _lever(p: np.ndarray) -> tuple[np.ndarray, float]:
    c = p.mean(axis=0)
    return c, float(np.sqrt(np.mean(np.sum((p - c) ** 2, axis=1))))


@pytest.mark.parametrize("seed", range(5))
def test_twist_round_trip(seed):
    rng = np.random.default_rng(seed)
    T_ref, c, lever = _random_T(rng), rng.normal(0, 2, 3), rng.uniform(0.2, 2.0)
    x = np.concatenate([rng.normal(0, 0.3, 3) * lever, rng.normal(0, 0.5, 3)])
    T = apply_twist(x, T_ref, c, lever)
    np.testing.assert_allclose(twist_between(T, T_ref, c, lever), x, atol=1e-10)
    np.testing.assert_allclose(apply_twist(np.zeros(6), T_ref, c, lever), T_ref, atol=1e-12)


def test_a_plane_pins_its_depth_and_tilts_only():
    p, n = _plane(np.random.default_rng(0))
    c, lever = _lever(p)
    info = pose_information(p, n, c, lever)
    for free in (2, 3, 4):  # turn about z, slide x, slide y: no information
        assert abs(info[free, free]) < 1e-9 and np.allclose(info[free], 0.0, atol=1e-9)
    assert min(info[0, 0], info[1, 1], info[5, 5]) > 0.1 * len(p)


def test_three_faces_pin_every_twist():
    rng = np.random.default_rng(1)
    faces = []
    for axis in range(3):
        q = rng.uniform(0, 1, (400, 3))
        q[:, axis] = 0.0
        nrm = np.zeros((400, 3))
        nrm[:, axis] = 1.0
        faces.append((q + np.array([0.0, 0.0, 3.0]), nrm))
    p, n = (np.vstack(a) for a in zip(*faces, strict=True))
    c, lever = _lever(p)
    w = np.linalg.eigvalsh(pose_information(p, n, c, lever))
    assert w[0] > 0.05 * w[-1]


@pytest.mark.parametrize("seed", range(6))
def test_the_shrink_is_the_regularised_solve(seed):
    """Random clouds and moves: the eigen-shrink equals ``(H + mu I)^-1 H x`` solved directly."""
    rng = np.random.default_rng(seed)
    p = rng.normal(0, 1, (200, 3)) + np.array([0.0, 0.0, 5.0])
    n = rng.normal(0, 1, (200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    if seed % 2:  # a near-plane half the time
        n = np.tile([0.0, 0.0, -1.0], (200, 1)) + rng.normal(0, 0.02, (200, 3))
    c, lever = _lever(p)
    H = pose_information(p, n, c, lever)
    T_pred = _random_T(rng)
    x = rng.normal(0, 0.05, 6)
    ratio = rng.uniform(0.01, 0.2)
    got = twist_between(shrunk_pose(apply_twist(x, T_pred, c, lever), T_pred, H, ratio, c, lever), T_pred, c, lever)
    mu = ratio * np.linalg.eigvalsh(H)[-1]
    np.testing.assert_allclose(got, np.linalg.solve(H + mu * np.eye(6), H @ x), atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_on_a_plane_the_free_move_goes_and_the_pinned_one_stays(seed):
    rng = np.random.default_rng(seed)
    p, n = _plane(rng)
    c, lever = _lever(p)
    H = pose_information(p, n, c, lever)
    T_pred = se3.make_T(se3.random_rotation(rng), [0.1, -0.2, 3.0])
    x = rng.normal(0, 0.05, 6)
    held = shrunk_pose(apply_twist(x, T_pred, c, lever), T_pred, H, 0.05, c, lever)
    x_held = twist_between(held, T_pred, c, lever)
    np.testing.assert_allclose(x_held[[2, 3, 4]], 0.0, atol=1e-9)  # nothing left along the free twists
    np.testing.assert_allclose(x_held[[0, 1, 5]], x[[0, 1, 5]], rtol=0.2)  # most of the fit's own move kept
    np.testing.assert_allclose(shrunk_pose(T_pred, T_pred, H, 0.05, c, lever), T_pred, atol=1e-12)


@pytest.fixture(scope="module")
def comms():
    from renderers.assets import build_target_model

    return build_target_model("comms", n_surface_points=4000)


def _medium(model, hold: float, within_m: float = 10.0) -> MediumRange:
    v = load_variant("default")
    update = {"hold_weak": hold, "hold_weak_within_m": within_m}
    v = v.model_copy(update={"medium": v.medium.model_copy(update=update)})
    return MediumRange(v, StereoRig.parallel(CameraIntrinsics.from_hfov(320, 240, 40.0), 0.3), model)


@pytest.mark.parametrize("hold, within_m", [(0.1, 10.0), (0.0, 10.0), (0.1, 2.0)])
def test_a_track_on_one_face_keeps_the_prediction_across_it(comms, hold, within_m):
    """The comms bus's +y face head-on at 3 m, points on that face only: a tracked pose slid 5 cm
    across the face and 2 cm nearer is held at the prediction across it and keeps most of its depth
    move; off (hold 0) or beyond ``hold_weak_within_m`` it is returned as tracked."""
    rng = np.random.default_rng(3)
    R = np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # target +y faces the camera
    T_pred = se3.make_T(R, [0.0, 0.0, 3.0])
    u, v = rng.uniform(-0.8, 0.8, (2, 600))
    pts = se3.transform_points(T_pred, np.column_stack([u, np.full(600, 0.9), v]))
    cloud = SparseCloud(status=Status.OK, points_cam_m=pts, uv_left=np.zeros((600, 2)), uv_right=np.zeros((600, 2)),
                        quality=np.ones(600))  # fmt: skip
    T_tracked = T_pred.copy()
    T_tracked[:3, 3] += [0.05, -0.05, -0.02]
    med = _medium(comms, hold, within_m)
    ms: dict = {}
    res = PoseResult(status=Status.OK, T_cam_target=T_tracked)
    out = med._held(cloud, res, T_pred, ms).T_cam_target
    shared = surface_normals(med.tracker.grid, pts, T_tracked)  # the slide's lookup, handed on
    np.testing.assert_array_equal(med._held(cloud, res, T_pred, {}, shared).T_cam_target, out)
    if hold and within_m > 3.0:
        np.testing.assert_allclose(out[:2, 3], [0.0, 0.0], atol=2e-3)
        assert 2.98 < out[2, 3] < 2.983  # depth: 1 / (1 + 0.1) of the move at least
        assert se3.rotation_angle_deg(out[:3, :3].T @ R) < 0.05 and ms["hold"] > 0
    else:
        np.testing.assert_array_equal(out, T_tracked)
