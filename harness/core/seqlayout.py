"""The names inside a sequence folder, for every reader (``renderers.sequence_io`` owns the folder;
``results`` reads images for reports without importing ``renderers``)."""

from __future__ import annotations

EYES = ("left", "right")
MANIFEST = "manifest.json"
RIG = "rig.json"
TRUTH = "truth.parquet"
FRAMES = "frames.parquet"
MODEL_FILE = "model.npz"


def frame_name(i: int, ext: str) -> str:
    """``000042.png``: the file of frame ``i``."""
    return f"{int(i):06d}.{ext}"


def image_relpath(eye: str, i: int) -> str:
    """The 16-bit image of frame ``i`` for ``eye`` (left or right), relative to the sequence."""
    return f"{eye}/{frame_name(i, 'png')}"
