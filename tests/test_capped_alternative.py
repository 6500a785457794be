"""``medium.capped_alternative``: ICP from the prediction with the gate capped as well, and the
pose whose visible creases meet the image's edges better kept. On a cloud with a ghost patch (a
third of the points centimetres deep, the close-range foil stereo's failure) the capped pose wins;
from a prediction 10 cm off, which a capped gate cannot reach back from, the plain one does."""

from types import SimpleNamespace

import numpy as np
import pytest

from algorithms.config import MediumRangeSettings
from algorithms.edge_verification import EdgeScorer
from algorithms.medium import MediumRange
from algorithms.tracking import GridICP, GridICPConfig
from harness.core import se3
from harness.core.camera import CameraIntrinsics
from harness.core.types import StereoFrame
from tests.crease_maps import crease_distance_map

INTR = CameraIntrinsics.from_hfov(1024, 768, 40.0)
BASE = GridICPConfig(error="point_to_plane", point_weight=0.1, max_iterations=100)


def _medium(model, grid, scorer, dist) -> SimpleNamespace:
    """What ``MediumRange._capped_alternative`` reads of its medium range: the capped tracker, no
    rivals, the settings, and an edge scorer whose distance map is ``dist``."""
    edges = SimpleNamespace(distance_map=lambda image, bit_depth: dist, score=scorer.score)
    capped = GridICP(BASE.model_copy(update={"max_gate_frac": 0.005}), model, grid=grid)
    cfg = MediumRangeSettings(capped_alternative=0.005, capped_within_m=10.0)
    return SimpleNamespace(capped=capped, hyps=[], cfg=cfg, acquirer=SimpleNamespace(edge_scorer=edges))


def _view(model, rng, range_m: float):
    T = se3.make_T(se3.random_rotation(rng), np.array([0.1, -0.2, range_m]))
    p = se3.transform_points(T, model.surface_points_m[rng.choice(len(model.surface_points_m), 3000)])
    return T, p[np.argsort(p[:, 2])[:600]] + rng.normal(0, 0.002, (600, 3))  # the nearer side


FRAME = StereoFrame(0, 0.0, np.zeros((768, 1024), np.uint16), np.zeros((768, 1024), np.uint16), 5.0, 12)


@pytest.mark.parametrize("case", ["ghost_patch", "prediction_off"])
def test_the_image_keeps_the_pose_nearer_the_truth(radarsat, radarsat_grid, case):
    scorer = EdgeScorer(radarsat, INTR)
    plain = GridICP(BASE, radarsat, grid=radarsat_grid)
    err = {"plain": [], "capped": [], "kept": []}
    for seed in range(8):
        rng = np.random.default_rng(seed)
        T, p = _view(radarsat, rng, 5.0)
        T_pred = T.copy()
        if case == "ghost_patch":  # 200 of the points 3.5-10.5 cm deep along their rays
            patch = np.argsort(np.linalg.norm(p - p[rng.integers(len(p))], axis=1))[:200]
            ray = p[patch] / np.linalg.norm(p[patch], axis=1, keepdims=True)
            p[patch] += 0.07 * ray * rng.uniform(0.5, 1.5, (len(patch), 1))
        else:
            T_pred[:3, 3] += np.array([0.08, -0.05, 0.03])
        medium = _medium(radarsat, radarsat_grid, scorer, crease_distance_map(scorer, INTR, T))
        res = plain.track(p, T_pred)
        kept = MediumRange._capped_alternative(medium, FRAME, p, T_pred, res, {})
        alt = medium.capped.track(p, T_pred)
        for name, r in (("plain", res), ("capped", alt), ("kept", kept)):
            err[name].append(np.linalg.norm(r.T_cam_target[:3, 3] - T[:3, 3]))
    err = {k: np.array(v) for k, v in err.items()}
    assert np.all(err["kept"] <= np.minimum(err["plain"], err["capped"]) + 0.005)
    assert np.median(err["kept"]) < 0.01
    worse = "plain" if case == "ghost_patch" else "capped"
    assert np.median(err[worse]) > 1.5 * np.median(err["kept"]) + 0.005


def test_beyond_its_range_or_while_deciding_the_plain_pose_stands(radarsat, radarsat_grid, rng):
    scorer = EdgeScorer(radarsat, INTR)
    T, p = _view(radarsat, rng, 12.0)
    res = GridICP(BASE, radarsat, grid=radarsat_grid).track(p, T)
    medium = _medium(radarsat, radarsat_grid, scorer, crease_distance_map(scorer, INTR, T))
    assert MediumRange._capped_alternative(medium, FRAME, p, T, res, {}) is res  # 12 m: beyond capped_within_m
    T, p = _view(radarsat, rng, 5.0)
    res = GridICP(BASE, radarsat, grid=radarsat_grid).track(p, T)
    medium.hyps = ["a rival"]
    assert MediumRange._capped_alternative(medium, FRAME, p, T, res, {}) is res
