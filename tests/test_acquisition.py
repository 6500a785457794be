"""Pose acquisition on clouds sampled from the elongated mockup (5 mm noise, 5 % outliers)."""

import importlib.util

import numpy as np
import pytest

from algorithms.acquisition import VoxelAcquisition, VoxelAcquisitionConfig, pca_frame
from algorithms.tracking import GridICP, GridICPConfig
from harness.core import se3
from harness.core.camera import CameraIntrinsics
from harness.core.estimates import Status
from scenarios.clouds import random_pose, sample_cloud

INTR = CameraIntrinsics.from_hfov(1024, 768, 40.0)


def success(T, T_true) -> bool:
    """Issue 9's criterion: within 1 % of the range and 3 deg (the radarsat mockup has no symmetry)."""
    et = np.linalg.norm(T[:3, 3] - T_true[:3, 3])
    range_m = np.linalg.norm(T_true[:3, 3])
    return bool(et < 0.01 * range_m and se3.rotation_angle_deg(T[:3, :3].T @ T_true[:3, :3]) < 3.0)


@pytest.fixture(scope="module")
def acquirer(radarsat, radarsat_grid, model_cache, monkeypatch_module):
    monkeypatch_module.setenv("PROXBENCH_CACHE", str(model_cache))
    icp = GridICP(GridICPConfig(), radarsat, grid=radarsat_grid)
    return VoxelAcquisition(VoxelAcquisitionConfig(), radarsat, icp=icp)


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def rate(acq, model, view, n_poses, seed, n_points=2000):
    rng = np.random.default_rng(seed)
    ok = []
    for _ in range(n_poses):
        T = random_pose(rng, 12.0)
        r = acq.acquire(sample_cloud(model, T, n_points, rng, view=view))
        ok.append(r.T_cam_target is not None and r.ok and success(r.T_cam_target, T))
    return float(np.mean(ok))


def test_pca_frame_finds_the_major_axis(rng):
    p = rng.normal(size=(5000, 3)) * [5.0, 1.0, 0.3]
    R_true = se3.random_rotation(rng)
    c, R = pca_frame(p @ R_true.T + [1, 2, 3])
    assert np.allclose(c, [1, 2, 3], atol=0.2)
    assert abs(R[0] @ R_true[:, 0]) > 0.999
    assert np.isclose(np.linalg.det(R), 1.0)


def test_single_view_clouds_see_one_side(radarsat, rng):
    T = random_pose(rng, 12.0)
    p = sample_cloud(radarsat, T, 3000, rng, view="single", noise_m=0.0, outlier_fraction=0.0)
    n_full = sample_cloud(radarsat, T, 3000, rng, view="full", noise_m=0.0, outlier_fraction=0.0)
    # a single view keeps points nearer the camera than the full surface on average
    assert np.median(p[:, 2]) < np.median(n_full[:, 2])


@pytest.mark.slow
@pytest.mark.parametrize(("view", "required"), [("full", 0.95), ("single", 0.85)])
def test_acquisition_success_rate_over_200_poses(acquirer, radarsat, view, required, record_property):
    r = rate(acquirer, radarsat, view, 200, seed=2024)
    record_property(f"success_{view}", r)
    print(f"pca_voxel {view}-view success over 200 poses: {100 * r:.1f} %")
    assert r >= required


@pytest.mark.slow
@pytest.mark.parametrize(("view", "required"), [("full", 0.95), ("single", 0.85)])
def test_default_variant_acquisition_success_rate(radarsat, radarsat_grid, model_cache, view, required):
    """The default variant's acquisition settings (three data axes, subsampled and shorter ICP per
    hypothesis) on the same clouds, without an image (verification needs one)."""
    from algorithms.config import load_variant

    cfg = VoxelAcquisitionConfig(**load_variant("default").acquisition.config)
    icp = GridICP(GridICPConfig(), radarsat, grid=radarsat_grid)
    acq = VoxelAcquisition(cfg, radarsat, icp=icp, cache_dir=model_cache, intrinsics=INTR)
    r = rate(acq, radarsat, view, 100, seed=2025)
    print(f"default variant {view}-view success over 100 poses: {100 * r:.1f} %")
    assert r >= required


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("open3d") is None, reason="open3d (optional extra) not installed")
def test_report_fpfh_alternative(radarsat, radarsat_grid, record_property):
    """Reported, not gated: FPFH + RANSAC (Open3D) on the same kind of clouds."""
    from algorithms.acquisition_fpfh import FPFHAcquisition, FPFHConfig

    acq = FPFHAcquisition(FPFHConfig(), radarsat, icp=GridICP(GridICPConfig(), radarsat, grid=radarsat_grid))
    for view in ("full", "single"):
        r = rate(acq, radarsat, view, 30, seed=77)
        record_property(f"fpfh_success_{view}", r)
        print(f"fpfh_ransac {view}-view success over 30 poses: {100 * r:.1f} %")


def test_coarse_to_fine_is_as_good_as_refining_every_hypothesis(radarsat, radarsat_grid, model_cache, rng):
    """Refining only the hypotheses that win the coarse pass (250 points) succeeds wherever refining
    all of them on 1000 points does, and ends as close to the truth (within 1 cm). Measured on these
    8 poses: the same pose on most, closer where 30 iterations from a correlation peak had not
    converged (4.7 -> 0.1 cm, 1.2 -> 0.1 cm)."""
    base = VoxelAcquisitionConfig(data_axes=3, icp_points=1000, icp_iterations=30, icp_exact_iterations=0)
    icp = GridICP(GridICPConfig(), radarsat, grid=radarsat_grid)
    every = VoxelAcquisition(base, radarsat, icp=icp, cache_dir=model_cache)
    c2f_cfg = base.model_copy(update={"coarse_points": 250, "coarse_keep": 6})
    c2f = VoxelAcquisition(c2f_cfg, radarsat, icp=icp, cache_dir=model_cache)
    for _ in range(8):
        T = random_pose(rng, 12.0)
        cloud = sample_cloud(radarsat, T, 2000, rng, view="single")
        a, b = every.acquire(cloud), c2f.acquire(cloud)
        assert b.ok or not a.ok
        if a.ok and success(a.T_cam_target, T):
            assert success(b.T_cam_target, T)
            err_m = [np.linalg.norm(r.T_cam_target[:3, 3] - T[:3, 3]) for r in (a, b)]
            assert err_m[1] < err_m[0] + 0.01, err_m


def test_keep_by_group_takes_the_best_of_each_group_first():
    from algorithms.acquisition import _diverse

    ranked = [4, 0, 1, 5, 2, 3]  # best first
    groups = ["a", "a", "b", "b", "c", "c"]
    assert _diverse(ranked, groups, 3) == [4, 0, 2]  # the best of c, a and b, in rank order
    assert _diverse(ranked, groups, 2) == [4, 0]
    assert _diverse(ranked, groups, 4) == [4, 0, 1, 2]  # then the next best overall (1, of a)
    assert _diverse(ranked, groups, 9) == ranked


def test_too_few_points_is_no_estimate(acquirer, rng):
    r = acquirer.acquire(rng.normal(size=(4, 3)))
    assert r.status is Status.NO_ESTIMATE and r.reason


def test_noise_only_is_not_accepted(acquirer, rng):
    """A random blob has no model in it: acquisition must not report a confident pose."""
    r = acquirer.acquire(rng.normal(size=(2000, 3)) * 2.0 + [0, 0, 12.0])
    assert r.status is not Status.OK


def test_half_turns_are_rotations_about_the_stated_axes(acquirer, rng):
    """Each half turn is a proper rotation of 180 deg that is its own inverse; the line-of-sight one
    keeps the points' centroid fixed."""
    from algorithms.acquisition import _half_turn
    from harness.core import se3

    T = se3.make_T(se3.so3_exp(rng.normal(size=3)), [0.3, -0.2, 12.0])
    pts = rng.normal(size=(200, 3)) + np.array([0.3, -0.2, 12.0])
    turns = acquirer.half_turns(T, pts)
    assert len(turns) == 4
    for U in turns:
        D = U @ se3.invert(T)
        assert np.linalg.det(D[:3, :3]) == pytest.approx(1.0)
        assert se3.rotation_angle_deg(D[:3, :3]) == pytest.approx(180.0, abs=1e-4)  # arccos near -1
    H = _half_turn(np.array([0.0, 0.0, 2.0]), np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(H @ H, np.eye(4), atol=1e-12)
    c = pts.mean(axis=0)
    np.testing.assert_allclose(se3.transform_points(turns[0] @ se3.invert(T), c[None])[0], c, atol=1e-9)


def test_the_default_variant_refuses_noise_only(radarsat, model_cache, monkeypatch, rng):
    """The default variant's acquisition (its inlier floor 0.4, verification on a blank image) gives
    no pose for random blobs where the target would be: their best fits hold about a fifth of the points."""
    from algorithms.config import load_variant

    monkeypatch.setenv("PROXBENCH_CACHE", str(model_cache))
    cfg = VoxelAcquisitionConfig(**load_variant("default").acquisition.config)
    acq = VoxelAcquisition(cfg, radarsat, intrinsics=CameraIntrinsics.from_hfov(1024, 768, 40.0))
    blank = np.full((768, 1024), 20, np.uint16)
    for _ in range(3):
        r = acq.acquire(rng.normal(size=(2000, 3)) * 2.0 + [0, 0, 12.0], blank, 12)
        assert r.status is not Status.OK and r.inlier_fraction < cfg.min_inlier_fraction
