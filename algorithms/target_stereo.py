"""Two-camera refinement of the visual-target pose: while the right camera still sees the target
(about 1 m and beyond with the rig's baseline), its dots join the left ones in one least-squares
fit, and the baseline's parallax pins the target's tilt that one small planar target leaves weak.
"""

from __future__ import annotations

import numpy as np

from harness.core import se3
from harness.core.camera import CameraIntrinsics


def _residual_jacobian(T_left_vt, pts_vt, uv, intr: CameraIntrinsics, T_cam_left):
    """Reprojection residuals (2M,) and their Jacobian (2M, 6) w.r.t. a left-multiplied twist
    (rotation, translation) of T_left_vt, for a camera at T_cam_left."""
    p_left = se3.transform_points(T_left_vt, pts_vt)
    p = se3.transform_points(T_cam_left, p_left)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    r = np.column_stack([intr.fx_px * x / z + intr.cx_px, intr.fy_px * y / z + intr.cy_px]) - uv
    J_proj = np.zeros((len(p), 2, 3))
    J_proj[:, 0, 0], J_proj[:, 0, 2] = intr.fx_px / z, -intr.fx_px * x / z**2
    J_proj[:, 1, 1], J_proj[:, 1, 2] = intr.fy_px / z, -intr.fy_px * y / z**2
    J_twist = np.zeros((len(p), 3, 6))  # d p_left / d(omega, v) = [-[p_left]x, I]
    J_twist[:, :, 3:] = np.eye(3)
    px, py, pz = p_left[:, 0], p_left[:, 1], p_left[:, 2]
    J_twist[:, 0, 1], J_twist[:, 0, 2] = pz, -py
    J_twist[:, 1, 0], J_twist[:, 1, 2] = -pz, px
    J_twist[:, 2, 0], J_twist[:, 2, 1] = py, -px
    J = J_proj @ (T_cam_left[:3, :3] @ J_twist)
    return r.ravel(), J.reshape(-1, 6)


def joint_refine(
    T_left_vt: np.ndarray,
    dots_vt: np.ndarray,
    ids_l: np.ndarray,
    uv_l: np.ndarray,
    ids_r: np.ndarray,
    uv_r: np.ndarray,
    left: CameraIntrinsics,
    right: CameraIntrinsics,
    T_right_left: np.ndarray,
    iterations: int = 6,
) -> tuple[np.ndarray, float]:
    """T_left_vt minimising the reprojection error in both cameras (Gauss-Newton); (T, RMS px)."""
    T = T_left_vt.copy()
    for _ in range(iterations):
        rl, Jl = _residual_jacobian(T, dots_vt[ids_l], uv_l, left, np.eye(4))
        rr, Jr = _residual_jacobian(T, dots_vt[ids_r], uv_r, right, T_right_left)
        r, J = np.concatenate([rl, rr]), np.vstack([Jl, Jr])
        dx = np.linalg.solve(J.T @ J + 1e-9 * np.eye(6), -J.T @ r)
        T = se3.make_T(se3.so3_exp(dx[:3]), dx[3:]) @ T
        if np.linalg.norm(dx) < 1e-10:
            break
    rl, _ = _residual_jacobian(T, dots_vt[ids_l], uv_l, left, np.eye(4))
    rr, _ = _residual_jacobian(T, dots_vt[ids_r], uv_r, right, T_right_left)
    r = np.concatenate([rl, rr])
    return T, float(np.sqrt(np.mean(r**2)))
