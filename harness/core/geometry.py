"""Exact geometric queries on triangle soups (numpy, vectorised)."""

from __future__ import annotations

import numpy as np


def ray_hits_triangles(origin: np.ndarray, direction: np.ndarray, triangles: np.ndarray, t_max: float) -> bool:
    """True if the ray ``origin + t * direction`` with 0 < t < t_max hits any triangle."""
    return ray_hit_count(origin, direction, triangles, t_max) > 0


def ray_hit_count(origin: np.ndarray, direction: np.ndarray, triangles: np.ndarray, t_max: float = np.inf) -> int:
    """Number of triangles the ray ``origin + t * direction``, 0 < t < t_max, crosses.

    Moller-Trumbore, double sided. ``triangles`` is (F, 3, 3); ``direction`` need not be unit
    (t is then in units of its length).
    """
    v0, v1, v2 = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-14
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - v0
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9) & (t < t_max)
    return int(np.count_nonzero(hit))


def segments_hit_triangles(starts: np.ndarray, ends: np.ndarray, triangles: np.ndarray, chunk: int = 16) -> np.ndarray:
    """Whether each segment ``starts[k] -> ends[k]`` ((S, 3) each, ends excluded) crosses any
    triangle of the soup (F, 3, 3): ``ray_hits_triangles(a, b - a, triangles, 1.0)`` for all S
    segments at once (Moller-Trumbore, double sided; the same arithmetic, broadcast)."""
    v0 = triangles[:, 0]
    e1, e2 = triangles[:, 1] - v0, triangles[:, 2] - v0
    out = np.zeros(len(starts), bool)
    for i in range(0, len(starts), chunk):
        o = np.asarray(starts[i : i + chunk], float)[:, None, :]  # (s, 1, 3)
        d = np.asarray(ends[i : i + chunk], float)[:, None, :] - o
        p = np.cross(d, e2)  # (s, F, 3)
        det = np.einsum("fj,sfj->sf", e1, p)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        sv = o - v0
        u = np.einsum("sfj,sfj->sf", sv, p) * inv
        q = np.cross(sv, e1)
        v = np.einsum("sfj,sfj->sf", q, d) * inv
        t = np.einsum("fj,sfj->sf", e2, q) * inv
        out[i : i + chunk] = np.any(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9) & (t < 1.0), axis=1)
    return out


def closest_points_on_triangles(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Closest point on each triangle for each point; shapes (N, 3) and (N, 3, 3) -> (N, 3).

    Pairs ``points[i]`` with ``triangles[i]`` (broadcast first). Region tests of Ericson,
    "Real-Time Collision Detection", section 5.1.5.
    """
    p = np.asarray(points, dtype=float)
    a, b, c = triangles[..., 0, :], triangles[..., 1, :], triangles[..., 2, :]
    p, a, b, c = np.broadcast_arrays(p, a, b, c)
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("...i,...i", ab, ap)
    d2 = np.einsum("...i,...i", ac, ap)
    bp = p - b
    d3 = np.einsum("...i,...i", ab, bp)
    d4 = np.einsum("...i,...i", ac, bp)
    cp = p - c
    d5 = np.einsum("...i,...i", ab, cp)
    d6 = np.einsum("...i,...i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v_in = vb / denom
        w_in = vc / denom
        out = a + ab * v_in[..., None] + ac * w_in[..., None]  # inside the face
        # edges
        v_ab = d1 / (d1 - d3)
        w_ac = d2 / (d2 - d6)
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    on_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    out = np.where(on_bc[..., None], b + (c - b) * w_bc[..., None], out)
    on_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    out = np.where(on_ac[..., None], a + ac * w_ac[..., None], out)
    on_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    out = np.where(on_ab[..., None], a + ab * v_ab[..., None], out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[..., None], c, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[..., None], b, out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[..., None], a, out)
    return out


def distance_to_mesh(points: np.ndarray, triangles: np.ndarray, chunk: int = 64) -> np.ndarray:
    """Exact Euclidean distance (N,) from each point to a triangle soup (F, 3, 3); O(N F)."""
    points = np.asarray(points, dtype=float)
    out = np.empty(len(points))
    for i in range(0, len(points), chunk):
        p = points[i : i + chunk, None, :]
        q = closest_points_on_triangles(p, triangles[None, :, :, :])
        out[i : i + chunk] = np.sqrt(np.min(np.sum((q - p) ** 2, axis=-1), axis=1))
    return out


def sample_triangles(triangles: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniform over the area of a triangle soup (F, 3, 3): points (n, 3), face (n,)."""
    cr = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    area = 0.5 * np.linalg.norm(cr, axis=1)
    face = rng.choice(len(triangles), size=n, p=area / area.sum())
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    t = triangles[face]
    return t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0]), face


def feature_edges(vertices: np.ndarray, faces: np.ndarray, min_angle_deg: float = 20.0) -> np.ndarray:
    """Mesh edges (E, 2) on a boundary or a crease sharper than ``min_angle_deg`` (for wireframes)."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-15)
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    f = np.tile(np.arange(len(faces)), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, f = e[order], f[order]
    same = np.all(e[1:] == e[:-1], axis=1)
    keep = np.ones(len(e), bool)
    pair = np.flatnonzero(same)
    cos = np.einsum("ij,ij->i", n[f[pair]], n[f[pair + 1]])
    keep[pair + 1] = False  # one row per shared edge
    keep[pair[cos > np.cos(np.radians(min_angle_deg))]] = False  # a smooth or coplanar edge
    return e[keep]
