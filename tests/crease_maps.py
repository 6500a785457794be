"""Synthetic edge images for the crease scorer's users: the distance map of an edge map that holds
the pixels of the model's visible crease samples at a pose (what a rendered image's Canny map gives
for steps at the creases; a thin bright line has an edge on each side, a minimum off its centre)."""

from __future__ import annotations

import cv2
import numpy as np

from algorithms.edge_verification import EdgeScorer
from harness.core import se3
from harness.core.camera import CameraIntrinsics


def crease_distance_map(scorer: EdgeScorer, intr: CameraIntrinsics, T_cam_target: np.ndarray) -> np.ndarray:
    """Distance (px, float32 (H, W)) to the nearest visible crease sample's pixel at ``T_cam_target``."""
    p = se3.transform_points(T_cam_target, scorer.points)
    eye = se3.invert(T_cam_target)[:3, 3]
    facing = np.any(np.einsum("nkj,nj->nk", scorer.normals, eye - scorer.points) > 0, axis=1)
    u, v = np.round(intr.project(p[facing & (p[:, 2] > 0.05)])).astype(int).T
    ok = (u >= 0) & (v >= 0) & (u < intr.width_px) & (v < intr.height_px)
    edges = np.zeros((intr.height_px, intr.width_px), np.uint8)
    edges[v[ok], u[ok]] = 255
    return cv2.distanceTransform(255 - edges, cv2.DIST_L2, 3)
