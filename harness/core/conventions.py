"""The one place that converts between OpenCV and Mitsuba camera conventions.

Mitsuba's camera frame is OpenCV's rotated by 180 degrees about z: Mitsuba x points left, y up,
z forward. With ``fov_axis = "x"``:
``fx = fy = (W / 2) / tan(x_fov / 2)``, ``cx = W (0.5 - ppo_x) - 0.5``, ``cy = H (0.5 - ppo_y) - 0.5``
with OpenCV pixel centres on integers (``ppo`` = Mitsuba's ``principal_point_offset_x/y``).
Checked against rays Mitsuba casts through pixel centres in ``tests/test_conventions.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from harness.core.camera import CameraIntrinsics

# Camera-frame change: p_mitsuba = FLIP @ p_opencv (and back: FLIP is its own inverse).
FLIP_CV_MI = np.diag([-1.0, -1.0, 1.0, 1.0])


def mitsuba_to_world(T_world_cam_cv: np.ndarray) -> np.ndarray:
    """Mitsuba sensor ``to_world`` for an OpenCV camera pose T_world_cam (4x4, rigid)."""
    return np.asarray(T_world_cam_cv, dtype=float) @ FLIP_CV_MI


def opencv_from_mitsuba_to_world(to_world: np.ndarray) -> np.ndarray:
    """OpenCV T_world_cam from a Mitsuba sensor ``to_world`` (inverse of mitsuba_to_world)."""
    return np.asarray(to_world, dtype=float) @ FLIP_CV_MI


@dataclass(frozen=True)
class MitsubaPinhole:
    """Mitsuba perspective-sensor parameters equivalent to an OpenCV pinhole."""

    width_px: int
    height_px: int
    x_fov_deg: float
    principal_point_offset_x: float
    principal_point_offset_y: float


def mitsuba_pinhole(intr: CameraIntrinsics) -> MitsubaPinhole:
    """Perspective-sensor parameters for OpenCV intrinsics; needs square pixels, no distortion."""
    if not math.isclose(intr.fx_px, intr.fy_px, rel_tol=1e-9):
        raise ValueError(f"Mitsuba's perspective sensor needs fx == fy, got {intr.fx_px}, {intr.fy_px}")
    if any(abs(k) > 0 for k in intr.dist):
        raise ValueError("lens distortion is not native in Mitsuba: render pinhole and warp")
    W, H = intr.width_px, intr.height_px
    x_fov = 2.0 * math.degrees(math.atan((W / 2.0) / intr.fx_px))
    return MitsubaPinhole(W, H, x_fov, 0.5 - (intr.cx_px + 0.5) / W, 0.5 - (intr.cy_px + 0.5) / H)


def intrinsics_from_mitsuba(p: MitsubaPinhole) -> CameraIntrinsics:
    """OpenCV intrinsics of a Mitsuba perspective sensor with fov_axis = x."""
    f = (p.width_px / 2.0) / math.tan(math.radians(p.x_fov_deg) / 2.0)
    cx = p.width_px * (0.5 - p.principal_point_offset_x) - 0.5
    cy = p.height_px * (0.5 - p.principal_point_offset_y) - 0.5
    return CameraIntrinsics(p.width_px, p.height_px, f, f, cx, cy)
