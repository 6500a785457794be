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


def point_to_plane_step(src: np.ndarray, dst: np.ndarray, normals: np.ndarray, point_weight: float = 0.0) -> np.ndarray:
    """Small-motion T minimising sum ((T src_i - dst_i) . n_i)^2 + w |T src_i - dst_i|^2.

    One Gauss-Newton step. ``point_weight`` w > 0 adds the point-to-point term, which holds the
    directions a plane leaves free (sliding along a face) through points on creases and rims.
    """
    A = np.empty((len(src), 6))
    cross3(src, normals, A[:, :3])
    A[:, 3:] = normals
    d = dst - src
    b = np.einsum("ij,ij->i", d, normals)
    H = A.T @ A + 1e-9 * np.eye(6)
    g = A.T @ b
    if point_weight > 0:
        # residual q - p ~ omega x p + t = [-[p]x, I] x: accumulate its normal equations in closed form
        n = len(src)
        S = src.sum(axis=0)
        PtP = src.T @ src
        Hrr = np.trace(PtP) * np.eye(3) - PtP  # sum [p]x^T [p]x
        Hrt = se3.skew(S)  # sum [p]x^T, with [p]x^T = -[p]x ... sign folded below
        H[:3, :3] += point_weight * Hrr
        H[:3, 3:] += point_weight * Hrt
        H[3:, :3] += point_weight * Hrt.T
        H[3:, 3:] += point_weight * n * np.eye(3)
        g[:3] += point_weight * cross3(src, d).sum(axis=0)
        g[3:] += point_weight * d.sum(axis=0)
    x = np.linalg.solve(H, g)
    return se3.make_T(se3.so3_exp(x[:3]), x[3:])


def point_to_plane_steps(
    src: np.ndarray, dst: np.ndarray, normals: np.ndarray, mask: np.ndarray, point_weight: float = 0.0
) -> np.ndarray:
    """``point_to_plane_step`` for K problems at once, each on the points its ``mask`` keeps.

    src, dst, normals (K, N, 3); mask (K, N) bool; returns (K, 4, 4). The normal equations of each
    problem are summed over its masked points, so problem k gives what
    ``point_to_plane_step(src[k][mask[k]], dst[k][mask[k]], normals[k][mask[k]])`` gives, up to the
    order of the floating-point sums.
    """
    m = mask.astype(float)
    A = np.empty((*src.shape[:2], 6))  # (K, N, 6)
    cross3(src, normals, A[..., :3])
    A[..., 3:] = normals
    d = dst - src
    b = dot3(d, normals)
    AmT = np.transpose(A * m[..., None], (0, 2, 1))  # (K, 6, N); batched matmul beats einsum here
    H = AmT @ A + 1e-9 * np.eye(6)
    g = (AmT @ b[..., None])[..., 0]
    if point_weight > 0:
        S = (src * m[..., None]).sum(axis=1)
        PtP = np.transpose(src * m[..., None], (0, 2, 1)) @ src
        Hrr = np.trace(PtP, axis1=1, axis2=2)[:, None, None] * np.eye(3) - PtP
        Hrt = np.stack([se3.skew(s) for s in S])
        H[:, :3, :3] += point_weight * Hrr
        H[:, :3, 3:] += point_weight * Hrt
        H[:, 3:, :3] += point_weight * np.transpose(Hrt, (0, 2, 1))
        H[:, 3:, 3:] += point_weight * m.sum(axis=1)[:, None, None] * np.eye(3)
        g[:, :3] += point_weight * (cross3(src, d) * m[..., None]).sum(axis=1)
        g[:, 3:] += point_weight * (d * m[..., None]).sum(axis=1)
    x = np.linalg.solve(H, g[..., None])[..., 0]
    T = np.zeros((len(x), 4, 4))
    T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = _so3_exp_many(x[:, :3]), x[:, 3:], 1.0
    return T


def _so3_exp_many(w: np.ndarray) -> np.ndarray:
    """``se3.so3_exp`` of each rotation vector (K, 3): (K, 3, 3), Rodrigues' formula (its series
    below 1e-8 rad, as there)."""
    theta = np.linalg.norm(w, axis=1)
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    small = theta < 1e-8
    t = np.where(small, 1.0, theta)
    a = np.where(small, 1.0, np.sin(t) / t)
    b = np.where(small, 0.5, (1 - np.cos(t)) / t**2)
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)


def kabsch_many(src: np.ndarray, dst: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``kabsch`` for K problems (K, N, 3), each on its masked points (K, N); returns (K, 4, 4)."""
    return np.stack([kabsch(s[m], d[m]) for s, d, m in zip(src, dst, mask, strict=True)])
