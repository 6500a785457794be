"""Stage 0: a distorted, slightly turned rig is rectified into the ideal pair the stages assume."""

import numpy as np
import pytest

from algorithms.rectify import Rectifier, is_rectified
from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.types import StereoFrame

IDEAL = CameraIntrinsics.from_hfov(640, 480, 40.0)


def _blobs(intr: CameraIntrinsics, p_cam: np.ndarray, sigma: float = 1.6) -> np.ndarray:
    img = np.zeros((intr.height_px, intr.width_px))
    yy, xx = np.mgrid[: intr.height_px, : intr.width_px]
    for u, v in intr.project(p_cam):
        img += 3000 * np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * sigma**2))
    return np.clip(img, 0, 4095).astype(np.uint16)


def _centroid(img: np.ndarray, uv: np.ndarray, r: int = 6) -> np.ndarray:
    u0, v0 = np.round(uv).astype(int)
    sub = img[v0 - r : v0 + r + 1, u0 - r : u0 + r + 1].astype(float)
    yy, xx = np.mgrid[v0 - r : v0 + r + 1, u0 - r : u0 + r + 1]
    return np.array([(sub * xx).sum(), (sub * yy).sum()]) / sub.sum()


def test_an_ideal_rig_passes_through_untouched():
    rig = StereoRig.parallel(IDEAL, 0.3)
    rect = Rectifier(rig)
    assert rect.identity and is_rectified(rig) and rect.rig is rig
    frame = StereoFrame(0, 0.0, np.ones((4, 4), np.uint16), np.ones((4, 4), np.uint16), 1.0, 12)
    assert rect.frame(frame) is frame
    T = se3.make_T(np.eye(3), [0, 0, 5.0])
    assert rect.to_camera(T) is T


def test_distorted_turned_pair_lands_on_the_rectified_projections():
    dist_l, dist_r = (-0.2, 0.05, 0.0005, -0.0005, 0.0), (-0.18, 0.04, -0.0004, 0.0003, 0.0)
    T_left_right = se3.make_T(se3.so3_exp(np.radians([0.3, -0.5, 0.4])), [0.3, 0.004, -0.002])
    rig = StereoRig(
        CameraIntrinsics(640, 480, IDEAL.fx_px, IDEAL.fx_px, 322.0, 236.5, dist_l),
        CameraIntrinsics(640, 480, IDEAL.fx_px * 1.002, IDEAL.fx_px * 1.002, 318.0, 241.0, dist_r),
        T_left_right,
    )
    rect = Rectifier(rig)
    assert not rect.identity and is_rectified(rect.rig)
    rng = np.random.default_rng(4)
    p_left = np.column_stack([rng.uniform(-1.2, 1.2, 12), rng.uniform(-0.8, 0.8, 12), rng.uniform(3.5, 5.0, 12)])
    p_right = se3.transform_points(se3.invert(T_left_right), p_left)
    frame = StereoFrame(0, 0.0, _blobs(rig.left, p_left), _blobs(rig.right, p_right), 1.0, 12)
    out = rect.frame(frame)
    # the rectified cameras: the left one turned by R1, the right one a baseline along its +x
    p_rect = p_left @ rect.R1.T
    uv_l = rect.rig.left.project(p_rect)
    uv_r = rect.rig.right.project(p_rect - np.array([rect.rig.baseline_m, 0, 0]))
    err_l = [np.linalg.norm(_centroid(out.left, uv) - uv) for uv in uv_l]
    err_r = [np.linalg.norm(_centroid(out.right, uv) - uv) for uv in uv_r]
    assert max(err_l) < 0.1 and max(err_r) < 0.1, (max(err_l), max(err_r))
    # and a pose found in the rectified frame comes back in the left camera's frame
    T_left_target = se3.make_T(se3.so3_exp([0.1, 0.2, -0.3]), [0.2, -0.1, 4.0])
    T_rect_target = se3.make_T(rect.R1, np.zeros(3)) @ T_left_target
    np.testing.assert_allclose(rect.to_camera(T_rect_target), T_left_target, atol=1e-12)


def test_the_calibration_error_is_what_the_system_is_given():
    from harness import render_job

    sc = render_job.prepare("medium_lens_calerr", {"frames": 2})
    true, given = sc.rig, sc.rig_given
    e = sc.spec.rig.calibration_error
    assert true.left.dist[0] == -0.15 and given.left.dist[0] == -0.15 + e.k1_error
    assert given.left.fx_px / true.left.fx_px - 1 == pytest.approx(e.focal_pct / 100)
    assert given.left.cx_px - true.left.cx_px == pytest.approx(e.principal_point_px[0])
    assert given.baseline_m / true.baseline_m - 1 == pytest.approx(e.baseline_pct / 100)
    turn = true.T_left_right[:3, :3].T @ given.T_left_right[:3, :3]
    assert se3.rotation_angle_deg(turn) == pytest.approx(float(np.linalg.norm(e.right_rotation_deg)), rel=1e-6)
    plain = render_job.prepare("medium_approach", {"frames": 2})
    assert plain.rig_given is plain.rig
