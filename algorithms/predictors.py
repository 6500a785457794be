"""Pose predictors: a constant-velocity model (linear and angular) seeds each tracking frame.

Velocities are in the camera frame: the target origin moves at ``v_mps`` and the target rotates at
``omega`` (axis-angle rate, rad/s) so that ``R(t + dt) = exp(omega dt) R(t)``.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from algorithms.base import PREDICTORS, ComponentConfig
from harness.core import se3


class ConstantVelocityConfig(ComponentConfig):
    max_gap_s: float = Field(10.0, gt=0, description="beyond this gap the velocity is forgotten")
    smoothing: float = Field(0.5, ge=0, lt=1, description="weight of the previous velocity (0: last step only)")


@PREDICTORS.register("constant_velocity")
class ConstantVelocityPredictor:
    Config = ConstantVelocityConfig

    def __init__(self, config: ConstantVelocityConfig | None = None):
        self.cfg = config or ConstantVelocityConfig()
        self.reset()

    def reset(self) -> None:
        self.t_s: float | None = None
        self.T: np.ndarray | None = None
        self.v_mps = np.zeros(3)
        self.omega_rps = np.zeros(3)
        self.n_updates = 0

    def update(self, t_s: float, T_cam_target: np.ndarray) -> None:
        if self.T is not None and self.t_s is not None and 0 < t_s - self.t_s <= self.cfg.max_gap_s:
            dt = t_s - self.t_s
            v = (T_cam_target[:3, 3] - self.T[:3, 3]) / dt
            w = se3.so3_log(T_cam_target[:3, :3] @ self.T[:3, :3].T) / dt
            a = self.cfg.smoothing if self.n_updates >= 2 else 0.0
            self.v_mps = a * self.v_mps + (1 - a) * v
            self.omega_rps = a * self.omega_rps + (1 - a) * w
        elif self.T is not None:
            self.v_mps, self.omega_rps = np.zeros(3), np.zeros(3)
        self.t_s, self.T = t_s, T_cam_target.copy()
        self.n_updates += 1

    def shift(self, dT_cam: np.ndarray) -> None:
        """Move the last pose by a camera-frame correction ``dT_cam`` (T' = dT T), velocity kept: a
        track moved into another basin mid-course is the same motion, not a jump to learn from."""
        if self.T is not None:
            self.T = dT_cam @ self.T

    def rebase(self, T_cam_target: np.ndarray) -> None:
        """The last pose replaced by the same instant seen through another target frame
        (``T_cam_target`` = T H, H fixed in the target: a half turn taken over): the target turns as
        before, so ``omega`` is kept, and the new origin moves at v + omega x (its offset from the
        old origin), the rigid-body velocity of that point."""
        if self.T is None:
            return
        self.v_mps = self.v_mps + np.cross(self.omega_rps, T_cam_target[:3, 3] - self.T[:3, 3])
        self.T = T_cam_target.copy()

    def predict(self, t_s: float) -> np.ndarray | None:
        """Predicted T_cam_target at ``t_s``, or None before the first update."""
        if self.T is None or self.t_s is None:
            return None
        dt = t_s - self.t_s
        if dt > self.cfg.max_gap_s:
            dt = 0.0
        R = se3.so3_exp(self.omega_rps * dt) @ self.T[:3, :3]
        return se3.make_T(R, self.T[:3, 3] + self.v_mps * dt)

    @property
    def omega_dps(self) -> np.ndarray:
        return np.degrees(self.omega_rps)


def alpha_filter(T_meas: np.ndarray, T_pred: np.ndarray, alpha: float, gate_m: float, gate_deg: float) -> np.ndarray:
    """A measured pose pulled towards its constant-velocity prediction (both T_cam_target (4, 4)):
    ``alpha`` of the innovation is kept, in translation and in rotation (axis-angle, camera frame).
    With the predictor updated by the result this is an alpha-beta tracker; independent noise
    shrinks by sqrt(alpha / (2 - alpha)). An innovation beyond ``gate_m`` or ``gate_deg`` is a
    manoeuvre or a new track, not noise: the measurement is returned as it is."""
    dt = T_meas[:3, 3] - T_pred[:3, 3]
    dr = se3.so3_log(T_meas[:3, :3] @ T_pred[:3, :3].T)
    if alpha >= 1.0 or np.linalg.norm(dt) > gate_m or np.degrees(np.linalg.norm(dr)) > gate_deg:
        return T_meas
    return se3.make_T(se3.so3_exp(alpha * dr) @ T_pred[:3, :3], T_pred[:3, 3] + alpha * dt)
