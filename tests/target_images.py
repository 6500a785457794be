"""Synthetic visual-target images (anti-aliased polygons of the projected dots), for tests and
benchmarks of the short-range module where a render would be slow."""

from __future__ import annotations

import cv2
import numpy as np

from harness.core import se3
from harness.core.camera import CameraIntrinsics
from harness.core.types import TargetModel

SHIFT = 4  # cv2 sub-pixel bits


def _poly(intr: CameraIntrinsics, T_cam_vt: np.ndarray, centre_vt: np.ndarray, r: float, n: int = 64):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = centre_vt + np.column_stack([r * np.cos(a), r * np.sin(a), np.zeros(n)])
    uv = intr.project(se3.transform_points(T_cam_vt, rim))
    return np.round(uv * (1 << SHIFT)).astype(np.int32)


def target_image(
    model: TargetModel,
    intr: CameraIntrinsics,
    T_cam_target: np.ndarray,
    rng: np.random.Generator,
    hide: tuple[int, ...] = (),
    glints: list[tuple[float, float, float]] = (),
    bit_depth: int = 12,
) -> np.ndarray:
    """uint16 image: dark plate, bright dots (``hide`` removes some), glints as bright discs at
    (u, v, radius_px), shot-like noise."""
    vt = model.visual_target
    T = T_cam_target @ vt.T_target_vt
    img = np.zeros((intr.height_px, intr.width_px), np.float32)
    half = vt.plate_size_m[0] / 2
    plate = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]])
    pp = np.round(intr.project(se3.transform_points(T, plate)) * (1 << SHIFT)).astype(np.int32)
    cv2.fillPoly(img, [pp], 0.005, cv2.LINE_AA, SHIFT)  # a black plate, as rendered
    for k, (d, r) in enumerate(zip(vt.dots_vt_m, vt.dot_radii_m, strict=True)):
        if k not in hide:
            cv2.fillPoly(img, [_poly(intr, T, d, r)], 0.85, cv2.LINE_AA, SHIFT)
    for u, v, r in glints:
        cv2.circle(img, (int(u * 16), int(v * 16)), int(r * 16), 1.0, -1, cv2.LINE_AA, SHIFT)
    full = 2**bit_depth - 1
    img = img * full + rng.normal(0, 3.0, img.shape)
    return np.clip(img, 0, full).astype(np.uint16)


def facing_pose(model: TargetModel, range_m: float, rng: np.random.Generator, tilt_deg: float = 15.0) -> np.ndarray:
    """T_cam_target with the camera ``range_m`` in front of the visual target, looking at it, tilted."""
    vt = model.visual_target
    ax = rng.normal(size=3)
    ax[2] = 0
    ax /= np.linalg.norm(ax)
    R_cam_vt = se3.so3_exp(ax * np.radians(rng.uniform(0, tilt_deg))) @ np.diag([1.0, -1.0, -1.0])
    T_cam_vt = se3.make_T(R_cam_vt, np.array([0.0, 0.0, range_m]) + rng.uniform(-0.1, 0.1, 3) * range_m * 0.2)
    return T_cam_vt @ se3.invert(vt.T_target_vt)
