import cv2
import numpy as np

from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig


def test_projection_matches_opencv(rng):
    intr = CameraIntrinsics.from_hfov(1024, 768, 40.0)
    assert abs(intr.hfov_deg - 40.0) < 1e-9
    p = rng.uniform([-2, -2, 3], [2, 2, 20], size=(100, 3))
    uv_cv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), intr.K, np.zeros(5))
    np.testing.assert_allclose(intr.project(p), uv_cv[:, 0], atol=1e-9)


def test_rays_invert_projection(rng):
    intr = CameraIntrinsics(640, 480, 500.0, 500.0, 321.3, 239.1)
    uv = rng.uniform([0, 0], [639, 479], size=(50, 2))
    d = intr.rays(uv)
    np.testing.assert_allclose(intr.project(d * 7.0), uv, atol=1e-9)


def test_rig_round_trip_and_opencv_extrinsics():
    rig = StereoRig.parallel(CameraIntrinsics.from_hfov(1024, 768, 40), 0.3)
    d = rig.to_dict()
    rig2 = StereoRig.from_dict(d)
    np.testing.assert_allclose(rig2.T_left_right, rig.T_left_right)
    # cv2 convention: p_right = R p_left + T  -> the left camera centre sits at -B on right's x
    np.testing.assert_allclose(d["T"], [-0.3, 0, 0])
    assert rig.baseline_m == 0.3
    p_left = np.array([[0.3, 0.0, 5.0]])
    p_right = se3.transform_points(se3.invert(rig.T_left_right), p_left)
    np.testing.assert_allclose(p_right, [[0.0, 0.0, 5.0]])
