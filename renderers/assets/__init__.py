"""Procedural satellite mockups (trimesh, metres), each exporting a ``TargetModel``."""

from renderers.assets.mockups import MOCKUPS, build_target_model

__all__ = ["MOCKUPS", "build_target_model"]
