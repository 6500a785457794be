"""The renderer protocol that sequence rendering needs."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Renderer(Protocol):
    """Renders mono radiance per eye for one scenario whose scene is loaded once."""

    version: str
    variant: str
    material_names: list[str]

    def set_frame(self, i: int) -> None:
        """Move cameras and lights to frame i."""

    def render(self, eye: str, seed: int) -> np.ndarray:
        """Mono radiance (H, W) float32, W m^-2 sr^-1."""

    def cast_pixel_rays(self, eye: str, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Exact z-depth (H, W) metres and material index (H, W), -1 for sky."""
