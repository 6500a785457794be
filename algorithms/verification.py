"""Hypothesis verification against the image: does the model, drawn at a pose, match what is lit?

A point cloud from one viewpoint fits a near-symmetric target almost equally well turned half
round (the bus, the SAR panel and the faces towards the camera map onto themselves; only the
wings and yokes break the symmetry). The image does not: under the half turn the wings move to
the other end. ``SilhouetteScorer`` draws the model's filled silhouette at a pose and compares it
with the left image's lit pixels: IoU (intersection over union; measured on the CI `full_approach`
at 640x480, 17-12 m: 0.60-0.67 for the hypotheses near the truth, 0.50-0.53 for the half-turned
ones), or ``coverage``, the lit fraction inside the silhouette (weaker: 0.92-0.96 against 0.90-0.97).
Black space is the background; a lit Earth behind the target (not yet rendered) would need a
background model.

Both masks are made at a working resolution chosen per frame so that the target spans about
``target_px`` pixels (the cost does not grow as the range closes;
``../shared/notes/medium-flip-diagnosis.md`` measured the same idea at full resolution).
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass

import cv2
import numpy as np

from harness.core.camera import CameraIntrinsics
from harness.core.types import TargetModel

MIN_DEPTH_M = 0.05


@dataclass(frozen=True)
class LitMask:
    """Lit pixels of one image (bool (h, w)) at a working resolution, and that resolution's K."""

    mask: np.ndarray
    n_lit: int
    K: np.ndarray  # (3, 3) intrinsics at the working resolution

    @property
    def size(self) -> tuple[int, int]:
        return self.mask.shape[1], self.mask.shape[0]


class SilhouetteScorer:
    """The model's silhouette at a pose against an image's lit pixels."""

    def __init__(
        self,
        model: TargetModel,
        intrinsics: CameraIntrinsics,
        target_px: float = 120.0,
        max_width_px: int = 320,
        close_fraction: float = 0.075,
    ):
        self.model = model
        self.intr = intrinsics
        self.target_px = target_px
        self.max_width_px = max_width_px
        self.close_px = max(1, round(close_fraction * target_px) | 1)  # odd

    def scale_for(self, range_m: float | None) -> float:
        """Working scale: the target (bounding diameter) spans about ``target_px`` at ``range_m``."""
        s = min(1.0, self.max_width_px / self.intr.width_px)
        if range_m is not None and range_m > 0:
            diameter_px = 2 * self.model.bounding_radius_m * self.intr.fx_px / range_m
            s = min(s, self.target_px / max(diameter_px, 1e-9))
        return max(s, 16.0 / self.intr.width_px)

    def working(self, range_m: float | None) -> tuple[np.ndarray, tuple[int, int]]:
        """(K (3, 3), (w, h)) of the working resolution at ``range_m`` (``scale_for``)."""
        s = self.scale_for(range_m)
        size = (max(1, round(self.intr.width_px * s)), max(1, round(self.intr.height_px * s)))
        sx, sy = size[0] / self.intr.width_px, size[1] / self.intr.height_px
        # pixel centres map as (u + 0.5) * s - 0.5 under resizing
        K = np.array(
            [
                [self.intr.fx_px * sx, 0, (self.intr.cx_px + 0.5) * sx - 0.5],
                [0, self.intr.fy_px * sy, (self.intr.cy_px + 0.5) * sy - 0.5],
                [0, 0, 1.0],
            ]
        )
        return K, size

    def lit(self, image: np.ndarray, range_m: float | None = None) -> LitMask:
        """Lit pixels: above the dark background by 5 robust sigmas and 2 % of the robust maximum, then
        closed by ``close_fraction`` of the target's size (fills the dark cells between a solar
        panel's lit grid lines, so that the lit region approaches the target's outline)."""
        K, size = self.working(range_m)
        small = cv2.resize(image.astype(np.float32), size, interpolation=cv2.INTER_AREA)
        bg, sigma = background_level(small)
        hi = float(np.percentile(small, 99.9))
        thr = bg + max(5.0 * sigma, 0.02 * (hi - bg), 1.0)
        mask = (small > thr).astype(np.uint8)
        kernel = np.ones((self.close_px, self.close_px), np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel).astype(bool)
        return LitMask(mask, int(mask.sum()), K)

    def silhouette(self, T_cam_target: np.ndarray, lit: LitMask) -> np.ndarray:
        """The model's filled silhouette (bool (h, w)): the pixel centres inside any triangle in front
        of the camera (no back-face culling, so it does not depend on the mesh's winding). Every
        triangle's bounding-box pixels are tested at once (a ragged, vectorised rasteriser);
        ``silhouette_reference`` is the slow, obviously correct version."""
        tri, _ = self._project(T_cam_target, lit.K, lit.size)
        w, h = lit.size
        mask = np.zeros((h, w), bool)
        if not len(tri):
            return mask
        idx, x, y = _candidate_pixels(tri, w, h)
        ok = _inside_edges(np.take(_edge_table(tri), idx, axis=0), x.astype(float), y.astype(float))
        mask[y[ok], x[ok]] = True
        return mask

    def depth_buffer(self, T_cam_target: np.ndarray, K: np.ndarray, size: tuple[int, int]) -> np.ndarray:
        """The model's visible depth (h, w) float64 (m, camera z; inf where no triangle covers the
        pixel centre) at a working resolution (``working``): the nearest triangle at each pixel
        centre, its depth interpolated perspective-correctly (1/z is linear in the image). The
        same ragged rasteriser as ``silhouette``; ``depth_buffer_reference`` is the slow one."""
        tri, z = self._project(T_cam_target, K, size)
        w, h = size
        depth = np.full(h * w, np.inf)
        if not len(tri):
            return depth.reshape(h, w)
        idx, x, y = _candidate_pixels(tri, w, h)
        e = np.take(_edge_table(tri), idx, axis=0)
        xf, yf = x.astype(float), y.astype(float)
        ok = _inside_edges(e, xf, yf)
        idx, e, xf, yf, x, y = idx[ok], e[ok], xf[ok], yf[ok], x[ok], y[ok]
        # barycentric weights: the edge function opposite each vertex over their sum (twice the area)
        f_ab, f_bc, f_ca = (e[:, j] * (yf - e[:, j + 3]) - e[:, j + 1] * (xf - e[:, j + 2]) for j in (0, 4, 8))
        area = f_ab + f_bc + f_ca
        good = np.abs(area) > 1e-12
        inv_z = (f_bc * (1 / z[idx, 0]) + f_ca * (1 / z[idx, 1]) + f_ab * (1 / z[idx, 2]))[good] / area[good]
        np.minimum.at(depth, y[good] * w + x[good], 1.0 / inv_z)
        return depth.reshape(h, w)

    def depth_buffer_reference(self, T_cam_target: np.ndarray, K: np.ndarray, size: tuple[int, int]) -> np.ndarray:
        """``depth_buffer`` one triangle at a time, barycentrics by a 2x2 solve (slow; for tests)."""
        tri, z = self._project(T_cam_target, K, size)
        w, h = size
        depth = np.full((h, w), np.inf)
        for t, zz in zip(tri, z, strict=True):
            M = np.array([t[1] - t[0], t[2] - t[0]]).T
            if abs(np.linalg.det(M)) < 1e-12:
                continue
            x0, y0 = np.clip(np.floor(t.min(axis=0)).astype(int), 0, [w - 1, h - 1])
            x1, y1 = np.clip(np.ceil(t.max(axis=0)).astype(int), 0, [w - 1, h - 1])
            for yy in range(y0, y1 + 1):
                for xx in range(x0, x1 + 1):
                    l1, l2 = np.linalg.solve(M, np.array([xx, yy], float) - t[0])
                    l0 = 1 - l1 - l2
                    if min(l0, l1, l2) >= -1e-9:
                        depth[yy, xx] = min(depth[yy, xx], 1.0 / (l0 / zz[0] + l1 / zz[1] + l2 / zz[2]))
        return depth

    def silhouette_reference(self, T_cam_target: np.ndarray, lit: LitMask) -> np.ndarray:
        """Each triangle's pixels tested one triangle at a time (slow; for tests)."""
        uv, _ = self._project(T_cam_target, lit.K, lit.size)
        mask = np.zeros(lit.mask.shape, bool)
        for tri in uv:
            _fill_one(mask, tri)
        return mask

    def _project(self, T_cam_target: np.ndarray, K: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Triangles (F, 3, 2) in working pixels and their vertices' depths (F, 3), those with a
        vertex behind the camera dropped."""
        v = self.model.vertices_m @ T_cam_target[:3, :3].T + T_cam_target[:3, 3]
        front = v[:, 2] > MIN_DEPTH_M
        F = self.model.faces
        faces = F[front[F[:, 0]] & front[F[:, 1]] & front[F[:, 2]]]
        uv = (v @ K.T)[:, :2] / v[:, 2:3]
        tri = np.take(uv, faces, axis=0)
        w, h = size
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
        keep = (hi[:, 0] >= 0) & (lo[:, 0] < w) & (hi[:, 1] >= 0) & (lo[:, 1] < h)
        return tri[keep], np.take(v[:, 2], faces[keep])

    def coverage(self, T_cam_target: np.ndarray, lit: LitMask) -> float:
        """Fraction of the lit pixels inside the silhouette at ``T_cam_target`` (0 with none lit).

        Unlike IoU it is not lowered by the target's dark parts (solar cells, shadowed faces)."""
        if lit.n_lit == 0:
            return 0.0
        return float(np.count_nonzero(self.silhouette(T_cam_target, lit) & lit.mask) / lit.n_lit)

    def iou(self, T_cam_target: np.ndarray, lit: LitMask) -> float:
        """Intersection over union of the silhouette at ``T_cam_target`` and the lit pixels (0 when both
        are empty)."""
        return self.iou_of(self.silhouette(T_cam_target, lit), lit)

    @staticmethod
    def iou_of(sil: np.ndarray, lit: LitMask) -> float:
        """IoU of a silhouette (bool (h, w), at ``lit``'s resolution) and the lit pixels."""
        union = np.count_nonzero(sil | lit.mask)
        return float(np.count_nonzero(sil & lit.mask) / union) if union else 0.0


SKY_QUANTILES = (0.05, 0.20)  # the background's level is read off the darkest fifth of the image


def background_level(image: np.ndarray) -> tuple[float, float]:
    """(mean, sigma) of the dark background (DN), from the 5th and 20th percentiles of the image as
    two quantiles of a normal distribution: right whenever the sky covers at least a fifth of the
    image. The image's median, used before, is a level of the target itself once the target fills
    half the image (measured: every hypothesis scored an IoU of 0 from 4.9 m in on the mv_* views)."""
    lo, hi = np.percentile(image, [100 * q for q in SKY_QUANTILES])
    z_lo, z_hi = (statistics.NormalDist().inv_cdf(q) for q in SKY_QUANTILES)
    sigma = float(hi - lo) / (z_hi - z_lo)
    return float(hi) - z_hi * sigma, sigma


def _inside(tri: np.ndarray, px: np.ndarray) -> np.ndarray:
    """Pixel centres ``px`` (F, M, 2) inside or on triangles ``tri`` (F, 3, 2), either winding."""
    e = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        d = tri[:, None, b] - tri[:, None, a]
        q = px - tri[:, None, a]
        e.append(d[..., 0] * q[..., 1] - d[..., 1] * q[..., 0])
    e = np.stack(e)
    return np.all(e >= 0, axis=0) | np.all(e <= 0, axis=0)


def _candidate_pixels(tri: np.ndarray, w: int, h: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pixel (x, y) of every triangle's bounding box in the image, with its triangle's index:
    (idx, x, y), each (K,) int64."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    lo = np.clip(np.floor(np.minimum(np.minimum(a, b), c)).astype(np.int64), 0, [w - 1, h - 1])
    hi = np.clip(np.ceil(np.maximum(np.maximum(a, b), c)).astype(np.int64), 0, [w - 1, h - 1])
    bw, bh = hi[:, 0] - lo[:, 0] + 1, hi[:, 1] - lo[:, 1] + 1
    n = bw * bh
    idx = np.repeat(np.arange(len(tri)), n)
    local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    row, col = np.divmod(local, np.take(bw, idx))
    return idx, np.take(lo[:, 0], idx) + col, np.take(lo[:, 1], idx) + row


def _edge_table(tri: np.ndarray) -> np.ndarray:
    """Per triangle (F, 3, 2), for each edge a -> b: (dx, dy, ax, ay), as (F, 12), computed once per
    triangle rather than once per pixel."""
    out = np.empty((len(tri), 12))
    for j, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        out[:, 4 * j] = tri[:, b, 0] - tri[:, a, 0]
        out[:, 4 * j + 1] = tri[:, b, 1] - tri[:, a, 1]
        out[:, 4 * j + 2 : 4 * j + 4] = tri[:, a]
    return out


def _inside_edges(edges: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pixel centre (x[k], y[k]) inside or on the triangle of edge row k of ``_edge_table`` (K, 12),
    either winding: the three edge functions all >= 0 or all <= 0."""
    e0, e1, e2 = (edges[:, j] * (y - edges[:, j + 3]) - edges[:, j + 1] * (x - edges[:, j + 2]) for j in (0, 4, 8))
    return ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))


def _fill_one(mask: np.ndarray, tri: np.ndarray) -> None:
    h, w = mask.shape
    x0, y0 = np.clip(np.floor(tri.min(axis=0)).astype(int), 0, [w - 1, h - 1])
    x1, y1 = np.clip(np.ceil(tri.max(axis=0)).astype(int), 0, [w - 1, h - 1])
    xs, ys = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1))
    px = np.stack([xs.ravel(), ys.ravel()], -1)[None].astype(float)
    ok = _inside(tri[None], px)[0]
    mask[ys.ravel()[ok], xs.ravel()[ok]] = True


def near_visible_surface(
    points_cam_m: np.ndarray, depth: np.ndarray, K: np.ndarray, tol_m: float, reach_px: int = 2
) -> np.ndarray:
    """Per point (N, 3), camera frame: within ``tol_m`` of the model's visible surface at its pixel
    (bool (N,)). ``depth`` (h, w) is the model's visible depth under ``K`` (3, 3) (m, inf where no
    triangle covers the pixel: ``SilhouetteScorer.depth_buffer``); the surface at a pixel is the
    span [nearest, farthest] of the finite depths within ``reach_px`` pixels of it, so that a pose
    a few pixels off keeps the points on its edges. False outside the image or the silhouette
    (dilated by ``reach_px``) and for points behind the camera. ``near_visible_surface_reference``
    is the slow one."""
    h, w = depth.shape
    k = np.ones((2 * reach_px + 1, 2 * reach_px + 1), np.uint8)
    finite = np.isfinite(depth)
    nearest = cv2.erode(np.where(finite, depth, np.inf).astype(np.float32), k, borderValue=np.inf)
    farthest = cv2.dilate(np.where(finite, depth, -np.inf).astype(np.float32), k, borderValue=-np.inf)
    z = points_cam_m[:, 2]
    uv = (points_cam_m @ K.T)[:, :2] / np.where(z > 0, z, np.inf)[:, None]
    u, v = np.rint(uv[:, 0]).astype(np.int64), np.rint(uv[:, 1]).astype(np.int64)
    ok = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    out = np.zeros(len(points_cam_m), bool)
    zo, lo, hi = z[ok], nearest[v[ok], u[ok]], farthest[v[ok], u[ok]]
    out[ok] = np.isfinite(lo) & (zo >= lo - tol_m) & (zo <= hi + tol_m)
    return out


def near_visible_surface_reference(
    points_cam_m: np.ndarray, depth: np.ndarray, K: np.ndarray, tol_m: float, reach_px: int = 2
) -> np.ndarray:
    """``near_visible_surface`` one point at a time over its pixel's window (slow; for tests)."""
    h, w = depth.shape
    out = np.zeros(len(points_cam_m), bool)
    for i, p in enumerate(points_cam_m):
        if p[2] <= 0:
            continue
        q = K @ p
        u, v = int(np.rint(q[0] / p[2])), int(np.rint(q[1] / p[2]))
        if not (0 <= u < w and 0 <= v < h):
            continue
        win = depth[max(0, v - reach_px) : v + reach_px + 1, max(0, u - reach_px) : u + reach_px + 1]
        win = win[np.isfinite(win)].astype(np.float32)
        out[i] = bool(len(win)) and win.min() - tol_m <= p[2] <= win.max() + tol_m
    return out
