"""Two-camera refinement of the visual-target pose: while the right camera still sees the target
(about 1 m and beyond with the rig's baseline), its dots join the left ones in one least-squares
fit, and the baseline's parallax pins the target's tilt that one small planar target leaves weak.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from harness.core import se3
from harness.core.camera import CameraIntrinsics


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
) -> tuple[np.ndarray, float]:
    """T_left_vt minimising the reprojection error in both cameras; returns (T, RMS px)."""

    def residual(x: np.ndarray) -> np.ndarray:
        T = se3.make_T(se3.so3_exp(x[:3]), x[3:]) @ T_left_vt
        rl = left.project(se3.transform_points(T, dots_vt[ids_l])) - uv_l
        rr = right.project(se3.transform_points(T_right_left @ T, dots_vt[ids_r])) - uv_r
        return np.concatenate([rl.ravel(), rr.ravel()])

    sol = least_squares(residual, np.zeros(6), method="lm", xtol=1e-12, ftol=1e-12)
    T = se3.make_T(se3.so3_exp(sol.x[:3]), sol.x[3:]) @ T_left_vt
    return T, float(np.sqrt(np.mean(sol.fun**2)))
