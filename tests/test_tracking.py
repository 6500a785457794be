"""Grid ICP: convergence from perturbed starts, the exact pass's effect, degenerate inputs."""

import numpy as np
import pytest

from algorithms.predictors import ConstantVelocityPredictor
from algorithms.registration import (
    kabsch,
    kabsch_many,
    point_to_plane_step,
    point_to_plane_step_reference,
    point_to_plane_steps,
)
from algorithms.tracking import GridICP, GridICPConfig
from harness.core import se3
from harness.core.estimates import Status


def perturbed(T_true, rng, max_m=0.10, max_deg=5.0):
    """T_true moved by up to max_m and rotated by up to max_deg about the target's origin."""
    ax = rng.normal(size=3)
    ax /= np.linalg.norm(ax)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    T0 = T_true @ se3.make_T(se3.so3_exp(ax * np.radians(rng.uniform(0, max_deg))), np.zeros(3))
    T0[:3, 3] += d * rng.uniform(0, max_m)
    return T0


def errors(T, T_true):
    return np.linalg.norm(T[:3, 3] - T_true[:3, 3]), se3.rotation_angle_deg(T[:3, :3].T @ T_true[:3, :3])


def model_cloud(model, rng, n=1000, range_m=12.0):
    T = se3.make_T(se3.random_rotation(rng), rng.uniform(-1, 1, 3) + np.array([0, 0, range_m]))
    idx = rng.choice(len(model.surface_points_m), n, replace=False)
    return se3.transform_points(T, model.surface_points_m[idx]), T


def test_kabsch_recovers_a_random_motion(rng):
    A = rng.normal(size=(50, 3))
    T = se3.make_T(se3.random_rotation(rng), rng.normal(size=3))
    assert np.allclose(kabsch(A, se3.transform_points(T, A)), T, atol=1e-10)


def test_point_to_plane_step_is_exact_for_a_tiny_motion(rng):
    A = rng.normal(size=(200, 3))
    N = rng.normal(size=(200, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    T = se3.make_T(se3.so3_exp([1e-5, -2e-5, 1e-5]), [1e-5, 0, -1e-5])
    assert np.allclose(point_to_plane_step(A, se3.transform_points(T, A), N), T, atol=1e-9)


@pytest.mark.parametrize("point_weight", [0.0, 0.1, 2.0])
def test_point_to_plane_step_equals_the_stacked_least_squares(rng, point_weight):
    """The Gram-matrix step gives the stacked Jacobian's least-squares solution, on seeded random
    problems with points far from the origin (as a target 12 m ahead) and residuals of mm to dm."""
    for scale in (1e-3, 1e-2, 0.1):
        src = rng.normal(size=(80, 3)) + np.array([0.5, -0.3, 12.0])
        nrm = rng.normal(size=src.shape)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        dst = src + rng.normal(scale=scale, size=src.shape)
        fast = point_to_plane_step(src, dst, nrm, point_weight)
        ref = point_to_plane_step_reference(src, dst, nrm, point_weight)
        np.testing.assert_allclose(fast, ref, atol=1e-9 * max(1.0, scale / 1e-3))


@pytest.mark.parametrize("error", ["point_to_plane"])
def test_converges_from_10cm_5deg(radarsat, radarsat_grid, rng, error):
    icp = GridICP(GridICPConfig(error=error), radarsat, grid=radarsat_grid)
    ok = []
    for _ in range(60):
        p, T_true = model_cloud(radarsat, rng)
        r = icp.track(p, perturbed(T_true, rng))
        et, er = errors(r.T_cam_target, T_true)
        ok.append(r.ok and et < 1e-3 and er < 0.05)
    assert np.mean(ok) >= 0.95


def test_exact_pass_removes_the_grid_bias(radarsat, radarsat_grid, rng):
    """Noise-free model points at the true pose: the grid alone drifts by its quantisation, the
    exact pass brings the pose back to the truth."""
    grid_only = GridICP(GridICPConfig(error="point_to_plane", exact_iterations=0), radarsat, grid=radarsat_grid)
    exact = GridICP(GridICPConfig(error="point_to_plane"), radarsat, grid=radarsat_grid)
    e_grid, e_exact = [], []
    for _ in range(10):
        p, T_true = model_cloud(radarsat, rng, n=2000)
        e_grid.append(errors(grid_only.track(p, T_true).T_cam_target, T_true)[0])
        e_exact.append(errors(exact.track(p, T_true).T_cam_target, T_true)[0])
    assert np.median(e_grid) > 1e-4  # the grid's closest points are off by up to a cell
    assert np.max(e_exact) < 1e-5
    assert np.median(e_exact) < np.median(e_grid) / 20


def test_gating_rejects_outliers(radarsat, radarsat_grid, rng):
    p, T_true = model_cloud(radarsat, rng, n=1500)
    junk = T_true[:3, 3] + rng.uniform(-4, 4, (300, 3))
    icp = GridICP(GridICPConfig(error="point_to_plane"), radarsat, grid=radarsat_grid)
    r = icp.track(np.vstack([p, junk]), perturbed(T_true, rng, 0.05, 2.0))
    et, er = errors(r.T_cam_target, T_true)
    assert r.ok and et < 2e-3 and er < 0.1
    assert 0.75 < r.inlier_fraction < 0.95


def test_degenerate_inputs_give_a_status_not_an_exception(radarsat, radarsat_grid, rng):
    icp = GridICP(GridICPConfig(), radarsat, grid=radarsat_grid)
    T = se3.make_T(np.eye(3), [0, 0, 10.0])
    few = icp.track(rng.normal(size=(5, 3)), T)
    assert few.status is Status.NO_ESTIMATE and "points" in few.reason
    empty = icp.track(np.zeros((0, 3)), T)
    assert empty.status is Status.NO_ESTIMATE
    far = icp.track(rng.normal(size=(500, 3)) + np.array([0, 0, 80.0]), T)  # nothing near the model
    assert far.status in (Status.REJECTED, Status.NO_ESTIMATE)


@pytest.mark.parametrize("point_weight", [0.0, 0.1])
def test_batched_steps_equal_one_problem_at_a_time(rng, point_weight):
    """Each of K masked problems gives what the single-problem solver gives on its kept points
    (large motions too: Rodrigues' formula in the batch against ``se3.so3_exp``)."""
    src = rng.normal(size=(5, 60, 3))
    dst = src + rng.normal(scale=[[[0.01]], [[0.01]], [[0.3]], [[1e-12]], [[0.01]]], size=src.shape)
    nrm = rng.normal(size=src.shape)
    nrm /= np.linalg.norm(nrm, axis=2, keepdims=True)
    mask = rng.random((5, 60)) < 0.7
    many = point_to_plane_steps(src, dst, nrm, mask, point_weight)
    for k in range(5):
        m = mask[k]
        np.testing.assert_allclose(
            many[k], point_to_plane_step(src[k][m], dst[k][m], nrm[k][m], point_weight), atol=1e-12
        )
        np.testing.assert_allclose(kabsch_many(src, dst, mask)[k], kabsch(src[k][m], dst[k][m]), atol=1e-12)


@pytest.mark.parametrize(
    "config",
    [
        {"error": "point_to_plane", "max_iterations": 30, "exact_iterations": 0, "max_points": 500},
        {"error": "point_to_plane", "point_weight": 0.1, "exact_iterations": 4},
        {"error": "point_to_point", "exact_iterations": 4},
    ],
)
def test_track_many_equals_track_one_pose_at_a_time(radarsat, radarsat_grid, rng, config):
    """The batch (acquisition's hypotheses, medium range's starts) against the one-pose reference:
    the same poses, iterations and inliers from starts up to 20 cm / 15 deg off, some of which
    converge early and some of which fail."""
    icp = GridICP(GridICPConfig(**config), radarsat, grid=radarsat_grid)
    p, T_true = model_cloud(radarsat, rng, n=800)
    p = np.vstack([p, rng.normal(size=(80, 3)) * 2.0 + T_true[:3, 3]])  # outliers
    inits = [perturbed(T_true, rng, 0.2, 15.0) for _ in range(7)] + [T_true, se3.make_T(np.eye(3), [0, 0, 40.0])]
    one = [icp.track(p, T0) for T0 in inits]
    many = icp.track_many(p, inits)
    assert [r.status for r in many] == [r.status for r in one]
    assert [r.iterations for r in many] == [r.iterations for r in one]
    for a, b in zip(one, many, strict=True):
        np.testing.assert_allclose(b.T_cam_target, a.T_cam_target, atol=1e-9)
        assert b.inlier_fraction == pytest.approx(a.inlier_fraction, abs=1e-12)
    assert icp.track_many(p, []) == []
    assert all(r.status is Status.NO_ESTIMATE for r in icp.track_many(p[:3], inits[:2]))


def test_track_many_stop_equals_a_tracker_configured_with_it(radarsat, radarsat_grid, rng):
    """``track_many(..., grid_tol_factor)`` (medium range's starts) is the batch of a tracker whose
    config has that stop, and the looser stop takes fewer iterations in all."""
    cfg = GridICPConfig(error="point_to_plane", point_weight=0.1, max_iterations=100)
    p, T_true = model_cloud(radarsat, rng, n=800)
    p = p + rng.normal(scale=0.002, size=p.shape)
    inits = [perturbed(T_true, rng, 0.05, 3.0) for _ in range(5)]
    loose = GridICP(cfg.model_copy(update={"grid_tol_factor": 100.0}), radarsat, grid=radarsat_grid)
    icp = GridICP(cfg, radarsat, grid=radarsat_grid)
    got, want = icp.track_many(p, inits, 100.0), loose.track_many(p, inits)
    for a, b in zip(want, got, strict=True):
        assert b.iterations == a.iterations
        np.testing.assert_array_equal(b.T_cam_target, a.T_cam_target)
    assert sum(r.iterations for r in got) < sum(r.iterations for r in icp.track_many(p, inits))


def test_constant_velocity_predictor_is_exact_on_constant_twist(rng):
    w = np.radians([0.5, -1.0, 2.0])  # rad/s
    v = np.array([0.1, -0.05, -0.3])
    R0 = se3.random_rotation(rng)

    def pose(t):
        return se3.make_T(se3.so3_exp(w * t) @ R0, np.array([0.2, 0.1, 10.0]) + v * t)

    pred = ConstantVelocityPredictor()
    assert pred.predict(0.0) is None
    for t in (0.0, 0.5, 1.0, 1.5):
        pred.update(t, pose(t))
    T = pred.predict(2.0)
    assert np.allclose(T, pose(2.0), atol=1e-9)
    assert np.allclose(pred.omega_dps, np.degrees(w))


def test_a_shifted_predictor_keeps_its_velocity():
    """``shift``: the last pose moves by a camera-frame correction; the learnt velocity does not."""
    from algorithms.predictors import ConstantVelocityPredictor

    rng = np.random.default_rng(3)
    p = ConstantVelocityPredictor()
    T0 = se3.make_T(se3.so3_exp(rng.normal(0, 0.1, 3)), rng.normal(0, 1, 3) + np.array([0.0, 0.0, 8.0]))
    T1 = se3.make_T(se3.so3_exp([0.0, 0.02, 0.0]) @ T0[:3, :3], T0[:3, 3] + [0.0, 0.0, -0.5])
    p.update(0.0, T0)
    p.update(0.5, T1)
    v, w = p.v_mps.copy(), p.omega_rps.copy()
    dT = se3.make_T(se3.so3_exp([0.0, 0.03, 0.0]), [0.04, 0.0, 0.0])
    p.shift(dT)
    np.testing.assert_allclose(p.v_mps, v)
    np.testing.assert_allclose(p.omega_rps, w)
    T2 = p.predict(1.0)
    np.testing.assert_allclose(T2[:3, 3], (dT @ T1)[:3, 3] + 0.5 * v, atol=1e-12)
    np.testing.assert_allclose(T2[:3, :3], se3.so3_exp(0.5 * w) @ (dT @ T1)[:3, :3], atol=1e-12)


def test_a_rebased_predictor_follows_the_same_motion_through_another_target_frame():
    """``rebase(T H)``: the motion of a target turning at 2 deg/s, seen through a frame half turned
    about an axis 1 m from the origin (the new origin r = 2 m from the old), is predicted 0.5 s ahead
    to within the constant-velocity model's own second-order error (|omega|^2 r dt^2 / 2 = 0.30 mm);
    keeping the old origin's velocity misses it by about |omega| r dt = 3.5 cm."""
    from algorithms.predictors import ConstantVelocityPredictor

    w, v = np.radians([0.0, 2.0, 0.0]), np.array([0.0, 0.0, -0.2])
    R0 = se3.so3_exp([0.1, 0.2, -0.3])

    def pose(t):
        return se3.make_T(se3.so3_exp(w * t) @ R0, np.array([0.3, 0.1, 8.0]) + v * t)

    H = se3.make_T(se3.so3_exp([0.0, 0.0, np.pi]), [2.0, 0.0, 0.0])  # a half turn about z through x = 1 m
    p = ConstantVelocityPredictor()
    for t in (0.0, 0.5, 1.0):
        p.update(t, pose(t))
    kept = ConstantVelocityPredictor()
    kept.__dict__.update({k: (x.copy() if isinstance(x, np.ndarray) else x) for k, x in p.__dict__.items()})
    kept.shift(pose(1.0) @ H @ se3.invert(pose(1.0)))
    p.rebase(pose(1.0) @ H)
    want = pose(1.5) @ H
    np.testing.assert_allclose(p.omega_rps, w, atol=1e-12)
    np.testing.assert_allclose(p.predict(1.5)[:3, :3], want[:3, :3], atol=1e-12)
    bound = np.linalg.norm(w) ** 2 * 2.0 * 0.5**2 / 2
    assert np.linalg.norm(p.predict(1.5)[:3, 3] - want[:3, 3]) <= bound
    assert np.linalg.norm(kept.predict(1.5)[:3, 3] - want[:3, 3]) > 100 * bound


def test_the_near_phases_apply_below_near_m_of_median_depth():
    """``near_m``: a cloud whose median depth is below it gets the near grid stop and exact passes;
    a farther one the config's own; a caller's grid stop (the starts') is kept either way."""
    from algorithms.tracking import GridICP, GridICPConfig

    cfg = GridICPConfig(near_m=5.0, near_grid_tol_factor=50.0, near_exact_iterations=12, exact_iterations=3)
    icp = GridICP.__new__(GridICP)
    icp.cfg = cfg
    near, far = np.array([[0.0, 0.0, 4.0]] * 3 + [[0.0, 0.0, 9.0]]), np.array([[0.0, 0.0, 6.0]] * 4)
    hi = cfg.max_gate_m
    assert icp._phases(near, None) == (50.0, 12, hi)
    assert icp._phases(far, None) == (cfg.grid_tol_factor, 3, hi)
    assert icp._phases(near, 100.0) == (100.0, 12, hi)
    icp.cfg = cfg.model_copy(update={"near_m": 0.0})
    assert icp._phases(near, None) == (cfg.grid_tol_factor, 3, hi)


def test_the_gate_cap_is_a_fraction_of_the_median_depth():
    """``max_gate_frac``: the gate's cap is that fraction of the cloud's median depth, never below
    ``min_gate_m`` nor above ``max_gate_m``; with ``max_gate_within_m``, only nearer than that."""
    from algorithms.tracking import GridICP, GridICPConfig

    icp = GridICP.__new__(GridICP)
    icp.cfg = GridICPConfig(max_gate_frac=0.005, min_gate_m=0.005, max_gate_m=0.5)
    at = lambda z: np.array([[0.0, 0.0, z]] * 3 + [[0.0, 0.0, 100.0]])  # noqa: E731
    assert icp._phases(at(4.0), None)[2] == pytest.approx(0.02)
    assert icp._phases(at(0.5), None)[2] == pytest.approx(0.005)  # the floor
    assert icp._phases(at(90.0), None)[2] == pytest.approx(0.45)
    icp.cfg = icp.cfg.model_copy(update={"max_gate_m": 0.1})
    assert icp._phases(at(90.0), None)[2] == pytest.approx(0.1)
    icp.cfg = icp.cfg.model_copy(update={"max_gate_within_m": 10.0})  # beyond it, no cap but max_gate_m
    assert icp._phases(at(4.0), None)[2] == pytest.approx(0.02)
    assert icp._phases(at(12.0), None)[2] == pytest.approx(0.1)


def test_a_capped_gate_keeps_a_ghost_patch_out_of_the_fit(radarsat, radarsat_grid):
    """The close-range foil stereo's failure, synthetic: a third of the points (one patch of the
    side facing the camera) 2-6 cm deep along their rays, a disparity error over a patch of foil.
    The adaptive gate over them lets the fit slide towards the patch (measured on
    mv_radarsat_rbar_sun70 at 3.8 m: ICP from the truth ended 2.8 cm / 1.3 deg off, 0.4 cm without
    the bad points); capped at 0.5 % of the depth the fit stays near the truth. Twelve seeded views."""
    from algorithms.tracking import GridICP, GridICPConfig

    base = GridICPConfig(error="point_to_plane", point_weight=0.1, max_iterations=100)
    icps = {f: GridICP(base.model_copy(update={"max_gate_frac": f}), radarsat, grid=radarsat_grid) for f in (0, 0.005)}
    errs = {f: [] for f in icps}
    for seed in range(12):
        rng = np.random.default_rng(seed)
        T = se3.make_T(se3.random_rotation(rng), np.array([0.1, -0.2, 3.0]))
        p = se3.transform_points(T, radarsat.surface_points_m[rng.choice(len(radarsat.surface_points_m), 3000)])
        p = p[np.argsort(p[:, 2])[:600]] + rng.normal(0, 0.002, (600, 3))  # the nearer side
        patch = np.argsort(np.linalg.norm(p - p[rng.integers(len(p))], axis=1))[:200]
        ray = p[patch] / np.linalg.norm(p[patch], axis=1, keepdims=True)
        p[patch] += 0.04 * ray * rng.uniform(0.5, 1.5, (len(patch), 1))
        for f, icp in icps.items():
            errs[f].append(np.linalg.norm(icp.track(p, T).T_cam_target[:3, 3] - T[:3, 3]))
    assert np.median(errs[0.005]) < 0.005
    assert np.median(errs[0]) > 0.01


def test_the_capped_gate_shapes_the_fit_not_the_verdict(radarsat, radarsat_grid, rng):
    """Points with 1.5 cm noise at 3 m: the cap (0.5 % of the depth) keeps most of them out of
    the fit, but the inlier fraction that accepts or rejects the pose is the adaptive gate's, as
    without the cap (capped, close tracks on a few noisy points were rejected and lost)."""
    from algorithms.tracking import GridICP, GridICPConfig

    T = se3.make_T(se3.random_rotation(rng), np.array([0.0, 0.1, 3.0]))
    idx = rng.choice(len(radarsat.surface_points_m), 800, replace=False)
    p = se3.transform_points(T, radarsat.surface_points_m[idx]) + rng.normal(0, 0.015, (800, 3))
    base = GridICPConfig(error="point_to_plane", point_weight=0.1, min_inlier_fraction=0.6)
    capped = GridICP(base.model_copy(update={"max_gate_frac": 0.005}), radarsat, grid=radarsat_grid).track(p, T)
    plain = GridICP(base, radarsat, grid=radarsat_grid).track(p, T)
    assert capped.ok and plain.ok
    assert capped.inlier_fraction > 0.8
    assert capped.inlier_fraction == pytest.approx(plain.inlier_fraction, abs=0.05)
