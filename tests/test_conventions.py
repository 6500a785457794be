import numpy as np
import pytest

from harness.core import se3
from harness.core.camera import CameraIntrinsics
from harness.core.conventions import (
    intrinsics_from_mitsuba,
    mitsuba_pinhole,
    mitsuba_to_world,
    opencv_from_mitsuba_to_world,
)


def test_pose_round_trip(rng):
    T = se3.make_T(se3.random_rotation(rng), rng.normal(size=3))
    np.testing.assert_allclose(opencv_from_mitsuba_to_world(mitsuba_to_world(T)), T, atol=1e-12)
    M = mitsuba_to_world(T)
    # Mitsuba x = -OpenCV x, y = -OpenCV y, same z (forward) and centre
    np.testing.assert_allclose(M[:3, 0], -T[:3, 0])
    np.testing.assert_allclose(M[:3, 1], -T[:3, 1])
    np.testing.assert_allclose(M[:3, 2:], T[:3, 2:])


def test_intrinsics_round_trip():
    intr = CameraIntrinsics(1024, 768, 1300.0, 1300.0, 500.25, 390.5)
    back = intrinsics_from_mitsuba(mitsuba_pinhole(intr))
    for a, b in zip(intr.to_dict().values(), back.to_dict().values(), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_rejects_non_square_pixels():
    with pytest.raises(ValueError, match="fx == fy"):
        mitsuba_pinhole(CameraIntrinsics(10, 10, 5.0, 6.0, 4.5, 4.5))


@pytest.mark.render
def test_mitsuba_rays_through_pixel_centres_match_opencv(rng):
    """Rays Mitsuba's sensor casts through pixel centres hit the OpenCV back-projection."""
    from renderers.mitsuba.llvm import load_mitsuba

    mi = load_mitsuba()
    intr = CameraIntrinsics(320, 240, 300.0, 300.0, 170.3, 111.7)
    pin = mitsuba_pinhole(intr)
    T_world_cam = se3.make_T(se3.random_rotation(rng), rng.normal(size=3))
    sensor = mi.load_dict(
        {
            "type": "perspective",
            "fov_axis": "x",
            "fov": pin.x_fov_deg,
            "principal_point_offset_x": pin.principal_point_offset_x,
            "principal_point_offset_y": pin.principal_point_offset_y,
            "to_world": mi.ScalarTransform4f(mitsuba_to_world(T_world_cam)),
            "film": {"type": "hdrfilm", "width": 320, "height": 240},
        }
    )
    uv = rng.uniform([0, 0], [319, 239], size=(64, 2))
    pos = mi.Point2f((uv[:, 0] + 0.5) / 320, (uv[:, 1] + 0.5) / 240)
    ray, _ = sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5, 0.5))
    o = np.asarray(ray.o).reshape(-1, 3) if np.asarray(ray.o).shape[-1] == 3 else np.asarray(ray.o).T
    d = np.asarray(ray.d).reshape(-1, 3) if np.asarray(ray.d).shape[-1] == 3 else np.asarray(ray.d).T
    # intersect each ray with the plane z_cam = 4 and project with OpenCV
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    o_c, d_c = (o - t) @ R, d @ R
    p_c = o_c + d_c * ((4.0 - o_c[:, 2]) / d_c[:, 2])[:, None]
    np.testing.assert_allclose(intr.project(p_c), uv, atol=2e-3)
