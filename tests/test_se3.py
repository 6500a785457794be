import numpy as np
import pytest

from harness.core import se3


def test_quaternion_round_trip(rng):
    for _ in range(200):
        R = se3.random_rotation(rng)
        q = se3.rotmat_to_quat(R)
        assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
        np.testing.assert_allclose(se3.quat_to_rotmat(q), R, atol=1e-12)


def test_exp_log_round_trip(rng):
    for _ in range(200):
        v = rng.normal(size=3)
        v *= rng.uniform(0, np.pi - 1e-3) / np.linalg.norm(v)
        np.testing.assert_allclose(se3.so3_log(se3.so3_exp(v)), v, atol=1e-9)
    np.testing.assert_allclose(se3.so3_exp(np.zeros(3)), np.eye(3))


def test_compose_invert(rng):
    R1, R2 = se3.random_rotation(rng), se3.random_rotation(rng)
    T_a_b = se3.make_T(R1, rng.normal(size=3))
    T_b_c = se3.make_T(R2, rng.normal(size=3))
    p_c = rng.normal(size=(10, 3))
    p_a = se3.transform_points(T_a_b @ T_b_c, p_c)
    np.testing.assert_allclose(se3.transform_points(T_a_b, se3.transform_points(T_b_c, p_c)), p_a)
    np.testing.assert_allclose(se3.invert(T_a_b) @ T_a_b, np.eye(4), atol=1e-12)
    stack = np.stack([T_a_b, T_b_c])
    np.testing.assert_allclose(se3.invert(stack)[1], se3.invert(T_b_c))


def test_quat_multiply_matches_matrices(rng):
    q1, q2 = rng.normal(size=4), rng.normal(size=4)
    q1, q2 = q1 / np.linalg.norm(q1), q2 / np.linalg.norm(q2)
    np.testing.assert_allclose(
        se3.quat_to_rotmat(se3.quat_multiply(q1, q2)), se3.quat_to_rotmat(q1) @ se3.quat_to_rotmat(q2), atol=1e-12
    )


def test_rotation_angle(rng):
    for angle in (0.0, 1.0, 45.0, 179.0):
        axis = rng.normal(size=3)
        R = se3.so3_exp(axis / np.linalg.norm(axis) * np.radians(angle))
        assert abs(se3.rotation_angle_deg(R) - angle) < 1e-6


def test_look_at_points_z_at_target_and_up_is_minus_y():
    T = se3.look_at([0, 10, 0], [0, 0, 0], up_hint=[0, 0, 1])
    np.testing.assert_allclose(T[:3, 2], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1], atol=1e-12)  # image y (down) = world -z
    assert np.linalg.det(T[:3, :3]) > 0.999


def test_pose_distance_is_metres_plus_radians(rng):
    T = se3.make_T(se3.random_rotation(rng), rng.normal(size=3))
    shift = se3.make_T(np.eye(3), [0.3, 0.0, 0.4])
    turn = se3.make_T(se3.so3_exp(np.array([0.0, np.pi / 2, 0.0])), np.zeros(3))
    assert se3.pose_distance(T, T) == pytest.approx(0.0, abs=1e-7)
    assert se3.pose_distance(shift @ T, T) == pytest.approx(0.5)
    assert se3.pose_distance(T @ turn, T) == pytest.approx(np.pi / 2)  # the same origin, turned
    assert se3.pose_distance(T, shift @ T @ turn) == pytest.approx(se3.pose_distance(shift @ T @ turn, T))
