"""Compiled closest-point kernels for the tracking loop's exact pass (numba, one point per loop turn).

``ClosestPointGrid.exact_fast`` and ``.on_faces`` call these; their numpy forms
(``exact_fast_numpy``, ``on_faces_numpy``, built on ``exact`` and ``harness.core.geometry``) are
the references the tests hold them to. At 1000 points numpy's cost is its per-call overhead, most
calls on the few hundred points in cells near several faces (measured on a radarsat track: 293 of
1000 points; ``exact_fast_numpy`` 0.85 ms of a 3.5 ms track, ``on_faces_numpy`` 0.23 ms a pass;
compiled 0.09 and 0.01 ms): ``benchmarks/tracking.py`` measures what this buys, both in one run.

The logic is the numpy path's, point by point: a cell with one candidate face projects onto that
face; a projection that falls outside it, or a cell near several faces, takes the candidate search
(plane projections first; the full point-triangle test of Ericson, "Real-Time Collision Detection",
5.1.5, when a projection outside its triangle could be closer than the best one inside).
"""

from __future__ import annotations

import numpy as np
from numba import njit

EDGE_EPS = 1e-12  # a projection this far outside an edge still counts as inside (as in numpy's test)


@njit(cache=True, inline="always")
def _closest_on_triangle(px, py, pz, t):
    """Closest point on triangle ``t`` (3, 3) to (px, py, pz): Ericson's region tests, in the
    priority order of ``harness.core.geometry.closest_points_on_triangles``."""
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    bpx, bpy, bpz = px - t[1, 0], py - t[1, 1], pz - t[1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return t[1, 0], t[1, 1], t[1, 2]
    cpx, cpy, cpz = px - t[2, 0], py - t[2, 1], pz - t[2, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return t[2, 0], t[2, 1], t[2, 2]
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        bx, by, bz = t[1, 0], t[1, 1], t[1, 2]
        return bx + w * (t[2, 0] - bx), by + w * (t[2, 1] - by), bz + w * (t[2, 2] - bz)
    denom = va + vb + vc
    v, w = vb / denom, vc / denom
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w


@njit(cache=True, inline="always")
def _project(px, py, pz, f, normal, v0, edge_n, edge_off):
    """Projection of the point onto face ``f``'s plane: (qx, qy, qz, signed distance, inside)."""
    rx, ry, rz = px - v0[f, 0], py - v0[f, 1], pz - v0[f, 2]
    pd = rx * normal[f, 0] + ry * normal[f, 1] + rz * normal[f, 2]
    qx, qy, qz = px - pd * normal[f, 0], py - pd * normal[f, 1], pz - pd * normal[f, 2]
    sx, sy, sz = qx - v0[f, 0], qy - v0[f, 1], qz - v0[f, 2]
    inside = True
    for j in range(3):
        e = edge_n[f, j, 0] * sx + edge_n[f, j, 1] * sy + edge_n[f, j, 2] * sz - edge_off[f, j]
        if not e >= -EDGE_EPS:  # a NaN edge offset (never set) counts as outside, as in numpy
            inside = False
    return qx, qy, qz, pd, inside


@njit(cache=True)
def _search(px, py, pz, cand, normal, v0, edge_n, edge_off, tri):
    """The candidate search of ``ClosestPointGrid.exact`` for one point: (qx, qy, qz, face)."""
    best, kb = np.inf, 0
    bqx = bqy = bqz = np.nan  # what a NaN point gets (no projection is inside, none is closer)
    for k in range(len(cand)):
        qx, qy, qz, pd, ins = _project(px, py, pz, cand[k], normal, v0, edge_n, edge_off)
        if ins and abs(pd) < best:
            best, kb, bqx, bqy, bqz = abs(pd), k, qx, qy, qz
    hard = False
    for k in range(len(cand)):  # a projection outside its triangle that could be closer
        _, _, _, pd, ins = _project(px, py, pz, cand[k], normal, v0, edge_n, edge_off)
        if not ins and abs(pd) < best:
            hard = True
    if not hard:
        return bqx, bqy, bqz, cand[kb]
    best = np.inf
    for k in range(len(cand)):
        qx, qy, qz = _closest_on_triangle(px, py, pz, tri[cand[k]])
        d = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
        if d < best:
            best, kb, bqx, bqy, bqz = d, k, qx, qy, qz
    return bqx, bqy, bqz, cand[kb]


@njit(cache=True)
def exact_fast_kernel(
    p, cell, face_of_cell, one_face_cell, seed_of_cell, faces_of_seed, normal, v0, edge_n, edge_off, tri
):
    """Exact closest points (N, 3), their normals (N, 3) and faces (N,) of points ``p`` (N, 3) in
    flat padded cells ``cell`` (N,): ``ClosestPointGrid.exact_fast_numpy`` point by point."""
    n = len(p)
    q = np.empty((n, 3))
    nrm = np.empty((n, 3))
    faces = np.empty(n, np.int64)
    for i in range(n):
        c = cell[i]
        px, py, pz = p[i, 0], p[i, 1], p[i, 2]
        f = face_of_cell[c]
        qx, qy, qz, _, ins = _project(px, py, pz, f, normal, v0, edge_n, edge_off)
        if not (ins and one_face_cell[c]):
            qx, qy, qz, f = _search(px, py, pz, faces_of_seed[seed_of_cell[c]], normal, v0, edge_n, edge_off, tri)
        q[i, 0], q[i, 1], q[i, 2] = qx, qy, qz
        nrm[i, 0], nrm[i, 1], nrm[i, 2] = normal[f, 0], normal[f, 1], normal[f, 2]
        faces[i] = f
    return q, nrm, faces


@njit(cache=True)
def on_faces_kernel(p, faces, normal, v0, edge_n, edge_off, tri):
    """Exact closest points (N, 3) of ``p`` (N, 3) on ``faces`` (N,), and the faces' normals:
    ``ClosestPointGrid.on_faces_numpy`` point by point."""
    n = len(p)
    q = np.empty((n, 3))
    nrm = np.empty((n, 3))
    for i in range(n):
        f = faces[i]
        px, py, pz = p[i, 0], p[i, 1], p[i, 2]
        qx, qy, qz, _, ins = _project(px, py, pz, f, normal, v0, edge_n, edge_off)
        if not ins:
            qx, qy, qz = _closest_on_triangle(px, py, pz, tri[f])
        q[i, 0], q[i, 1], q[i, 2] = qx, qy, qz
        nrm[i, 0], nrm[i, 1], nrm[i, 2] = normal[f, 0], normal[f, 1], normal[f, 2]
    return q, nrm
