"""Model-free motion: robust rigid fits with outliers, rigidity pruning, degenerate inputs."""

import numpy as np
import pytest

from algorithms.motion import RigidMotion, RigidMotionConfig, _rigid_subset
from harness.core import se3
from harness.core.estimates import SparseCloud, Status
from harness.core.types import StereoFrame


def correspondences(rng, n=300, outliers=0.3):
    A = rng.uniform([-2, -2, 8], [2, 2, 12], (n, 3))
    T = se3.make_T(se3.so3_exp(np.radians([0.5, -1.0, 0.8])), [0.02, -0.01, -0.2])
    B = se3.transform_points(T, A) + rng.normal(0, 0.003, (n, 3))
    bad = rng.random(n) < outliers
    B[bad] += rng.uniform(-0.5, 0.5, (bad.sum(), 3))
    return A, B, T, bad


@pytest.mark.parametrize("estimator", ["ransac", "lmeds"])
def test_robust_fit_recovers_the_motion_with_30pc_outliers(estimator, rng):
    A, B, T, bad = correspondences(rng)
    m = RigidMotion(RigidMotionConfig(estimator=estimator))
    T_est, inl = m._robust(A, B)
    assert np.linalg.norm(T_est[:3, 3] - T[:3, 3]) < 0.005
    assert se3.rotation_angle_deg(T_est[:3, :3].T @ T[:3, :3]) < 0.05
    assert np.mean(inl[~bad]) > 0.9 and np.mean(inl[bad]) < 0.1


def test_rigidity_prunes_false_matches(rng):
    A, B, _, bad = correspondences(rng, outliers=0.2)
    keep = _rigid_subset(A, B, RigidMotionConfig())
    assert np.mean(keep[~bad]) > 0.9
    assert np.mean(keep[bad]) < 0.3


def test_no_stereo_points_is_no_estimate():
    m = RigidMotion(RigidMotionConfig())
    img = np.zeros((48, 64), np.uint16)
    frame = StereoFrame(0, 0.0, img, img, 5.0, 12)
    r = m.update(frame, SparseCloud(Status.NO_ESTIMATE, reason="blank image"))
    assert r.status is Status.NO_ESTIMATE and "blank" in r.reason
    assert not r.safe


@pytest.mark.parametrize("estimator", ["ransac", "lmeds"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_batched_robust_fit_matches_the_one_at_a_time_reference(estimator, seed):
    """``robust_rigid_fit`` scores its hypotheses in batches; from the same generator state it
    draws the same samples and keeps the same one as ``robust_rigid_fit_reference``, on matches
    with 30 % outliers, and both recover the motion."""
    from algorithms.motion import RigidMotionConfig, robust_rigid_fit, robust_rigid_fit_reference
    from algorithms.registration import kabsch, kabsch_triples

    rng = np.random.default_rng(seed)
    A = rng.uniform(-1, 1, (437, 3)) + np.array([0, 0, 8.0])
    T_true = se3.make_T(se3.so3_exp(rng.normal(0, 0.05, 3)), rng.normal(0, 0.1, 3))
    B = se3.transform_points(T_true, A) + rng.normal(0, 0.003, A.shape)
    bad = rng.random(len(A)) < 0.3
    B[bad] += rng.normal(0, 0.5, (int(bad.sum()), 3))
    cfg = RigidMotionConfig(estimator=estimator, iterations=120)
    T, inl = robust_rigid_fit(A, B, cfg, np.random.default_rng(seed))
    T_ref, inl_ref = robust_rigid_fit_reference(A, B, cfg, np.random.default_rng(seed))
    np.testing.assert_array_equal(inl, inl_ref)
    np.testing.assert_allclose(T, T_ref, atol=1e-12)
    assert se3.rotation_angle_deg((se3.invert(T_true) @ T)[:3, :3]) < 0.2
    trip = rng.integers(0, len(A), (7, 3))  # the batched Kabsch, problem by problem
    for k, T_k in enumerate(kabsch_triples(A[trip], B[trip])):
        np.testing.assert_allclose(T_k, kabsch(A[trip[k]], B[trip[k]]), atol=1e-9)
