"""Every component module, imported so that each registers its names, and building by name.

``build`` gives a component exactly the run-time context its constructor declares (the rig, the
target model, the intrinsics, the cache folder); nothing is swallowed by ``**kwargs``.
"""

from __future__ import annotations

import inspect
from typing import Any

from algorithms import acquisition, acquisition_fpfh, motion, predictors, stereo, targets, tracking  # noqa: F401
from harness.core.registry import Registry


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
