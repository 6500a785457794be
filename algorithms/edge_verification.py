"""Hypothesis verification by edges: the model's creases drawn at a pose against the image's edges.

A near-symmetric target fits its own point cloud and silhouette almost as well turned half round,
which is how medium range came to output poses turned 180 deg. Its creases do not: the bus's
facet and panel edges, the wings' yokes and the fixtures land elsewhere under the half turn.
``EdgeScorer`` samples the model's feature edges (creases sharper than ``min_angle_deg`` and
boundaries) every ``spacing_m``, keeps the samples on an edge with a face towards the camera,
projects them with the left camera and takes the mean distance (px, truncated at ``tau_px``) to
the nearest Canny edge of the image: the chamfer distance (Barrow et al. 1977; as in Shotton et
al.'s oriented chamfer matching, without the orientation term). The score is 1 - chamfer / tau.

Measured on the three CI runs that flipped (medium_approach and full_approach, 640x480, 17-9 m):
chamfer 1.0-2.2 px at the true pose, 2.6-3.6 px at the half-turned pose the pipeline output; 1.3-1.7
px for estimates 1-5 deg off the truth.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from harness.core import se3
from harness.core.camera import CameraIntrinsics
from harness.core.geometry import feature_edges
from harness.core.types import TargetModel


class EdgeScorer:
    """Chamfer distance of the model's visible creases at a pose to an image's edges."""

    def __init__(
        self,
        model: TargetModel,
        intrinsics: CameraIntrinsics,
        spacing_m: float = 0.01,
        min_angle_deg: float = 30.0,
        tau_px: float = 6.0,
    ):
        self.intr, self.tau_px = intrinsics, tau_px
        V, F = np.asarray(model.vertices_m, float), np.asarray(model.faces)
        E = feature_edges(V, F, min_angle_deg)
        self.points, self.normals = _edge_samples(V, F, E, spacing_m)
        self._maps: dict[int, tuple] = {}  # id(image) -> (image, (bit depth, knee), distance map), the last few
        self._grads: dict[int, tuple] = {}  # id(map) -> (map, its gradient), the last few
        self._normal_dots: np.ndarray | None = None  # n . p (M, 2) of every sample's face normals

    def __getstate__(self) -> dict:  # checkpoints carry no image
        return self.__dict__ | {"_maps": {}, "_grads": {}}

    def distance_map(self, image: np.ndarray, bit_depth: int = 12, knee_dn: float = 8.0) -> np.ndarray:
        """Distance (px, float32 (H, W)) from every pixel to the nearest Canny edge of the image,
        on a logarithmic 8-bit view (dim beta cloth and bright foil both keep their edges). The map
        of the last few images is kept: a frame's rival scoring and flip check share it, and the
        next frame's may be made ahead (``algorithms.lookahead``, on another thread)."""
        hit = self._maps.get(id(image))
        if hit is not None and hit[0] is image and hit[1] == (bit_depth, knee_dn):
            return hit[2]
        edges = cv2.Canny(cv2.GaussianBlur(log_view(image, bit_depth, knee_dn), (3, 3), 0), 30, 90)
        dist = cv2.distanceTransform(255 - edges, cv2.DIST_L2, 3)
        _keep(self._maps, id(image), (image, (bit_depth, knee_dn), dist))
        return dist

    def distance_gradient(self, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """d(dist)/du and d(dist)/dv (px / px, float32 (H, W)) of a distance map (central
        differences, Sobel-smoothed); the last few maps' are kept."""
        hit = self._grads.get(id(dist))
        if hit is not None and hit[0] is dist:
            return hit[1]
        g = (cv2.Sobel(dist, cv2.CV_32F, 1, 0, ksize=3) / 8.0, cv2.Sobel(dist, cv2.CV_32F, 0, 1, ksize=3) / 8.0)
        _keep(self._grads, id(dist), (dist, g))
        return g

    def chamfer_px(self, T_cam_target: np.ndarray, dist: np.ndarray) -> float:
        """Mean truncated distance (px) of the visible crease samples at the pose; ``tau_px`` when
        none is in the image."""
        eye = se3.invert(T_cam_target)[:3, 3]  # the camera centre in the target frame
        facing = np.any(np.einsum("nkj,nj->nk", self.normals, eye - self.points) > 0, axis=1)
        p = se3.transform_points(T_cam_target, self.points[facing])  # the facing ones only: about half
        p = p[p[:, 2] > 0.05]
        if not len(p):
            return self.tau_px
        u, v = np.round(self.intr.project(p)).astype(int).T
        h, w = dist.shape
        inside = (u >= 0) & (v >= 0) & (u < w) & (v < h)
        if not inside.any():
            return self.tau_px
        return float(np.mean(np.minimum(dist[v[inside], u[inside]], self.tau_px)))

    def chamfer_shifted_px(self, T_cam_target: np.ndarray, shifts_cam_m: np.ndarray, dist: np.ndarray) -> np.ndarray:
        """``chamfer_px`` (px, (K,)) of the pose translated by each of ``shifts_cam_m`` (K, 3,
        camera frame, metres; the slide's search scores 35 shifts of one pose), all at once.

        A sample faces the camera where ``n . (eye - p) > 0`` for a normal n of its faces. Along
        shifts on one line (``shifts_cam_m`` = o_k d) that is linear in o, so a face facing at
        both ends of the search faces all along it and one facing at neither end nowhere; only
        the rest are tested shift by shift. Equal to ``chamfer_px`` up to rounding."""
        R, t = T_cam_target[:3, :3], T_cam_target[:3, 3]
        ts = t[None] + np.asarray(shifts_cam_m, dtype=float)  # (K, 3)
        eyes = -(ts @ R)  # the camera centres in the target frame, (K, 3)
        facing = self._facing_along(eyes)  # (K, M)
        ever = facing.any(axis=0)
        if not ever.any():
            return np.full(len(ts), self.tau_px)
        p = (np.asarray(self.points, dtype=float)[ever] @ R.T)[None] + ts[:, None]  # (K, M', 3)
        uv = np.round(self.intr.project(p.reshape(-1, 3))).astype(int).reshape(len(ts), -1, 2)
        u, v = uv[..., 0], uv[..., 1]
        h, w = dist.shape
        ok = facing[:, ever] & (p[..., 2] > 0.05) & (u >= 0) & (v >= 0) & (u < w) & (v < h)
        d = np.minimum(dist.ravel().take(np.where(ok, v * w + u, 0)), self.tau_px)
        n = ok.sum(axis=1)
        total = np.where(ok, d, 0.0).sum(axis=1)
        return np.where(n > 0, total / np.maximum(n, 1), self.tau_px)

    def _facing_along(self, eyes: np.ndarray) -> np.ndarray:
        """Whether each sample (M) has a face towards each camera centre of ``eyes`` (K, 3, target
        frame), the centres lying on one line in order."""
        if self._normal_dots is None:
            self._normal_dots = np.einsum("nkj,nj->nk", self.normals, self.points)
        ends = np.stack([self.normals @ e - self._normal_dots > 0 for e in (eyes[0], eyes[-1])])  # (2, M, 2)
        always, never = np.any(ends.all(axis=0), axis=1), ~np.any(ends.any(axis=0), axis=1)
        out = np.broadcast_to(always, (len(eyes), len(always))).copy()
        mixed = np.flatnonzero(~always & ~never)
        if len(mixed):
            nm, dm = self.normals[mixed], self._normal_dots[mixed]
            out[:, mixed] = np.any(np.einsum("mkj,ej->emk", nm, eyes) - dm[None] > 0, axis=2)
        return out

    def score(self, T_cam_target: np.ndarray, dist: np.ndarray) -> float:
        """1 - chamfer / tau, in [0, 1]: 1 when every visible crease lies on an image edge."""
        return 1.0 - self.chamfer_px(T_cam_target, dist) / self.tau_px


CACHED_IMAGES = 3  # distance maps (and gradients) kept: this frame's, the next's, one spare


def log_view_reference(image: np.ndarray, bit_depth: int, knee_dn: float) -> np.ndarray:
    """The logarithmic 8-bit view of a DN image (H, W): 255 log(1 + DN / knee) / log(1 + full /
    knee), clipped to [0, 255] and truncated to uint8, computed pixel by pixel (float64)."""
    full = float((1 << bit_depth) - 1)
    return np.clip(255.0 * np.log1p(image / knee_dn) / np.log1p(full / knee_dn), 0, 255).astype(np.uint8)


@functools.lru_cache(maxsize=8)
def _log_table(bit_depth: int, knee_dn: float) -> np.ndarray:
    """``log_view_reference`` of every uint16 value: the same float64 expression, once per DN."""
    table = log_view_reference(np.arange(1 << 16, dtype=np.float64), bit_depth, knee_dn)
    table.setflags(write=False)
    return table


def log_view(image: np.ndarray, bit_depth: int, knee_dn: float) -> np.ndarray:
    """``log_view_reference`` by table lookup for integer images (1.7 ms against 21 ms on a
    1024x768 frame, the same bytes: tested); other dtypes go the reference's way."""
    if image.dtype not in (np.uint8, np.uint16):
        return log_view_reference(image, bit_depth, knee_dn)
    return np.take(_log_table(bit_depth, float(knee_dn)), image)


def _keep(cache: dict, key: int, value: tuple, size: int = CACHED_IMAGES) -> None:
    """Insert into a small insertion-ordered cache, dropping the oldest beyond ``size`` (each entry
    holds its image, so an id is never reused while its entry lives). Safe beside another thread
    doing the same: ``list(cache)`` and each dict operation run under the GIL whole."""
    cache[key] = value
    for old in list(cache)[:-size]:
        cache.pop(old, None)


def _edge_samples(V: np.ndarray, F: np.ndarray, E: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (M, 3) every ``spacing_m`` along the edges (E, 2), and the normals (M, 2, 3) of the
    one or two faces each edge belongs to (a boundary edge repeats its one face)."""
    tri = V[F]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-15)
    faces_of: dict[tuple[int, int], list[int]] = {}
    for f, (a, b, c) in enumerate(F):
        for e in ((a, b), (b, c), (c, a)):
            faces_of.setdefault((min(e), max(e)), []).append(f)
    pts, nrm = [], []
    for a, b in E:
        fs = faces_of.get((min(a, b), max(a, b)), [])
        if not fs:
            continue
        pair = np.stack([n[fs[0]], n[fs[-1]]])
        k = max(2, int(np.ceil(np.linalg.norm(V[b] - V[a]) / spacing_m)) + 1)
        t = np.linspace(0.0, 1.0, k)[:, None]
        pts.append(V[a] * (1 - t) + V[b] * t)
        nrm.append(np.broadcast_to(pair, (k, 2, 3)))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 2, 3))
    return np.vstack(pts), np.concatenate(nrm)
