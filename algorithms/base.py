"""Component plumbing: frozen configs that reject unknown keys, registries, stage timers."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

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


def build(registry: Registry[type], name: str, overrides: dict[str, Any] | None = None, **context: Any) -> Any:
    """Instantiate the component ``name`` with ``Config(**overrides)``.

    Raises ``UnknownNameError`` (listing the known names) or pydantic's ``ValidationError``.
    ``context`` carries run-time inputs such as the rig or the target model.
    """
    import algorithms.components  # noqa: F401  (registers every component)

    cls = registry.get(name)
    return cls(cls.Config(**(overrides or {})), **context)


def check_config(registry: Registry[type], name: str, overrides: dict[str, Any] | None = None) -> None:
    """Validate a component's name and config without building it (no model, no caches)."""
    import algorithms.components  # noqa: F401  (registers every component)

    registry.get(name).Config(**(overrides or {}))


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
