"""Synthetic sparse clouds sampled from a target model, with known truth (for tests and benchmarks).

``full_view`` samples the whole surface; ``single_view`` keeps what a camera sees from one side
(back faces and occluded samples removed with a z-buffer). Noise is isotropic Gaussian; outliers
are uniform in a box around the target.
"""

from __future__ import annotations

import numpy as np

from harness.core import se3
from harness.core.geometry import sample_triangles
from harness.core.types import TargetModel


def _dense(model: TargetModel, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    tri = model.triangles_m
    cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    pts, face = sample_triangles(tri, n, rng)
    normals = cr[face] / np.maximum(np.linalg.norm(cr[face], axis=1, keepdims=True), 1e-15)
    return pts, normals


def random_pose(rng: np.random.Generator, range_m: float) -> np.ndarray:
    """T_cam_target with a uniform random attitude, the target centred ``range_m`` ahead (+-5 %)."""
    t = np.array([0.0, 0.0, range_m]) + rng.uniform(-0.05, 0.05, 3) * range_m
    return se3.make_T(se3.random_rotation(rng), t)


def sample_cloud(
    model: TargetModel,
    T_cam_target: np.ndarray,
    n_points: int,
    rng: np.random.Generator,
    view: str = "full",
    noise_m: float = 0.005,
    outlier_fraction: float = 0.05,
    zbuffer_px: int = 256,
) -> np.ndarray:
    """(n_points, 3) points in the camera frame; ``view`` is "full" or "single"."""
    pts, nrm = _dense(model, max(20 * n_points, 50000), rng)
    if view == "single":
        pts = _visible(pts, nrm, T_cam_target, zbuffer_px)
    elif view != "full":
        raise ValueError(f"view must be 'full' or 'single' (got '{view}')")
    n_out = round(outlier_fraction * n_points)
    idx = rng.choice(len(pts), size=n_points - n_out, replace=len(pts) < n_points - n_out)
    inl = pts[idx] + rng.normal(0.0, noise_m, (len(idx), 3))
    lo, hi = model.vertices_m.min(axis=0), model.vertices_m.max(axis=0)
    mid, half = (lo + hi) / 2, 0.75 * (hi - lo)
    out = rng.uniform(mid - half, mid + half, (n_out, 3))
    p = np.vstack([inl, out])[rng.permutation(n_points)]
    return se3.transform_points(T_cam_target, p)


def _visible(pts: np.ndarray, nrm: np.ndarray, T_cam_target: np.ndarray, size: int) -> np.ndarray:
    """Samples facing the camera and nearest in a z-buffer (a pinhole with the target in view)."""
    p = se3.transform_points(T_cam_target, pts)
    n = nrm @ T_cam_target[:3, :3].T
    facing = np.einsum("ij,ij->i", n, p) < 0
    uv = p[:, :2] / p[:, 2:3]
    lim = np.abs(uv).max() * 1.0001
    ij = np.clip(((uv / lim + 1) / 2 * size).astype(int), 0, size - 1)
    cell = ij[:, 0] * size + ij[:, 1]
    zbuf = np.full(size * size, np.inf)
    np.minimum.at(zbuf, cell, p[:, 2])
    seen = facing & (p[:, 2] <= zbuf[cell] + 0.02 * np.median(p[:, 2]) / 10)
    return pts[seen]
