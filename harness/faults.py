"""Injected faults, for testing that scoring and the gate catch a regression. They belong to the
harness, not to the system under test: the pipeline is wrapped, never changed.

A variant file may hold a ``fault_injection`` section; the harness takes it out before the rest is
validated as the pipeline's ``VariantSpec``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from harness.core import se3


class FaultInjection(BaseModel):
    """Noise added to every output pose, a constant translation bias in the camera frame, and a
    per-frame busy wait that stretches each frame's time by ``delay_factor``."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    pose_noise_m: float = Field(0.0, ge=0)
    pose_noise_deg: float = Field(0.0, ge=0)
    pose_bias_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="added to t_cam_target")
    delay_factor: float = Field(1.0, ge=1, le=100, description="2: each frame spins as long as it worked")
    seed: int = Field(0, ge=0, lt=2**63)

    @property
    def active(self) -> bool:
        return self.pose_noise_m > 0 or self.pose_noise_deg > 0 or self.delay_factor > 1 or any(self.pose_bias_m)


def _spin(until_s: float) -> None:
    """Busy-wait until ``time.perf_counter()`` reaches ``until_s``. A slowdown is extra work, so the
    fault keeps the core busy: a ``time.sleep`` idles it, and the calibration chunk timed after the
    frame then ran slower. Over six 10-frame gate runs of one seed against an unfaulted run each, a
    2x fault read 1.39-2.03x (mean 1.69) sleeping, 1.66-1.93x (mean 1.83) busy-waiting."""
    while time.perf_counter() < until_s:
        pass


class FaultyPipeline:
    """The pipeline with the faults applied to what it outputs and to its time per frame."""

    def __init__(self, pipeline, faults: FaultInjection):
        self.pipeline = pipeline
        self.faults = faults
        self.rng = np.random.default_rng(faults.seed)

    def step(self, frame):
        t0 = time.perf_counter()
        est = self._noisy(self.pipeline.step(frame))
        if self.faults.delay_factor > 1:
            _spin(self.faults.delay_factor * (time.perf_counter() - t0) + t0)
        return est

    def _noisy(self, est):
        f = self.faults
        if est.T_cam_target is None or (f.pose_noise_m == 0 and f.pose_noise_deg == 0 and not any(f.pose_bias_m)):
            return est
        T = est.T_cam_target.copy()
        if f.pose_noise_m > 0 or f.pose_noise_deg > 0:
            R = se3.so3_exp(np.radians(f.pose_noise_deg) * self.rng.normal(size=3))
            T = se3.make_T(R, f.pose_noise_m * self.rng.normal(size=3)) @ T
        T[:3, 3] += np.asarray(f.pose_bias_m)
        return dataclasses.replace(est, T_cam_target=T)
