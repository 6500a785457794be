"""``medium.rival_refine``: while rival hypotheses are decided, each is slid along the translation
its points leave free and refined on points and edges before it is scored, as a tracked pose is.
A hypothesis 9 cm off along a flat face (which its points cannot pin) comes back to the truth."""

import types
from types import SimpleNamespace

import numpy as np

from algorithms.config import MediumRangeSettings
from algorithms.edge_verification import EdgeScorer
from algorithms.medium import MediumRange
from harness.core import se3
from harness.core.estimates import SparseCloud, Status
from harness.core.types import StereoFrame
from tests.test_slide import INTR, comms, comms_grid, face_on, splat_image  # noqa: F401  (fixtures)


def _medium(model, grid, **settings) -> SimpleNamespace:
    """What ``MediumRange._rival_fit`` reads of its medium range, with its own slide and refinement."""
    cfg = MediumRangeSettings(rival_refine=True, edge_refine=True, **settings)
    m = SimpleNamespace(cfg=cfg, intr=INTR, tracker=SimpleNamespace(grid=grid))
    m.acquirer = SimpleNamespace(edge_scorer=EdgeScorer(model, INTR))
    m._slide_move = types.MethodType(MediumRange._slide_move, m)
    m.refine_pose = types.MethodType(MediumRange.refine_pose, m)
    return m


def _face_view(T: np.ndarray, rng) -> SparseCloud:
    u, v = rng.uniform(-0.8, 0.8, (2, 1500))
    face = np.column_stack([u, np.full(1500, 0.9), v])  # the +y face only: free along its plane
    return SparseCloud(Status.OK, points_cam_m=se3.transform_points(T, face) + rng.normal(0, 0.002, (1500, 3)))


def test_a_hypothesis_off_along_a_flat_face_is_brought_back(comms, comms_grid, rng):  # noqa: F811
    T_true = face_on(8.0)
    img = splat_image(comms, T_true)
    frame = StereoFrame(0, 0.0, img, img, 5.0, 12)
    cloud = _face_view(T_true, rng)
    T0 = T_true.copy()
    T0[:3, 3] += np.array([0.0, 0.09, 0.0])  # 9 cm (10 px) down the image, along the wings
    fitted = MediumRange._rival_fit(_medium(comms, comms_grid, slide_ratio=0.1, slide_px=32), frame, cloud, T0, {})
    assert np.linalg.norm(fitted[:3, 3] - T_true[:3, 3]) < 0.015
    assert se3.rotation_angle_deg(fitted[:3, :3].T @ T_true[:3, :3]) < 0.5
    alone = MediumRange._rival_fit(_medium(comms, comms_grid, slide_ratio=0.0), frame, cloud, T0, {})
    assert np.linalg.norm(alone[:3, 3] - T_true[:3, 3]) > 0.05  # the refinement alone leaves it off
