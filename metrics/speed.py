"""Pose scores of the ESA/Stanford pose-estimation challenges and of BOP.

Poses are ``T_cam_target`` (4, 4), metres; stacks (N, 4, 4). Model points (M, 3) in the target frame.
"""

from __future__ import annotations

import numpy as np

from metrics.pose import rotation_error_deg, translation_error_m


def speed_score_2019(T_est: np.ndarray, T_true: np.ndarray) -> np.ndarray:
    """SPEED (Kelvins SPEC2019): e_q + |t_est - t| / |t| per frame (N,), e_q in radians.

    Sharma & D'Amico, "Pose estimation for non-cooperative spacecraft rendezvous using neural
    networks", 2019; Kisantal et al., "Satellite pose estimation challenge", IEEE TAES 2020.
    """
    e_q = np.radians(rotation_error_deg(T_est, T_true))
    return e_q + translation_error_m(T_est, T_true) / np.linalg.norm(np.asarray(T_true)[..., :3, 3], axis=-1)


def speed_score_2021(
    T_est: np.ndarray, T_true: np.ndarray, t_precision: float = 2.173e-3, q_precision_deg: float = 0.169
) -> np.ndarray:
    """SPEC2021 score per frame (N,): each term set to 0 below its precision.

    e_t = |t_est - t| / |t| (0 if < ``t_precision``), e_q in radians (0 if below ``q_precision_deg``);
    score = e_t + e_q. The clamps are the calibration precision of the SPEED+ lab images
    (Park et al., "Satellite pose estimation competition 2021", Acta Astronautica 2023).
    """
    e_t = translation_error_m(T_est, T_true) / np.linalg.norm(np.asarray(T_true)[..., :3, 3], axis=-1)
    e_q_deg = rotation_error_deg(T_est, T_true)
    e_t = np.where(e_t < t_precision, 0.0, e_t)
    e_q = np.where(e_q_deg < q_precision_deg, 0.0, np.radians(e_q_deg))
    return e_t + e_q


def add(T_est: np.ndarray, T_true: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """ADD (Hinterstoisser et al. 2012, BOP): mean |T_est p - T_true p| over model points, (N,) m."""
    pe = _apply(T_est, points_m)
    pt = _apply(T_true, points_m)
    return np.linalg.norm(pe - pt, axis=-1).mean(axis=-1)


def mssd(
    T_est: np.ndarray, T_true: np.ndarray, points_m: np.ndarray, symmetries: np.ndarray | None = None
) -> np.ndarray:
    """MSSD (BOP Challenge 2019, Hodan et al. 2020): the largest |T_est p - T_true S p| over the
    model points, minimised over the symmetries S (identity only without ``symmetries``), (N,) m."""
    syms = np.eye(4)[None] if symmetries is None else np.asarray(symmetries)
    pe = _apply(T_est, points_m)
    return np.min(
        [np.linalg.norm(pe - _apply(np.asarray(T_true) @ S, points_m), axis=-1).max(axis=-1) for S in syms], axis=0
    )


def adi(
    T_est: np.ndarray, T_true: np.ndarray, points_m: np.ndarray, symmetries: np.ndarray | None = None
) -> np.ndarray:
    """ADI / ADD-S: mean distance from each truth-posed point to the nearest estimate-posed point,
    (N,) m (Hinterstoisser et al. 2012). With ``symmetries`` (S, 4, 4), the minimum ADD over
    ``T_est @ S`` instead (BOP's treatment of discrete symmetries)."""
    if symmetries is not None:
        return np.min([add(np.asarray(T_est) @ S, T_true, points_m) for S in symmetries], axis=0)
    from scipy.spatial import cKDTree

    # a rigid motion keeps distances: the nearest of T_est q to T_true p is the nearest model point q
    # to T_est^-1 T_true p, so one tree over the model serves every frame
    tree = cKDTree(np.asarray(points_m, float))
    T_est = np.atleast_3d(T_est).reshape(-1, 4, 4)
    T_true = np.asarray(T_true).reshape(-1, 4, 4)
    out = np.full(len(T_est), np.nan)
    ok = np.all(np.isfinite(T_est), axis=(1, 2))
    if ok.any():  # every frame's points in one query (one pool of query threads, not one per frame)
        p = _apply(np.linalg.inv(T_est[ok]) @ T_true[ok], points_m)  # (K, N, 3)
        d, _ = tree.query(p.reshape(-1, 3), workers=-1)
        out[ok] = d.reshape(p.shape[:2]).mean(axis=1)
    return out


def reprojection_error_px(uv_est: np.ndarray, uv_true: np.ndarray) -> np.ndarray:
    """Mean distance (N,) px between projected visual-target dots under the estimate and the truth;
    inputs (N, K, 2)."""
    return np.linalg.norm(np.asarray(uv_est) - np.asarray(uv_true), axis=-1).mean(axis=-1)


def _apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.asarray(T)
    # R p + t for every pose: (..., K, 3); matmul, not einsum: 0.96 -> 0.11 s in a profiled
    # score_run of make demo's run
    return np.matmul(np.asarray(p, float), np.swapaxes(T[..., :3, :3], -1, -2)) + T[..., None, :3, 3]
