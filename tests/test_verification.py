"""Image verification of pose hypotheses: the vectorised silhouette against the slow reference, and a
near-symmetric case that the seed's inlier ranking gets wrong and the silhouette term gets right."""

import numpy as np
import pytest

from algorithms.acquisition import VoxelAcquisition, VoxelAcquisitionConfig, _confidence
from algorithms.tracking import GridICP, GridICPConfig
from algorithms.verification import SilhouetteScorer
from harness.core import se3
from harness.core.camera import CameraIntrinsics
from harness.core.estimates import PoseResult, Status

INTR = CameraIntrinsics.from_hfov(640, 480, 40.0)


def view_pose(rng, range_m):
    """The target ~range_m ahead, its y axis roughly along the line of sight (the demo's approach)."""
    R = se3.so3_exp(np.array([np.pi / 2, 0, 0])) @ se3.so3_exp(rng.normal(size=3) * 0.05)
    return se3.make_T(R, np.array([0.0, 0.0, range_m]) + rng.normal(size=3) * 0.2)


def lit_image(model, T_cam_target, intr=INTR, n=200_000, seed=0) -> np.ndarray:
    """A synthetic image: dense surface samples of the model at the pose, splatted bright on black
    (independent of the scorer's rasteriser)."""
    from algorithms.model_index import sample_surface

    pts, _ = sample_surface(model, model.bounding_radius_m / 400.0)
    p = se3.transform_points(T_cam_target, pts)
    uv = np.round(intr.project(p)).astype(int)
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < intr.width_px) & (uv[:, 1] >= 0) & (uv[:, 1] < intr.height_px)
    img = np.random.default_rng(seed).normal(20, 3, (intr.height_px, intr.width_px)).clip(0)
    img[uv[ok, 1], uv[ok, 0]] = 2000.0
    return img.astype(np.uint16)


@pytest.mark.parametrize("name", ["radarsat", "comms"])
def test_vectorised_silhouette_equals_the_reference(name, rng):
    from renderers.assets import build_target_model

    model = build_target_model(name)
    s = SilhouetteScorer(model, INTR)
    for range_m in (25.0, 8.0, 3.0):
        T = view_pose(rng, range_m)
        lit = s.lit(np.zeros((480, 640), np.uint16), range_m)
        fast, ref = s.silhouette(T, lit), s.silhouette_reference(T, lit)
        assert fast.any() and np.array_equal(fast, ref)


def test_lit_mask_and_iou_at_the_truth(radarsat, rng):
    T = view_pose(rng, 12.0)
    s = SilhouetteScorer(radarsat, INTR)
    lit = s.lit(lit_image(radarsat, T), 12.0)
    # the closing fills concave gaps (between bus, panels and wings), so about 10 % lies outside
    assert s.iou(T, lit) > 0.8 and s.coverage(T, lit) > 0.85
    assert s.lit(np.zeros((480, 640), np.uint16), 12.0).n_lit == 0


def test_the_image_breaks_a_near_symmetric_tie_that_inliers_get_wrong(radarsat, radarsat_grid, model_cache, rng):
    """Truth and its half turn about the line of sight fit the points about equally; the seed's
    ranking (each hypothesis' own inlier fraction) prefers the half turn by 0.02 here, as measured
    on full_approach (0.781 vs 0.756 and the like). The silhouette term picks the truth."""
    T_true = view_pose(rng, 12.0)
    c = radarsat.vertices_m.mean(axis=0)
    half = se3.so3_exp(np.array([0.0, np.pi, 0.0]))  # about the target's y: the line of sight here
    T_flip = T_true @ se3.make_T(half, c - half @ c)
    pts = se3.transform_points(T_true, radarsat.surface_points_m)
    pts = pts[np.argsort(pts[:, 2])[: len(pts) // 2]]  # the half facing the camera
    results = [
        PoseResult(status=Status.OK, confidence=0.78, T_cam_target=T_flip, inlier_fraction=0.80),
        PoseResult(status=Status.OK, confidence=0.76, T_cam_target=T_true, inlier_fraction=0.78),
    ]
    seed_scores = [r.inlier_fraction for r in results]
    assert int(np.argmax(seed_scores)) == 0  # the seed's ranking: the half turn wins
    icp = GridICP(GridICPConfig(), radarsat, grid=radarsat_grid)
    cfg = VoxelAcquisitionConfig(verify="silhouette")
    acq = VoxelAcquisition(cfg, radarsat, icp=icp, cache_dir=model_cache, intrinsics=INTR)
    scores = acq._verify(pts, results, lit_image(radarsat, T_true))
    k = int(np.argmax(scores))
    assert k == 1, scores
    assert (scores[1] - scores[0]) / scores[1] > 0.1  # a clear margin, not a coin toss
    assert _confidence(results, scores, k, relative=True) > cfg.min_confidence
