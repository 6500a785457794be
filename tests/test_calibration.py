"""The calibration workload and the calibrated latency: same work every chunk, ratios that cancel
the machine's speed, and a gate that judges latency only as that ratio."""

import numpy as np
import pandas as pd
import pytest

from harness.calibration import CalibrationWorkload
from metrics.rate import calibrated_latency
from metrics.score import build_scorecard
from results.gate import evaluate, make_baseline
from tests.test_metrics import run_tables


def test_every_chunk_does_identical_work():
    w = CalibrationWorkload(seed=3)
    assert w._chunk() == w._chunk() == CalibrationWorkload(seed=3)._chunk()
    assert w.run_ms() > 0


def test_calibrated_latency_on_frames_with_both_times():
    t = np.array([10.0, 20.0, 30.0, np.nan, 40.0])
    c = np.array([5.0, 5.0, 10.0, 5.0, np.nan])
    assert calibrated_latency(t, c, "p50") == pytest.approx(np.median([2.0, 4.0, 3.0]))
    assert calibrated_latency(t, c, "mean") == pytest.approx(60.0 / 20.0)
    assert np.isnan(calibrated_latency(t, np.full(5, np.nan)))
    with pytest.raises(ValueError, match="known: mean, p50"):
        calibrated_latency(t, c, "p90")


def test_a_slowdown_of_both_cancels(rng):
    t = rng.uniform(5, 50, 100)
    c = rng.uniform(3, 4, 100)
    load = rng.uniform(1, 3, 100)  # a load that changes during the run slows both alike, frame by frame
    assert calibrated_latency(t * load, c * load, "p50") == pytest.approx(calibrated_latency(t, c, "p50"))
    assert calibrated_latency(t * 2.5, c * 2.5) == pytest.approx(calibrated_latency(t, c))  # a slower machine
    # a bimodal run (a few slow acquisition frames): the mean ratio weighs them by their time
    t2 = np.r_[np.full(10, 1000.0), np.full(30, 20.0)]
    assert calibrated_latency(t2, np.full(40, 4.0)) == pytest.approx(t2.mean() / 4.0)


def card(total_ms: float, calibration_ms: float, seed=0):
    frames, T_est, T_true, tim = run_tables(np.random.default_rng(seed))
    n = len(frames)
    tim = pd.DataFrame(
        {
            "frame": np.repeat(np.arange(n), 2),
            "stage": ["total", "calibration"] * n,
            "ms": np.tile([total_ms, calibration_ms], n),
        }
    )
    return build_scorecard("r", frames, T_est, T_true, tim, inputs={"truth.parquet": "abc"})


def test_a_slower_machine_passes_the_gate_and_a_slower_pipeline_fails_it():
    base = make_baseline({"e": card(37.7, 4.0)}, "m1", "s")
    # the same code on a machine 2.5x slower (or loaded): raw latency worse, ratio unchanged
    table, code = evaluate({"e": card(37.7 * 2.5, 4.0 * 2.5)}, base, "m1")
    assert code == 0
    assert "latency.p50_ms[total]" not in set(table["metric"])  # raw wall-clock is not gated
    # the same machine, the pipeline twice as slow: caught by the ratio, on any machine fingerprint
    table, code = evaluate({"e": card(2 * 37.7, 4.0)}, base, "another machine")
    assert code == 1
    worse = table[table["verdict"] == "worse"]
    assert list(worse["metric"]) == ["latency_ratio.mean[total]"]


def test_a_run_without_calibration_has_no_ratio(rng):
    frames, T_est, T_true, tim = run_tables(rng)
    sc = build_scorecard("r", frames, T_est, T_true, tim)
    assert sc.measurements["latency_ratio.mean[total]"].status == "not_applicable"


def test_the_collector_is_off_inside_frames_and_runs_between_them_on_cpythons_schedule(monkeypatch):
    import gc

    from harness.calibration import BetweenFrames, gc_between_frames

    assert gc.isenabled()
    gens = []
    with gc_between_frames() as pause:
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        monkeypatch.setattr(gc, "collect", lambda g=2: gens.append(g) or 0)
        ms = [pause.collect() for _ in range(200)]
        monkeypatch.undo()
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert all(m >= 0 for m in ms)
    assert gens.count(2) == 2 and gens.count(1) == 18 and gens.count(0) == 180
    assert gens[99] == 2 and gens[9] == 1 and gens[0] == 0
    assert isinstance(pause, BetweenFrames)
