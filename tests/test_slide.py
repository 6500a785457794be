"""Medium range's slide along the translation the stereo points leave free (``medium.slide_ratio``):
the weakness measure on planar and box-like point sets, and the crease search on a synthetic image."""

import numpy as np
import pytest

from algorithms.edge_verification import EdgeScorer
from algorithms.medium import slide_offset, translation_weakness
from harness.core import se3
from harness.core.camera import CameraIntrinsics

INTR = CameraIntrinsics.from_hfov(640, 480, 40.0)


@pytest.fixture(scope="module")
def comms():
    from renderers.assets import build_target_model

    return build_target_model("comms")


@pytest.fixture(scope="module")
def comms_grid(comms, tmp_path_factory):
    from algorithms.model_index import load_or_build_grid

    return load_or_build_grid(comms, comms.bounding_radius_m / 100.0, 0.5, tmp_path_factory.mktemp("m"))


def face_on(range_m: float) -> np.ndarray:
    """The comms bus's +y face towards the camera, its wings (target z) along the image's vertical."""
    R = np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # target x -> cam x, y -> -z, z -> y
    return se3.make_T(R, np.array([0.0, 0.0, range_m]))


def test_a_flat_face_leaves_its_plane_free_and_a_corner_does_not(comms, comms_grid, rng):
    T = face_on(8.0)
    u, v = rng.uniform(-0.8, 0.8, (2, 2000))
    face = np.column_stack([u, np.full(2000, 0.9), v])  # on the +y face, target frame
    weak, d = translation_weakness(comms_grid, se3.transform_points(T, face), T)
    assert weak < 0.01 and abs(d[2]) < 0.1  # a direction in the face's plane (camera x-y)
    corner = np.vstack([face[:700], np.column_stack([np.full(700, 0.9), *rng.uniform(-0.8, 0.8, (2, 700))])])
    side = np.column_stack([rng.uniform(-0.8, 0.8, 600), rng.uniform(-0.8, 0.8, 600), np.full(600, 0.9)])
    weak, _ = translation_weakness(comms_grid, se3.transform_points(T, np.vstack([corner, side])), T)
    assert weak > 0.1  # three faces pin every direction


def splat_image(model, T, intr=INTR) -> np.ndarray:
    """The model's surface samples splatted bright on black (its outline gives the image edges)."""
    from algorithms.model_index import sample_surface

    pts, _ = sample_surface(model, model.bounding_radius_m / 400.0)
    uv = np.round(intr.project(se3.transform_points(T, pts))).astype(int)
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < intr.width_px) & (uv[:, 1] >= 0) & (uv[:, 1] < intr.height_px)
    img = np.full((intr.height_px, intr.width_px), 10.0)
    img[uv[ok, 1], uv[ok, 0]] = 2000.0
    return img.astype(np.uint16)


@pytest.mark.parametrize("off_px", [-14, -5, 9, 20])
def test_the_crease_search_finds_a_slide_along_the_image_vertical(comms, off_px):
    T_true = face_on(8.0)
    scorer = EdgeScorer(comms, INTR)
    dist = scorer.distance_map(splat_image(comms, T_true))
    step = np.array([0.0, 8.0 / INTR.fx_px, 0.0])  # one pixel down the image
    T0 = T_true.copy()
    T0[:3, 3] += off_px * step
    o = slide_offset(scorer, dist, T0, step, 24)
    assert o is not None and abs(o + off_px) <= 1.0, o


def test_no_slide_on_an_image_without_edges(comms):
    scorer = EdgeScorer(comms, INTR)
    dist = scorer.distance_map(np.full((480, 640), 10, np.uint16))
    step = np.array([0.0, 8.0 / INTR.fx_px, 0.0])
    assert slide_offset(scorer, dist, face_on(8.0), step, 24) is None
