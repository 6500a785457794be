"""Tracking's visibility gate (``medium.visibility_gate``): only the stereo points near a surface the
predicted pose shows go to ICP, so a specular face's reflections (points that lie behind it)
cannot pull the track."""

from __future__ import annotations

import numpy as np
import pytest

from algorithms.config import load_variant
from algorithms.medium import MediumRange
from algorithms.verification import near_visible_surface, near_visible_surface_reference
from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.estimates import SparseCloud, Status
from harness.core.types import StereoFrame

RANGE_M = 2.0


@pytest.mark.parametrize("seed", range(6))
def test_near_visible_surface_matches_its_reference(seed):
    """Random depth maps with empty regions, random points in front of and behind them, some
    outside the image or behind the camera: the vectorised test and the slow one agree."""
    rng = np.random.default_rng(seed)
    h, w = rng.integers(8, 40, size=2)
    depth = rng.uniform(1.0, 3.0, (h, w))
    depth[rng.random((h, w)) < 0.4] = np.inf
    K = np.array([[w * 0.8, 0, w / 2], [0, w * 0.8, h / 2], [0, 0, 1.0]])
    uv = rng.uniform(-3, [w + 3, h + 3], (300, 2))
    z = rng.uniform(-0.5, 4.0, 300)
    u, v = np.rint(uv[:150]).astype(int).T
    on = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    near = np.where(on, depth[np.clip(v, 0, h - 1), np.clip(u, 0, w - 1)], np.inf)
    z[:150] = np.where(np.isfinite(near), near + rng.uniform(-0.3, 0.3, 150), z[:150])  # half near a surface
    pts = np.c_[(uv[:, 0] - K[0, 2]) * z / K[0, 0], (uv[:, 1] - K[1, 2]) * z / K[1, 1], z]
    for tol, reach in ((0.05, 0), (0.2, 1), (0.5, 2)):
        got = near_visible_surface(pts, depth, K, tol, reach)
        np.testing.assert_array_equal(got, near_visible_surface_reference(pts, depth, K, tol, reach))
        assert 0 < got.sum() < len(pts)


@pytest.fixture(scope="module")
def scene():
    """The comms mockup 3 m ahead (its near faces about 2 m), turned to show two faces of the bus;
    the stereo points: 150 on the visible surface (1 cm noise) and 250 reflections, visible points
    0.4-0.6 m further along their rays."""
    from renderers.assets import build_target_model

    model = build_target_model("comms", n_surface_points=4000)
    R = se3.so3_exp(np.radians(35.0) * np.array([0.0, 1.0, 0.0])) @ se3.so3_exp(np.radians(-90) * np.array([1, 0, 0]))
    T_truth = se3.make_T(R, [0.0, 0.0, RANGE_M + 1.0])
    rig = StereoRig.parallel(CameraIntrinsics.from_hfov(320, 240, 60.0), 0.3)
    return model, T_truth, rig


def _medium(model, rig, gate: float) -> MediumRange:
    v = load_variant("default")
    v = v.model_copy(update={"medium": v.medium.model_copy(update={"visibility_gate": gate})})
    return MediumRange(v, rig, model)


def _cloud(med: MediumRange, model, T: np.ndarray, rng) -> SparseCloud:
    p = se3.transform_points(T, model.surface_points_m)
    K, size = med.view_scorer.working(RANGE_M)
    seen = p[near_visible_surface(p, med.view_scorer.depth_buffer(T, K, size), K, 0.03, reach_px=0)]
    good = seen[rng.choice(len(seen), 150, replace=False)] + rng.normal(0, 0.01, (150, 3))
    ghost = seen[rng.choice(len(seen), 250, replace=False)]
    ghost = ghost * (1 + rng.uniform(0.4, 0.6, (250, 1)) / np.linalg.norm(ghost, axis=1, keepdims=True))
    pts = np.vstack([good, ghost])
    return SparseCloud(status=Status.OK, points_cam_m=pts, uv_left=np.zeros((400, 2)), uv_right=np.zeros((400, 2)),
                       quality=np.ones(400))  # fmt: skip


@pytest.mark.parametrize("gate", [0.0, 0.02])
def test_a_track_that_reflections_pull_away_is_tracked_again_on_the_visible_points(scene, gate):
    """From a prediction 2 deg and 3 cm off, ICP on all the points is pulled along the line of
    sight by the reflections, beyond the jump gate (rejected); with the gate the frame is tracked
    again on the points near the predicted visible surface and ends within 1 cm and 0.5 deg."""
    model, T_truth, rig = scene
    med = _medium(model, rig, gate)
    cloud = _cloud(med, model, T_truth, np.random.default_rng(1))
    dR = se3.so3_exp(np.radians(2.0) * np.array([0.0, 0.0, 1.0]))
    med.seed_track(0.0, se3.make_T(dR @ T_truth[:3, :3], T_truth[:3, 3] + [0.02, -0.02, 0.01]))
    img = np.zeros((rig.left.height_px, rig.left.width_px), np.uint16)
    ms: dict = {}
    est = med._track(StereoFrame(1, 0.0, img, img, 2.0, 12), cloud, ms)
    if not gate:
        assert est.status is Status.REJECTED and "jump" in est.reason and "tracking.visibility" not in ms
        return
    assert est.status is Status.OK and "tracking.visibility" in ms
    assert 150 <= est.extras["visible_points"] < 200  # the 150 on the surface, a few reflections
    assert np.linalg.norm(est.T_cam_target[:3, 3] - T_truth[:3, 3]) < 0.01
    assert se3.rotation_angle_deg(est.T_cam_target[:3, :3].T @ T_truth[:3, :3]) < 0.5


def test_the_gate_keeps_the_whole_cloud_while_rivals_are_decided(scene):
    """Rival hypotheses are tracked from their own predictions: the gate of one would bias them."""
    model, T_truth, rig = scene
    med = _medium(model, rig, 0.02)
    cloud = _cloud(med, model, T_truth, np.random.default_rng(2))
    med.hyps = [object()]
    assert med._visible(cloud, T_truth, {}) is cloud
