"""The joint point + edge refinement of a tracked pose (``algorithms.edge_refine``): on noisy points
that leave a turn nearly free and an image drawn from the creases at the truth, it brings a pose
turned off in that direction back; at the truth it stays; the Jacobians match finite differences."""

import numpy as np

from algorithms.edge_refine import edge_terms, point_terms, refine_with_edges
from algorithms.edge_verification import EdgeScorer
from harness.core import se3
from harness.core.camera import CameraIntrinsics
from tests.crease_maps import crease_distance_map

INTR = CameraIntrinsics.from_hfov(640, 480, 40.0)


def _truth() -> np.ndarray:
    return se3.make_T(se3.so3_exp(np.array([0.3, -0.4, 0.2])) @ np.diag([1.0, -1.0, -1.0]), np.array([0.2, -0.1, 12.0]))


def _cloud(model, T: np.ndarray, rng, depth_noise_m: float, front_m: float | None = None) -> np.ndarray:
    """2000 model surface points at T, camera frame, with noise along the line of sight; with
    ``front_m``, only those within that depth of the nearest (a face seen head on: what sparse
    stereo leaves to ICP at range, with turns and slides left free)."""
    p = se3.transform_points(T, model.surface_points_m)
    if front_m is not None:
        p = p[p[:, 2] < p[:, 2].min() + front_m]
    p = p[rng.choice(len(p), min(2000, len(p)), replace=False)]
    return p * (1.0 + rng.normal(0.0, depth_noise_m, (len(p), 1)) / p[:, 2:3])


def _setup(radarsat):
    """The scorer, the truth, and the distance map (with its gradient) of the visible crease
    samples' pixels at the truth (``tests.crease_maps``)."""
    scorer = EdgeScorer(radarsat, INTR)
    T = _truth()
    dist = crease_distance_map(scorer, INTR, T)
    return scorer, T, dist, scorer.distance_gradient(dist)


def _refine(scorer, grid, T0, cloud, dist, grad, sigma_e_px=2.0):
    return refine_with_edges(
        T0,
        cloud,
        grid,
        scorer.points,
        scorer.normals,
        INTR,
        dist,
        grad,
        gate_m=0.25,
        iterations=30,
        sigma_e_px=sigma_e_px,
    )


def _angle(T: np.ndarray, T_ref: np.ndarray) -> float:
    return se3.rotation_angle_deg(T[:3, :3].T @ T_ref[:3, :3])


def test_a_turned_pose_comes_back_nearer_with_the_edges_than_with_the_points_alone(radarsat, radarsat_grid, rng):
    scorer, T, dist, grad = _setup(radarsat)
    cloud = _cloud(radarsat, T, rng, depth_noise_m=0.05, front_m=1.0)
    assert len(cloud) > 300
    c = cloud.mean(axis=0)
    for axis in np.eye(3):  # turned 0.75 deg about each camera axis through the points' centroid
        R = se3.so3_exp(np.radians(0.75) * axis)
        T0 = se3.make_T(R, c - R @ c) @ T
        out = _refine(scorer, radarsat_grid, T0, cloud, dist, grad)
        points_only = _refine(scorer, radarsat_grid, T0, cloud, dist, grad, sigma_e_px=1e3)
        assert out.kept and out.cost_end < out.cost_start
        assert _angle(out.T_cam_target, T) < 0.5 * _angle(T0, T), axis
        assert _angle(out.T_cam_target, T) < 0.7 * _angle(points_only.T_cam_target, T), axis


def test_the_truth_stays_where_it_is(radarsat, radarsat_grid, rng):
    scorer, T, dist, grad = _setup(radarsat)
    cloud = _cloud(radarsat, T, rng, depth_noise_m=0.02)
    out = _refine(scorer, radarsat_grid, T, cloud, dist, grad)
    assert _angle(out.T_cam_target, T) < 0.3
    assert np.linalg.norm(out.T_cam_target[:3, 3] - T[:3, 3]) < 0.02


def test_the_jacobians_match_finite_differences(radarsat, radarsat_grid, rng):
    scorer, T, _, _ = _setup(radarsat)
    T0 = se3.make_T(se3.so3_exp(np.array([0.004, -0.003, 0.002])), np.array([0.01, -0.01, 0.02])) @ T
    cloud = _cloud(radarsat, T, rng, depth_noise_m=0.0)[:300]
    # a linear "distance map": its Sobel gradient and bilinear reads are exact, so the edge term's
    # Jacobian is the projection's alone
    v, u = np.mgrid[0 : INTR.height_px, 0 : INTR.width_px].astype(np.float32)
    plane = (0.3 * u - 0.7 * v + 500.0).astype(np.float32)
    grad = scorer.distance_gradient(plane)
    np.testing.assert_allclose(grad[0][1:-1, 1:-1], 0.3, atol=1e-4)
    r, J = point_terms(radarsat_grid, cloud, T0, 0.5)
    d, Je = edge_terms(scorer.points, scorer.normals, T0, INTR, plane, grad, 1e9)
    assert len(d) > 100
    h = 1e-6
    for k in range(6):
        xi = np.zeros(6)
        xi[k] = h
        Tk = se3.make_T(se3.so3_exp(xi[:3]), xi[3:]) @ T0
        rk, _ = point_terms(radarsat_grid, cloud, Tk, 0.5)
        # point-to-plane's linearisation: the closest point is held (same grid cell) and the normal's
        # turn left out: the residual's tangential offset to the grid's sample (a few cm) per radian
        np.testing.assert_allclose((rk - r) / h, J[:, k], rtol=0.02, atol=0.05)
        dk, _ = edge_terms(scorer.points, scorer.normals, Tk, INTR, plane, grad, 1e9)
        np.testing.assert_allclose((dk - d) / h, Je[:, k], rtol=1e-3, atol=1e-2)
