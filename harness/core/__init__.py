"""Core types and geometry. Imports numpy and the standard library only (checked by a test)."""

from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.registry import Registry, UnknownNameError
from harness.core.types import FrameTruth, StereoFrame, TargetModel, VisualTargetLayout

__all__ = [
    "CameraIntrinsics",
    "FrameTruth",
    "Registry",
    "StereoFrame",
    "StereoRig",
    "TargetModel",
    "UnknownNameError",
    "VisualTargetLayout",
]
