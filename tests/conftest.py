"""Shared fixtures. Render tests write their images under tests/_artifacts/ when they fail."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ARTIFACTS = Path(__file__).parent / "_artifacts"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def artifacts(request) -> Path:
    """A folder for a test's images; its path is printed so a person can look at them."""
    d = ARTIFACTS / request.node.name
    d.mkdir(parents=True, exist_ok=True)
    return d


def save_images_on_failure(folder: Path, images: dict[str, np.ndarray]) -> str:
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    for name, img in images.items():
        cv2.imwrite(str(folder / f"{name}.png"), img)
    return f"images for inspection written to {folder}"


@pytest.fixture(scope="session")
def model_cache(tmp_path_factory) -> Path:
    """One cache folder for the off-line model structures (grids, templates) of a test session."""
    return tmp_path_factory.mktemp("models")


@pytest.fixture(scope="session")
def radarsat():
    from renderers.assets import build_target_model

    return build_target_model("radarsat")


@pytest.fixture(scope="session")
def radarsat_grid(radarsat, model_cache):
    from algorithms.model_index import load_or_build_grid

    return load_or_build_grid(radarsat, radarsat.bounding_radius_m / 100.0, 0.5, model_cache)
