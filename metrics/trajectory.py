"""Trajectory errors (evo's definitions): absolute and relative pose error.

Poses are ``T_cam_target`` (N, 4, 4). APE compares each estimate with the truth in the camera frame;
no alignment by default (the estimate is already in the target frame: aligning would hide a bias).
``align="se3"`` (Umeyama, no scale) is available and labelled. Sources: Grupp, evo (2017);
Sturm et al., TUM RGB-D benchmark (2012) for RPE.
"""

from __future__ import annotations

import numpy as np

from harness.core import se3


def ape_translation_m(T_est: np.ndarray, T_true: np.ndarray, align: str = "none") -> np.ndarray:
    """|t(T_true^-1 T_est)| per frame (N,), metres (evo ``ape`` with ``translation_part``)."""
    T_est = _aligned(T_est, T_true, align)
    E = np.linalg.inv(T_true) @ T_est
    return np.linalg.norm(E[:, :3, 3], axis=1)


def ape_rotation_deg(T_est: np.ndarray, T_true: np.ndarray, align: str = "none") -> np.ndarray:
    """Angle of R(T_true^-1 T_est) per frame (N,), degrees (evo ``ape`` with ``rotation_angle_deg``)."""
    T_est = _aligned(T_est, T_true, align)
    E = np.linalg.inv(T_true) @ T_est
    return np.array([se3.rotation_angle_deg(R) for R in E[:, :3, :3]])


def rpe_translation_m(T_est: np.ndarray, T_true: np.ndarray, delta: int = 1) -> np.ndarray:
    """|t((Q_i^-1 Q_j)^-1 (P_i^-1 P_j))| for j = i + delta, (N - delta,) metres (evo ``rpe``)."""
    E = _rpe(T_est, T_true, delta)
    return np.linalg.norm(E[:, :3, 3], axis=1)


def rpe_rotation_deg(T_est: np.ndarray, T_true: np.ndarray, delta: int = 1) -> np.ndarray:
    E = _rpe(T_est, T_true, delta)
    return np.array([se3.rotation_angle_deg(R) for R in E[:, :3, :3]])


def rmse(x: np.ndarray) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")


def _rpe(T_est, T_true, delta):
    P, Q = np.asarray(T_est), np.asarray(T_true)
    dP = np.linalg.inv(P[:-delta]) @ P[delta:]
    dQ = np.linalg.inv(Q[:-delta]) @ Q[delta:]
    return np.linalg.inv(dQ) @ dP


def _aligned(T_est, T_true, align):
    if align == "none":
        return np.asarray(T_est)
    if align != "se3":
        raise ValueError(f"align must be 'none' or 'se3' (got '{align}')")
    from harness.core.se3 import make_T

    A, B = np.asarray(T_est)[:, :3, 3], np.asarray(T_true)[:, :3, 3]
    mu_a, mu_b = A.mean(0), B.mean(0)
    U, _, Vt = np.linalg.svd((B - mu_b).T @ (A - mu_a))
    D = np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    return make_T(R, mu_b - R @ mu_a) @ np.asarray(T_est)
