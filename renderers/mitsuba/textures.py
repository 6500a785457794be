"""Procedural textures (numpy only): seeded MLI crinkle normal maps and solar-cell grids."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def crinkle_normal_map(
    seed: int, size: int = 512, facets: int = 90, facet_tilt: float = 0.12, crease_slope: float = 0.12
) -> np.ndarray:
    """A tileable tangent-space normal map (size, size, 3) in [0, 1] for crinkled MLI foil.

    Random planar facets (periodic Voronoi cells, each with a random tilt) plus crease lines from
    steep noise (power spectrum ~ 1/f^4.5), as measured to look right on this kind of foil.
    """
    rng = np.random.default_rng(seed)
    # steep 1/f^4.5 noise height field (amplitude ~ f^-2.25), periodic by construction
    fx = np.fft.fftfreq(size)[:, None]
    fy = np.fft.fftfreq(size)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    spectrum = (rng.normal(size=(size, size)) + 1j * rng.normal(size=(size, size))) * f**-2.25
    spectrum[0, 0] = 0
    h = np.real(np.fft.ifft2(spectrum))
    gy, gx = np.gradient(h)
    rms = np.sqrt(np.mean(gx**2 + gy**2)) + 1e-12
    gx, gy = gx * crease_slope / rms, gy * crease_slope / rms  # RMS crease slope
    # periodic Voronoi facets with random slopes
    sites = rng.random((facets, 2))
    tree = cKDTree(sites, boxsize=1.0)
    u = (np.arange(size) + 0.5) / size
    grid = np.stack(np.meshgrid(u, u, indexing="ij"), axis=-1).reshape(-1, 2)
    _, cell = tree.query(grid)
    tilt = rng.normal(scale=facet_tilt, size=(facets, 2))[cell].reshape(size, size, 2)
    n = np.stack([-(gx + tilt[..., 0]), -(gy + tilt[..., 1]), np.ones_like(gx)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return ((n + 1.0) / 2.0).astype(np.float32)


def solar_cell_albedo(size: int = 256, cells: int = 4) -> np.ndarray:
    """Reflectance (size, size, 3): dark blue cells, thin silver busbars, light gaps."""
    img = np.empty((size, size, 3), np.float32)
    img[:] = (0.015, 0.02, 0.06)
    pitch = size // cells
    idx = np.arange(size)
    gap = (idx % pitch) < max(1, pitch // 24)
    img[gap, :] = (0.35, 0.35, 0.35)
    img[:, gap] = (0.35, 0.35, 0.35)
    fingers = (idx % max(2, pitch // 8)) == 0
    img[:, fingers] = np.maximum(img[:, fingers], (0.12, 0.12, 0.13))
    return img
