"""Every component module, imported so that each registers its names, and building by name.

``build`` gives a component exactly the run-time context its constructor declares (the rig, the
target model, the intrinsics, the cache folder); nothing is swallowed by ``**kwargs``.
"""

from __future__ import annotations

import inspect
from typing import Any

from algorithms import acquisition, acquisition_fpfh, motion, predictors, stereo, targets, tracking  # noqa: F401
from algorithms.base import ACQUISITION, MOTION, PREDICTORS, STEREO, TARGETS, TRACKING
from algorithms.plugins import load_plugins
from harness.core.registry import Registry

load_plugins()  # after the built-ins: a plug-in cannot take a built-in's name
REGISTRIES = {
    "stereo": STEREO,
    "motion": MOTION,
    "acquisition": ACQUISITION,
    "tracking": TRACKING,
    "predictor": PREDICTORS,
    "targets": TARGETS,
}


def build(registry: Registry[type], name: str, overrides: dict[str, Any] | None = None, **context: Any) -> Any:
    """Instantiate the component ``name`` with ``Config(**overrides)`` and the context it takes.

    Raises ``UnknownNameError`` (listing the known names) or pydantic's ``ValidationError``.
    """
    cls = registry.get(name)
    accepted = inspect.signature(cls.__init__).parameters
    return cls(cls.Config(**(overrides or {})), **{k: v for k, v in context.items() if k in accepted})


def check_config(registry: Registry[type], name: str, overrides: dict[str, Any] | None = None) -> None:
    """Validate a component's name and config without building it (no model, no caches)."""
    registry.get(name).Config(**(overrides or {}))


def describe() -> list[dict[str, Any]]:
    """Every registered component: its variant section, name, module and config fields."""
    rows = []
    for section, reg in REGISTRIES.items():
        for name in reg.names():
            cls = reg.get(name)
            fields = {k: (f.default, (f.description or "")) for k, f in cls.Config.model_fields.items()}
            rows.append({"section": section, "name": name, "module": cls.__module__, "fields": fields})
    return rows
