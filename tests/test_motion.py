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
