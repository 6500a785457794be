"""metrics: evo cross-checks, hand-computed SPEED/ADD/ADI, perfect and biased scorecards, and that
failed frames are counted, never dropped."""

import importlib.util

import numpy as np
import pandas as pd
import pytest

from harness.core import se3
from metrics import speed, trajectory
from metrics.score import build_scorecard
from metrics.scorecard import METRIC_VERSION, Scorecard


def trajectory_pair(rng, n=60, noise=0.01):
    T_true = np.stack(
        [se3.make_T(se3.so3_exp(rng.normal(size=3) * 0.3), [0.1 * k, 0.2, 10 - 0.1 * k]) for k in range(n)]
    )
    T_est = np.stack(
        [se3.make_T(se3.so3_exp(rng.normal(size=3) * noise), rng.normal(size=3) * noise) @ T for T in T_true]
    )
    return T_est, T_true


@pytest.mark.skipif(importlib.util.find_spec("evo") is None, reason="evo (test-only dependency) not installed")
def test_ape_and_rpe_equal_evo(rng):
    from evo.core import metrics as em
    from evo.core.trajectory import PosePath3D

    T_est, T_true = trajectory_pair(rng)
    ref, est = PosePath3D(poses_se3=list(T_true)), PosePath3D(poses_se3=list(T_est))
    for relation, ours in (
        (em.PoseRelation.translation_part, trajectory.ape_translation_m),
        (em.PoseRelation.rotation_angle_deg, trajectory.ape_rotation_deg),
    ):
        ape = em.APE(relation)
        ape.process_data((ref, est))
        assert np.allclose(ape.error, ours(T_est, T_true), atol=1e-9, rtol=0)
    for relation, ours in (
        (em.PoseRelation.translation_part, trajectory.rpe_translation_m),
        (em.PoseRelation.rotation_angle_deg, trajectory.rpe_rotation_deg),
    ):
        rpe = em.RPE(relation, delta=1, delta_unit=em.Unit.frames, all_pairs=False)
        rpe.process_data((ref, est))
        assert np.allclose(rpe.error, ours(T_est, T_true), atol=1e-9, rtol=0)


def test_se3_alignment_removes_a_rigid_offset(rng):
    _, T_true = trajectory_pair(rng)
    G = se3.make_T(se3.so3_exp([0.1, -0.2, 0.05]), [0.3, -0.1, 0.2])
    T_est = G @ T_true
    assert trajectory.ape_translation_m(T_est, T_true).max() > 0.1
    assert trajectory.ape_translation_m(T_est, T_true, align="se3").max() < 1e-9


def test_speed_scores_by_hand():
    T_true = se3.make_T(np.eye(3), [0, 0, 10.0])
    T_est = se3.make_T(se3.so3_exp([0, np.radians(2.0), 0]), [0.1, 0, 10.0])
    assert np.isclose(speed.speed_score_2019(T_est[None], T_true[None])[0], np.radians(2.0) + 0.01)
    assert np.isclose(speed.speed_score_2021(T_est[None], T_true[None])[0], np.radians(2.0) + 0.01)
    tiny = se3.make_T(se3.so3_exp([0, np.radians(0.1), 0]), [0.01, 0, 10.0])  # both below the clamps
    assert speed.speed_score_2021(tiny[None], T_true[None])[0] == 0.0
    assert speed.speed_score_2019(tiny[None], T_true[None])[0] > 0


def test_add_and_adi_by_hand():
    pts = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    T_true = np.eye(4)
    T_shift = se3.make_T(np.eye(3), [0.0, 0.3, 0.4])
    assert np.isclose(speed.add(T_shift[None], T_true[None], pts)[0], 0.5)
    flip = se3.make_T(se3.so3_exp([0, 0, np.pi]), np.zeros(3))  # swaps the two points
    assert np.isclose(speed.add(flip[None], T_true[None], pts)[0], 2.0)
    assert np.isclose(speed.adi(flip[None], T_true[None], pts)[0], 0.0)
    sym = np.stack([np.eye(4), flip])
    assert np.isclose(speed.adi(flip[None], T_true[None], pts, sym)[0], 0.0)


def run_tables(rng, n=40, bias=None, drop=()):
    t_s = np.arange(n) * 0.5
    rng_m = np.linspace(20, 0.2, n)
    T_true = np.stack([se3.make_T(se3.so3_exp(rng.normal(size=3)), [0, 0, r]) for r in rng_m])
    T_est = T_true.copy() if bias is None else np.stack([bias @ T for T in T_true])  # a camera-frame bias
    status = np.array(["ok"] * n, dtype=object)
    for i, s in drop:
        status[i] = s
        T_est[i] = np.nan
    modes = np.where(
        rng_m > 2.5, "mr_track", np.where(rng_m > 1.6, "overlap", np.where(rng_m > 0.25, "sr_track", "contact"))
    )
    frames = pd.DataFrame({"frame": np.arange(n), "t_s": t_s, "status": status, "mode": modes, "range_m": rng_m})
    timings = pd.DataFrame(
        {
            "frame": np.repeat(np.arange(n), 2),
            "stage": ["medium.stereo.edges", "total"] * n,
            "ms": np.tile([30.0, 60.0], n),
        }
    )
    return frames, T_est, T_true, timings


def test_truth_as_estimate_gives_a_perfect_scorecard(rng):
    frames, T_est, T_true, tim = run_tables(rng)
    sc = build_scorecard("r", frames, T_est, T_true, tim, np.random.default_rng(0).normal(size=(100, 3)))
    assert sc.value("availability") == 1.0
    for name, m in sc.measurements.items():
        if name.startswith(("t_err", "r_err", "speed", "ape", "rpe", "add")) and m.status == "ok":
            assert m.value == pytest.approx(0.0, abs=1e-6), name
        if name.startswith("requirement.pass"):
            assert m.value == 1.0 or m.status == "not_applicable", name
    assert sc.value("false_acquisitions") == 0 and sc.value("divergences") == 0 and sc.value("track_losses") == 0
    assert sc.value("contact.out_of_envelope") == 0.0
    assert sc.metric_version == METRIC_VERSION


def test_constant_bias_is_reported_exactly(rng):
    bias = se3.make_T(np.eye(3), [0.0, 0.0, 0.02])  # 2 cm along the optical axis, every frame
    frames, T_est, T_true, tim = run_tables(rng, bias=bias)
    sc = build_scorecard("r", frames, T_est, T_true, tim)
    assert sc.value("ape_t.rmse") == pytest.approx(0.02, abs=1e-12)
    assert sc.value("t_err_m.p50[20-10 m]") == pytest.approx(0.02, abs=1e-12)
    assert sc.value("rpe_t.rmse") == pytest.approx(0.0, abs=1e-12)


def test_missing_and_failed_frames_are_counted(rng):
    drop = [(0, "no_estimate"), (1, "no_estimate"), (10, "lost"), (11, "rejected"), (20, "no_estimate")]
    frames, T_est, T_true, tim = run_tables(rng, drop=drop)
    sc = build_scorecard("r", frames, T_est, T_true, tim)
    assert sc.value("frames") == 40
    assert sc.value("count.no_estimate") == 3 and sc.value("count.lost") == 1 and sc.value("count.rejected") == 1
    assert sc.value("count.ok") == 35 and sc.value("availability") == pytest.approx(35 / 40)
    assert sc.value("time_to_first_pose_s") == pytest.approx(1.0)
    assert sc.value("track_losses") == 1 and sc.value("reacquisition_s.mean") == pytest.approx(1.0)
    # frames without a pose count against the requirement, not out of it
    assert sc.value("requirement.fraction[20-10 m]") < 1.0


def test_a_band_never_entered_is_not_applicable_and_no_pose_at_all_is_failed(rng):
    frames, T_est, T_true, tim = run_tables(rng, n=10)
    frames["range_m"] = 15.0
    T_est[:] = np.nan
    frames["status"] = "no_estimate"
    sc = build_scorecard("r", frames, T_est, T_true, tim)
    assert sc.measurements["t_err_m.p50[1-0.5 m]"].status == "not_applicable"
    assert sc.measurements["t_err_m.p50[20-10 m]"].status == "failed"
    assert sc.measurements["ape_t.rmse"].status == "failed"


def test_scorecard_json_round_trip(rng):
    frames, T_est, T_true, tim = run_tables(rng)
    sc = build_scorecard("r", frames, T_est, T_true, tim)
    back = Scorecard.from_json(sc.to_json())
    assert back.measurements == sc.measurements and back.run_id == "r"


def test_bootstrap_ci_covers_the_true_median(rng):
    from metrics.aggregate import bootstrap_ci

    hits = 0
    for k in range(100):
        x = rng.normal(3.0, 1.0, 60)
        _, lo, hi = bootstrap_ci(x, rng=np.random.default_rng(k), n_boot=500)
        hits += lo <= 3.0 <= hi
    assert 88 <= hits <= 99  # a 95 % interval, within sampling error over 100 trials


def test_aggregate_counts_failed_runs_and_drops_not_applicable():
    from metrics.aggregate import aggregate

    rows = [{"scenario": "s", "variant": "v", "metric": "m", "value": float(k), "status": "ok"} for k in range(9)]
    rows += [
        {"scenario": "s", "variant": "v", "metric": "m", "value": None, "status": "failed"},
        {"scenario": "s", "variant": "v", "metric": "m", "value": None, "status": "not_applicable"},
    ]
    a = aggregate(pd.DataFrame(rows)).iloc[0]
    assert a["runs"] == 10 and a["failed"] == 1 and a["p50"] == 4.0
    assert a["median_ci_low"] <= 4.0 <= a["median_ci_high"]


def test_a_half_turned_pose_is_flipped_and_small_in_adi(rng):
    from harness.core import se3

    frames, T_est, T_true, tim = run_tables(rng)
    half = se3.make_T(se3.so3_exp(np.array([0.0, np.pi, 0.0])), np.zeros(3))
    T_est = T_est.copy()
    T_est[:5] = T_true[:5] @ half  # the first five (20-18 m) turned half round about the target's y
    pts = rng.normal(size=(400, 3)) * [2.0, 0.2, 2.0]  # a flat, nearly symmetric target
    pts = np.vstack([pts, pts * [-1, 1, -1]])  # exactly symmetric under the half turn
    sc = build_scorecard("r", frames, T_est, T_true, tim, pts)
    assert sc.value("flipped_frames") == 5 and sc.value("flipped_frames[20-10 m]") == 5
    assert sc.value("flipped_frames[10-5 m]") == 0
    assert sc.value("adi.mean") < 0.05 * sc.value("add.mean")  # ADI forgives the symmetry, ADD does not


def test_measurements_carry_their_qualifiers_as_fields(rng):
    """Issue 11: the band, stage, statistic and phase are fields (and columns), composed into the
    display name, never parsed back out of it."""
    from metrics.scorecard import Key, Scorecard

    frames, T_est, T_true, tim = run_tables(rng)
    card = build_scorecard("r", frames, T_est, T_true, tim)
    m = card.measurements["t_err_m.p50[20-10 m]"]
    assert (m.quantity, m.statistic, m.band, m.stage, m.phase) == ("t_err_m", "p50", "20-10 m", "", "")
    lat = card.measurements["latency.p50_ms[total]"]
    assert (lat.quantity, lat.statistic, lat.stage) == ("latency", "p50_ms", "total")
    back = Scorecard.from_json(card.to_json())
    assert back.measurements == card.measurements
    assert Key("rate", "deadline_miss_fraction", phase="short").name == "rate.deadline_miss_fraction[short]"


def test_mssd_by_hand_and_with_a_symmetry(rng):
    pts = rng.normal(size=(200, 3))
    T = se3.make_T(se3.random_rotation(rng), [0.1, -0.2, 5.0])
    assert speed.mssd(T[None], T[None], pts)[0] == 0.0
    shifted = se3.make_T(np.eye(3), [0.03, 0.0, 0.0]) @ T
    assert speed.mssd(shifted[None], T[None], pts)[0] == pytest.approx(0.03, abs=1e-12)
    half = se3.make_T(se3.so3_exp([0.0, 0.0, np.pi]), np.zeros(3))  # a 180 deg turn about z
    turned = T @ half
    assert speed.mssd(turned[None], T[None], pts)[0] > 0.5  # the largest point error, not the mean
    assert speed.mssd(turned[None], T[None], pts, np.stack([np.eye(4), half]))[0] == pytest.approx(0.0, abs=1e-12)
    assert speed.mssd(turned[None], T[None], pts)[0] >= speed.add(turned[None], T[None], pts)[0]


def test_adi_equals_brute_force_nearest_points(rng):
    """The one-tree ADI against the definition: every truth-posed point's nearest estimate-posed point."""
    pts = rng.normal(size=(300, 3))
    T_true = np.stack([se3.make_T(se3.so3_exp(rng.normal(size=3)), rng.normal(size=3) * 5) for _ in range(6)])
    T_est = np.stack([se3.make_T(se3.so3_exp(0.3 * rng.normal(size=3)), rng.normal(size=3) * 0.1) @ T for T in T_true])
    T_est[2] = np.nan
    pe = np.einsum("nij,kj->nki", T_est[:, :3, :3], pts) + T_est[:, None, :3, 3]
    pt = np.einsum("nij,kj->nki", T_true[:, :3, :3], pts) + T_true[:, None, :3, 3]
    ref = np.linalg.norm(pt[:, :, None, :] - pe[:, None, :, :], axis=-1).min(axis=-1).mean(axis=-1)
    got = speed.adi(T_est, T_true, pts)
    assert np.isnan(got[2]) and np.allclose(np.delete(got, 2), np.delete(ref, 2), rtol=0, atol=1e-12)
