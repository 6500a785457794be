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
