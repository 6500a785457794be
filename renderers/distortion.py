"""Lens distortion rendered exactly: an ideal pinhole image wide enough to hold every distorted
pixel's line of sight, remapped into the distorted image.

For each pixel centre (u, v) of the distorted image, ``cv2.undistortPoints`` (iterated to 1e-12)
gives the normalised ideal coordinates of its line of sight; the same focal length and a shifted
principal point place them in the wide ideal image, which Mitsuba renders as a pinhole. Radiance
is intensive (per solid angle), so resampling it needs no Jacobian; the bilinear interpolation
adds a little blur (dot centroids stay within 0.074 px RMS of the truth: ``benchmarks/geometry.py``).
Truth stays exact: depth and masks are cast through the
distorted pixels' own rays (``CameraIntrinsics.rays``), dots projected through the distortion
(``CameraIntrinsics.project``, equal to ``cv2.projectPoints``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from harness.core.camera import CameraIntrinsics
from scenarios.spec import NO_DISTORTION

MARGIN_PX = 3  # ideal pixels beyond the outermost line of sight (the bilinear footprint, and some)


@dataclass(frozen=True)
class LensWarp:
    """The wide ideal camera of a distorted one, and the maps (H, W) float32 from each distorted
    pixel into it (``cv2.remap``)."""

    ideal: CameraIntrinsics
    map_u: np.ndarray
    map_v: np.ndarray

    def apply(self, ideal_image: np.ndarray) -> np.ndarray:
        import cv2

        return cv2.remap(ideal_image, self.map_u, self.map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def lens_warp(intr: CameraIntrinsics) -> LensWarp | None:
    """The warp that renders ``intr``'s distortion; None for an ideal pinhole."""
    if not intr.distorted:
        return None
    W, H = intr.width_px, intr.height_px
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    d = intr.rays(np.column_stack([u.ravel(), v.ravel()]))
    x, y = d[:, 0] / d[:, 2], d[:, 1] / d[:, 2]
    ui, vi = intr.fx_px * x + intr.cx_px, intr.fy_px * y + intr.cy_px
    u0, v0 = np.floor(ui.min()) - MARGIN_PX, np.floor(vi.min()) - MARGIN_PX
    w = int(np.ceil(ui.max()) - u0) + MARGIN_PX + 1
    h = int(np.ceil(vi.max()) - v0) + MARGIN_PX + 1
    ideal = replace(intr, width_px=w, height_px=h, cx_px=intr.cx_px - u0, cy_px=intr.cy_px - v0, dist=NO_DISTORTION)
    return LensWarp(ideal, (ui - u0).reshape(H, W).astype(np.float32), (vi - v0).reshape(H, W).astype(np.float32))
