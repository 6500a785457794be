"""Rigid registration of corresponding point sets (closed form and linearised).

``kabsch`` is the closed-form least-squares rotation and translation (Arun, Huang & Blostein 1987;
Umeyama 1991 without scale). ``point_to_plane_step`` solves the linearised point-to-plane problem
(Chen & Medioni 1992) for a small motion.
"""

from __future__ import annotations

import numpy as np

from harness.core import se3
from harness.core.estimates import PoseResult, SparseCloud, Status
from harness.core.vec3 import cross3, dot3

MIN_POINTS = 10
_EYE3, _EYE6 = np.eye(3), np.eye(6)  # read-only constants of the normal equations
_EYE3.flags.writeable = _EYE6.flags.writeable = False


def cloud_points(cloud) -> np.ndarray:
    """(N, 3) camera-frame points of a ``SparseCloud`` or an array."""
    return cloud.points_cam_m if isinstance(cloud, SparseCloud) else np.asarray(cloud, dtype=float)


def too_few(points: np.ndarray, stage_ms: dict) -> PoseResult | None:
    """The "no estimate" result for fewer than ``MIN_POINTS`` points, else None."""
    if len(points) >= MIN_POINTS:
        return None
    return PoseResult(
        status=Status.NO_ESTIMATE, reason=f"only {len(points)} points (need {MIN_POINTS})", stage_ms=stage_ms
    )


def kabsch(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """T (4, 4) minimising sum w_i |T src_i - dst_i|^2; src, dst (N, 3) with N >= 3."""
    w = np.ones(len(src)) if weights is None else weights
    w = w / w.sum()
    mu_s, mu_d = w @ src, w @ dst
    H = (src - mu_s).T @ ((dst - mu_d) * w[:, None])
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return se3.make_T(R, mu_d - R @ mu_s)


def kabsch_triples(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """``kabsch`` (unweighted) for K problems at once: src, dst (K, M, 3), M >= 3; returns (K, 4, 4)."""
    mu_s, mu_d = src.mean(axis=1), dst.mean(axis=1)
    H = np.einsum("kmi,kmj->kij", src - mu_s[:, None], dst - mu_d[:, None])
    U, _, Vt = np.linalg.svd(H)
    V, Ut = np.swapaxes(Vt, 1, 2), np.swapaxes(U, 1, 2)
    D = np.tile(np.eye(3), (len(src), 1, 1))
    D[:, 2, 2] = np.sign(np.linalg.det(V @ Ut))
    R = V @ D @ Ut
    T = np.tile(np.eye(4), (len(src), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = mu_d - np.einsum("kij,kj->ki", R, mu_s)
    return T


def point_to_plane_step(src: np.ndarray, dst: np.ndarray, normals: np.ndarray, point_weight: float = 0.0) -> np.ndarray:
    """Small-motion T minimising sum ((T src_i - dst_i) . n_i)^2 + w |T src_i - dst_i|^2.

    One Gauss-Newton step. ``point_weight`` w > 0 adds the point-to-point term, which holds the
    directions a plane leaves free (sliding along a face) through points on creases and rims.
    Every sum the normal equations need comes out of one Gram matrix (``_gram_columns``);
    ``point_to_plane_step_reference`` stacks the Jacobian row by row instead.
    """
    X = _gram_columns(src, dst, normals, point_weight > 0)
    H, g = _normal_equations(X.T @ X, point_weight)
    x = np.linalg.solve(H, g)
    return se3.make_T(se3.so3_exp(x[:3]), x[3:])


def point_to_plane_step_reference(
    src: np.ndarray, dst: np.ndarray, normals: np.ndarray, point_weight: float = 0.0
) -> np.ndarray:
    """``point_to_plane_step`` written out: the linearised residuals of every point stacked (one
    point-to-plane row, and with w > 0 three point-to-point rows scaled by sqrt(w)) and solved by
    least squares. Slow; the tests hold the fast one to it."""
    rows, rhs = [], []
    for p, q, n in zip(src, dst, normals, strict=True):
        rows.append(np.r_[np.cross(p, n), n])  # (omega x p + t) . n = (p x n) . omega + n . t
        rhs.append((q - p) @ n)
        if point_weight > 0:  # omega x p + t = -[p]x omega + t
            rows.extend(np.sqrt(point_weight) * np.hstack([-se3.skew(p), np.eye(3)]))
            rhs.extend(np.sqrt(point_weight) * (q - p))
    x = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
    return se3.make_T(se3.so3_exp(x[:3]), x[3:])


# columns of _gram_columns: p x n, n, (q - p) . n, p, 1, p x (q - p), q - p
_PXN, _N, _B, _P, _ONE, _PXD, _D = slice(0, 3), slice(3, 6), 6, slice(7, 10), 10, slice(11, 14), slice(14, 17)


def _gram_columns(src: np.ndarray, dst: np.ndarray, normals: np.ndarray, point_terms: bool) -> np.ndarray:
    """(..., N, 17), or (..., N, 7) without ``point_terms``: per point the columns whose Gram matrix
    X^T X holds every sum of the normal equations: the point-to-plane Jacobian row and residual,
    and for the point-to-point term the point, a one, p x d and d (d = dst - src)."""
    # one problem (N, 17): column-major, so that each column below is written contiguously (0.6x
    # the time at 1800 points; X^T X the same to the bit, one BLAS thread, 200 seeded problems)
    X = np.empty((*src.shape[:-1], 17 if point_terms else 7), order="F" if src.ndim == 2 else "C")
    d = dst - src
    cross3(src, normals, X[..., _PXN])
    X[..., _N] = normals
    X[..., _B] = dot3(d, normals)
    if point_terms:
        X[..., _P] = src
        X[..., _ONE] = 1.0
        cross3(src, d, X[..., _PXD])
        X[..., _D] = d
    return X


def _normal_equations(M: np.ndarray, point_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """H (..., 6, 6) and g (..., 6) of the step from the Gram matrices M (..., 17, 17; 7, 7 without
    the point-to-point term)."""
    H = M[..., :6, :6] + 1e-9 * _EYE6
    g = M[..., :6, _B].copy()
    if point_weight > 0:
        # residual q - p ~ omega x p + t = [-[p]x, I] x: its normal equations from the sums
        PtP = M[..., _P, _P]  # sum p p^T
        S = M[..., _ONE, _P]  # sum p
        n = M[..., _ONE, _ONE]
        Hrt = _skew_many(S)  # sum (-[p]x)^T = sum [p]x = [S]x
        H[..., :3, :3] += point_weight * (np.trace(PtP, axis1=-2, axis2=-1)[..., None, None] * _EYE3 - PtP)
        H[..., :3, 3:] += point_weight * Hrt
        H[..., 3:, :3] += point_weight * np.swapaxes(Hrt, -1, -2)
        H[..., 3:, 3:] += point_weight * n[..., None, None] * _EYE3
        g[..., :3] += point_weight * M[..., _ONE, _PXD]  # sum p x d
        g[..., 3:] += point_weight * M[..., _ONE, _D]  # sum d
    return H, g


def _skew_many(v: np.ndarray) -> np.ndarray:
    """``se3.skew`` of each vector (..., 3): (..., 3, 3)."""
    K = np.zeros((*v.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return K


def point_to_plane_steps(
    src: np.ndarray, dst: np.ndarray, normals: np.ndarray, mask: np.ndarray, point_weight: float = 0.0
) -> np.ndarray:
    """``point_to_plane_step`` for K problems at once, each on the points its ``mask`` keeps.

    src, dst, normals (K, N, 3); mask (K, N) bool; returns (K, 4, 4). The Gram matrix of each
    problem is summed over its masked points, so problem k gives what
    ``point_to_plane_step(src[k][mask[k]], dst[k][mask[k]], normals[k][mask[k]])`` gives, up to the
    order of the floating-point sums.
    """
    X = _gram_columns(src, dst, normals, point_weight > 0)  # (K, N, 17 or 7)
    M = np.swapaxes(X * mask[..., None], 1, 2) @ X  # batched matmul beats einsum here
    H, g = _normal_equations(M, point_weight)
    x = np.linalg.solve(H, g[..., None])[..., 0]
    T = np.zeros((len(x), 4, 4))
    T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = _so3_exp_many(x[:, :3]), x[:, 3:], 1.0
    return T


def _so3_exp_many(w: np.ndarray) -> np.ndarray:
    """``se3.so3_exp`` of each rotation vector (K, 3): (K, 3, 3), Rodrigues' formula (its series
    below 1e-8 rad, as there)."""
    theta = np.linalg.norm(w, axis=1)
    K = _skew_many(w)
    small = theta < 1e-8
    t = np.where(small, 1.0, theta)
    a = np.where(small, 1.0, np.sin(t) / t)
    b = np.where(small, 0.5, (1 - np.cos(t)) / t**2)
    return _EYE3 + a[:, None, None] * K + b[:, None, None] * (K @ K)


def kabsch_many(src: np.ndarray, dst: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``kabsch`` for K problems (K, N, 3), each on its masked points (K, N); returns (K, 4, 4)."""
    return np.stack([kabsch(s[m], d[m]) for s, d, m in zip(src, dst, mask, strict=True)])
