"""Component plumbing: frozen configs that reject unknown keys, registries, stage timers.

Building a component by name is ``algorithms.components.build`` (which imports every component
module first); this module imports none of them, so there is no import circle."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

from pydantic import BaseModel, ConfigDict

from harness.core.registry import Registry


class ComponentConfig(BaseModel):
    """Base of every component's config: frozen, unknown keys rejected."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


STEREO: Registry[type] = Registry("stereo matcher")
MOTION: Registry[type] = Registry("motion estimator")
ACQUISITION: Registry[type] = Registry("pose acquisition")
TRACKING: Registry[type] = Registry("pose tracker")
PREDICTORS: Registry[type] = Registry("pose predictor")
TARGETS: Registry[type] = Registry("visual-target tracker")


class StageTimer:
    """Collects per-stage wall times in milliseconds: ``with timer("edges"): ...``."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.ms[stage] = self.ms.get(stage, 0.0) + (time.perf_counter() - t0) * 1e3
