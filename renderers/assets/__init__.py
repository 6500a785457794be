"""Procedural satellite mockups (trimesh, metres), each exporting a ``TargetModel``.

The names are imported on first use, so that ``renderers.assets.model_cache`` loads a built model
without importing trimesh."""

from __future__ import annotations

__all__ = ["MOCKUPS", "build_target_model"]


def __getattr__(name: str):
    if name in __all__:
        from renderers.assets import mockups

        return getattr(mockups, name)
    raise AttributeError(f"module 'renderers.assets' has no attribute '{name}'")
