"""Image verification of pose hypotheses: the vectorised silhouette against the slow reference, and a
near-symmetric case that the seed's inlier ranking gets wrong and the silhouette term gets right."""

import numpy as np
import pytest

from algorithms.acquisition import VoxelAcquisition, VoxelAcquisitionConfig, _confidence
from algorithms.tracking import GridICP, GridICPConfig
from algorithms.verification import SilhouetteScorer, background_level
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
    scores = acq._verify(pts, results, lit_image(radarsat, T_true), 12)
    k = int(np.argmax(scores))
    assert k == 1, scores
    assert (scores[1] - scores[0]) / scores[1] > 0.1  # a clear margin, not a coin toss
    assert _confidence(results, scores, k, relative=True) > cfg.min_confidence


def test_edge_polish_brings_a_hypothesis_icp_left_off_back_to_the_image(radarsat, radarsat_grid, model_cache, rng):
    """``edge_polish``: a hypothesis a few tenths of a degree and centimetres off (where ICP on noisy
    points can end) scores below the truth on the crease term; refined on its points and the image's
    edges it moves towards the truth and scores higher, and a pose already at the truth stays there."""
    T_true = view_pose(rng, 12.0)
    c = radarsat.vertices_m.mean(axis=0)
    turn = se3.so3_exp(np.radians([0.5, -0.4, 0.3]))  # about the model's centre, then 3.6 cm across the view
    off = se3.make_T(np.eye(3), [0.03, -0.02, 0.0]) @ T_true @ se3.make_T(turn, c - turn @ c)
    pts = se3.transform_points(T_true, radarsat.surface_points_m)
    pts = pts[np.argsort(pts[:, 2])[: len(pts) // 2]] + rng.normal(size=(len(pts) // 2, 3)) * 0.01
    icp = GridICP(GridICPConfig(), radarsat, grid=radarsat_grid)
    cfg = VoxelAcquisitionConfig(verify="silhouette_edges", edge_polish=2)
    acq = VoxelAcquisition(cfg, radarsat, icp=icp, cache_dir=model_cache, intrinsics=INTR)
    image = lit_image(radarsat, T_true)
    results = [PoseResult(status=Status.OK, T_cam_target=T, inlier_fraction=0.9) for T in (off, T_true)]
    scores = acq._verify(pts, results, image, 12)
    polished, new_scores = acq._edge_polished(pts, results, scores, image, 12)

    def err(T):
        return se3.rotation_angle_deg(T[:3, :3].T @ T_true[:3, :3]), np.linalg.norm(T[:3, 3] - T_true[:3, 3])

    (r0, t0), (r1, t1) = err(off), err(polished[0].T_cam_target)
    assert r1 < 0.5 * r0 and t1 < 0.5 * t0, (r0, t0, r1, t1)
    assert new_scores[0] > scores[0]
    assert err(polished[1].T_cam_target)[0] < 0.1 and new_scores[1] >= 0.98 * scores[1]


def end_on_view(model, rng, range_m=12.0, n=2000):
    """A pose looking down the model's long axis (x) and the points the camera sees (a coarse z-buffer
    of the surface samples, 1 cm noise)."""
    R = se3.so3_exp(np.array([0, -np.pi / 2, 0])) @ se3.so3_exp(rng.normal(size=3) * 0.1)
    T = se3.make_T(R, np.array([0, 0, range_m]) + rng.normal(size=3) * 0.2)
    pts = se3.transform_points(T, model.surface_points_m)
    cell = np.round(INTR.project(pts) / 3).astype(int)
    order = np.argsort(pts[:, 2])
    _, first = np.unique(cell[order], axis=0, return_index=True)  # the nearest sample of each cell
    vis = pts[order[first]]
    vis = vis[rng.choice(len(vis), min(n, len(vis)), replace=False)]
    return T, vis + rng.normal(size=vis.shape) * 0.01


@pytest.mark.parametrize("depth_starts", [0, 3])
def test_depth_starts_undo_a_slide_along_the_line_of_sight(radarsat, radarsat_grid, model_cache, rng, depth_starts):
    """The winner slid 0.96 m deeper along the line of sight, with an ICP too short to undo it (on the
    mv_radarsat_rbar view the real ICP did not: poses within 2 deg but 0.2-1.0 m deep): the depth
    starts put a candidate back at the truth, and the image verification picks it; without them the
    slide stays."""
    T_true, pts = end_on_view(radarsat, rng)
    cfg = VoxelAcquisitionConfig(
        verify="silhouette_edges",
        icp_iterations=1,
        icp_exact_iterations=0,
        depth_starts=depth_starts,
        depth_step_frac=0.1,
        min_confidence=0.0,
    )
    icp = GridICP(GridICPConfig(), radarsat, grid=radarsat_grid)
    acq = VoxelAcquisition(cfg, radarsat, icp=icp, cache_dir=model_cache, intrinsics=INTR)
    c = se3.transform_points(T_true, acq.templates.c_model[None])[0]
    T_slid = T_true.copy()
    T_slid[:3, 3] += 3 * 0.1 * radarsat.bounding_radius_m * c / np.linalg.norm(c)
    acq._hypotheses = lambda p, c_data, R_data, axis=0: [(T_slid, 1.0, (axis, 0))] if axis == 0 else []
    r = acq.acquire(pts, lit_image(radarsat, T_true))
    off_m = np.linalg.norm(r.T_cam_target[:3, 3] - T_true[:3, 3])
    assert (off_m < 0.12) if depth_starts else (off_m > 0.4), off_m


def test_depth_shifts_move_along_the_line_of_sight(radarsat, model_cache, rng):
    cfg = VoxelAcquisitionConfig(depth_starts=2, depth_step_frac=0.1)
    acq = VoxelAcquisition(cfg, radarsat, cache_dir=model_cache, intrinsics=INTR)
    T = view_pose(rng, 12.0)
    c = se3.transform_points(T, acq.templates.c_model[None])[0]
    shifts = acq.depth_shifts(T)
    assert len(shifts) == 4
    moved = sorted(float(np.linalg.norm(S[:3, 3] - T[:3, 3])) for S in shifts)
    np.testing.assert_allclose(moved, np.repeat([1, 2], 2) * 0.1 * radarsat.bounding_radius_m)
    for S in shifts:  # the model's centroid stays on its pixel, the rotation is kept
        c_s = se3.transform_points(S, acq.templates.c_model[None])[0]
        np.testing.assert_allclose(INTR.project(c_s[None]), INTR.project(c[None]), atol=1e-9)
        np.testing.assert_allclose(S[:3, :3], T[:3, :3])


def test_lit_mask_holds_when_the_target_fills_most_of_the_image(radarsat, rng):
    """At 4 m the target covers most of the image, so the image's median is a level of the target:
    the lit mask must still be the target (it was empty, and every hypothesis scored an IoU of 0 on
    the mv_* views from 4.9 m in)."""
    T = view_pose(rng, 4.0)
    img = lit_image(radarsat, T)
    assert np.median(img) > 1000  # the case: more than half the image is the target
    s = SilhouetteScorer(radarsat, INTR)
    lit = s.lit(img, 4.0)
    assert s.iou(T, lit) > 0.8


def test_background_level_of_a_partly_covered_sky(rng):
    sky = rng.normal(20.0, 3.0, (300, 400))
    mean, sigma = background_level(sky)
    assert abs(mean - 20.0) < 0.2 and abs(sigma - 3.0) < 0.2
    sky[:200, :] = 800.0  # two thirds covered by the target
    mean, sigma = background_level(sky)
    assert abs(mean - 20.0) < 6.0 and sigma < 6.0  # the sky's level, not the target's


def test_an_attempt_is_rejected_once_the_target_overfills_the_view(radarsat, radarsat_grid, model_cache, rng):
    """``min_range_radii``: an attempt closer than that many model radii is rejected (a CI
    short_capture run acquired 173 deg off at 1.8 m, 0.56 radii of radarsat); from afar it is not."""
    icp = GridICP(GridICPConfig(), radarsat, grid=radarsat_grid)
    cfg = VoxelAcquisitionConfig(verify="silhouette", min_range_radii=1.5, min_confidence=0.0)
    acq = VoxelAcquisition(cfg, radarsat, icp=icp, cache_dir=model_cache, intrinsics=INTR)
    for range_m, rejected in ((2.0, True), (12.0, False)):
        T = view_pose(rng, range_m)
        pts = se3.transform_points(T, radarsat.surface_points_m)
        pts = pts[np.argsort(pts[:, 2])[: len(pts) // 2]]
        r = acq.acquire(pts, lit_image(radarsat, T))
        assert ("too close to verify" in r.reason) == rejected, r.reason


def test_a_hint_is_acquired_where_the_target_overfills_the_view(radarsat, radarsat_grid, model_cache, rng):
    """``hints``: where the target overfills the view, only a hint's evidence can tell the poses
    apart, so a hint near the truth is refined and accepted (within a degree and 1 % of range),
    while the same attempt without it is refused and one with a hint 90 deg off is refused on its
    points."""
    icp = GridICP(GridICPConfig(), radarsat, grid=radarsat_grid)
    cfg = VoxelAcquisitionConfig(verify="silhouette", min_range_radii=1.5)
    acq = VoxelAcquisition(cfg, radarsat, icp=icp, cache_dir=model_cache, intrinsics=INTR)
    T = view_pose(rng, 2.5)
    pts = se3.transform_points(T, radarsat.surface_points_m)
    pts = pts[np.argsort(pts[:, 2])[: len(pts) // 2]]
    image = lit_image(radarsat, T)
    near = se3.make_T(se3.so3_exp(np.radians([1.0, -1.5, 1.0])), [0.02, -0.01, 0.02]) @ T
    far = se3.make_T(se3.so3_exp(np.radians([0.0, 90.0, 0.0])), np.zeros(3)) @ T
    assert "too close to verify" in acq.acquire(pts, image).reason
    r = acq.acquire(pts, image, hints=[near])
    assert r.ok, r.reason
    assert se3.rotation_angle_deg(r.T_cam_target[:3, :3].T @ T[:3, :3]) < 1.0
    assert np.linalg.norm(r.T_cam_target[:3, 3] - T[:3, 3]) < 0.01 * 2.5
    wrong = acq.acquire(pts, image, hints=[far])
    assert not wrong.ok and "inlier fraction" in wrong.reason, wrong.reason


@pytest.mark.parametrize("name", ["radarsat", "comms"])
def test_vectorised_depth_buffer_equals_the_reference(name, rng):
    """Nearest depth per pixel centre, perspective-correct, against the per-triangle 2x2 solves; and
    the depth at a face seen head on is that face's depth."""
    from renderers.assets import build_target_model

    model = build_target_model(name)
    s = SilhouetteScorer(model, INTR)
    for range_m in (25.0, 8.0, 3.0):
        T = view_pose(rng, range_m)
        K, size = s.working(range_m)
        fast, ref = s.depth_buffer(T, K, size), s.depth_buffer_reference(T, K, size)
        covered = np.isfinite(ref)
        assert covered.any() and np.array_equal(np.isfinite(fast), covered)
        np.testing.assert_allclose(fast[covered], ref[covered], rtol=1e-9)
        # the covered pixels are the silhouette's, and every depth lies within the model's reach
        lit = s.lit(np.zeros((480, 640), np.uint16), range_m)
        assert np.array_equal(covered, s.silhouette(T, lit))
        c = se3.transform_points(T, model.vertices_m)[:, 2]
        assert fast[covered].min() >= c.min() - 1e-9 and fast[covered].max() <= c.max() + 1e-9


def test_points_the_model_would_hide_break_a_tie_that_inliers_leave(model_cache, rng):
    """The comms bus seen head on from its plain -x face, and the half turn about the target's y
    that puts the dish (+x) on the camera's side (tracked from 18 m to 2 m on
    mv_comms_rbar_highsun): both poses put a bus face exactly where the points are, so each point is
    an inlier under either and the seed's ranking ties (within 0.01, a fifth of the flip check's margin). Under the
    half turn the dish stands in front of the face's centre: those points lie behind the model's
    visible surface, which the occlusion test (``occlusion_gate_factor``) counts against it."""
    from algorithms.model_index import load_or_build_grid
    from renderers.assets import build_target_model

    comms = build_target_model("comms")
    grid = load_or_build_grid(comms, comms.bounding_radius_m / 100.0, 0.5, model_cache)
    R = np.array([[0, -1, 0], [0, 0, -1], [1.0, 0, 0]]) @ se3.so3_exp(rng.normal(size=3) * 0.05)  # looking along +x
    T_true = se3.make_T(R, np.array([0, 0, 6.0]) + rng.normal(size=3) * 0.1)
    T_flip = T_true @ se3.make_T(se3.so3_exp(np.array([0.0, np.pi, 0.0])), np.zeros(3))
    s = comms.surface_points_m
    face = s[(s[:, 0] < -0.899) & (np.abs(s[:, 1]) < 0.9) & (np.abs(s[:, 2]) < 0.9)]  # the face the camera sees
    pts = se3.transform_points(T_true, face) + rng.normal(size=face.shape) * 0.01
    scores = {}
    for factor in (0.0, 2.0):
        cfg = VoxelAcquisitionConfig(verify="silhouette_edges", occlusion_gate_factor=factor)
        acq = VoxelAcquisition(
            cfg, comms, icp=GridICP(GridICPConfig(), comms, grid=grid), cache_dir=model_cache, intrinsics=INTR
        )
        scores[factor] = acq.score_poses(pts, [T_flip, T_true], lit_image(comms, T_true), silhouette=False)
    assert abs(scores[0.0][1] - scores[0.0][0]) < 0.01  # inliers alone: a tie
    assert scores[2.0][1] == scores[0.0][1] > 0.99  # no point hidden at the truth
    assert scores[2.0][1] - scores[2.0][0] > 0.15, scores  # three times the flip check's margin


def test_hidden_points_are_those_behind_the_visible_surface(model_cache, radarsat, rng):
    """A point on the far side of the model (a back face's closest point: an inlier by distance) is
    hidden; the same point moved in front of the model is not; a point off the silhouette is not."""
    cfg = VoxelAcquisitionConfig(verify="silhouette", occlusion_gate_factor=2.0)
    acq = VoxelAcquisition(cfg, radarsat, cache_dir=model_cache, intrinsics=INTR)
    T = view_pose(rng, 12.0)
    p = se3.transform_points(T, radarsat.surface_points_m)
    K, size = acq.scorer.working(12.0)
    depth = acq.scorer.depth_buffer(T, K, size)
    uv = np.rint((p @ K.T)[:, :2] / p[:, 2:3]).astype(int)
    z_front = depth[uv[:, 1], uv[:, 0]]
    back = p[p[:, 2] > z_front + 0.5][:50]  # samples well behind the surface that faces the camera
    assert len(back) == 50
    assert acq.hidden(back, T, 12.0, 0.24).all()
    front = back * ((z_front[p[:, 2] > z_front + 0.5][:50] - 0.3) / back[:, 2])[:, None]  # same rays, nearer
    assert not acq.hidden(front, T, 12.0, 0.24).any()
    off = np.array([[30.0, 30.0, 12.0]])  # far off to the side
    assert not acq.hidden(off, T, 12.0, 0.24).any()
    with pytest.raises(ValueError, match="occlusion_gate_factor"):
        VoxelAcquisition(
            VoxelAcquisitionConfig(occlusion_gate_factor=2.0), radarsat, cache_dir=model_cache, intrinsics=INTR
        )


def test_view_fraction_is_the_share_of_the_silhouette_inside_the_image(radarsat, rng):
    """1 with the whole model in view, about half with its centre on the image's edge (the
    silhouette beyond it drawn on the wider canvas), 0 beyond the canvas."""
    from algorithms.medium import view_fraction

    s = SilhouetteScorer(radarsat, INTR)
    T = view_pose(rng, 40.0)
    assert view_fraction(s, T) == 1.0
    c = se3.transform_points(T, radarsat.vertices_m.mean(axis=0)[None])[0]
    edge = T.copy()
    edge[0, 3] += (INTR.width_px - INTR.project(c[None])[0, 0]) * c[2] / INTR.fx_px  # centre onto the right edge
    assert 0.3 < view_fraction(s, edge) < 0.7
    gone = T.copy()
    gone[0, 3] += 10 * c[2]  # far outside the canvas
    assert view_fraction(s, gone) == 0.0
