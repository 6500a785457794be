"""compare and gate: an unchanged rerun passes, injected noise fails naming the metric, another
metric version is not comparable; and the same end to end through ``proxbench gate``."""

import json

import numpy as np
import pytest
import yaml

from algorithms.config import VARIANTS_DIR
from harness.cli import main
from harness.core import se3
from metrics.score import build_scorecard
from results.compare import compare, matches, regressions
from results.gate import evaluate, make_baseline
from tests.test_metrics import run_tables


def card(rng_seed=0, noise_m=0.0, inputs=None):
    rng = np.random.default_rng(rng_seed)
    frames, T_est, T_true, tim = run_tables(rng)
    T_est = T_est + 0.0
    g = np.random.default_rng(99)
    T_est = np.stack(
        [se3.make_T(se3.so3_exp(g.normal(size=3) * 1e-4), g.normal(size=3) * (1e-3 + noise_m)) @ T for T in T_true]
    )
    return build_scorecard("r", frames, T_est, T_true, tim, inputs=inputs or {"truth.parquet": "abc"})


def test_glob_matching_treats_brackets_literally():
    assert matches("t_err_m.p50[20-10 m]", "t_err_m.p50*")
    assert matches("latency.p50_ms[total]", "latency.p50_ms[total]")
    assert not matches("latency.p50_msX", "latency.p50_ms[total]")


def test_unchanged_rerun_passes():
    base = make_baseline({"e": card()}, "m1", "s")
    table, code = evaluate({"e": card()}, base, "m1")
    assert code == 0 and set(table["verdict"]) <= {"within noise", "not applicable"}


def test_injected_noise_fails_naming_the_metric():
    base = make_baseline({"e": card()}, "m1", "s")
    table, code = evaluate({"e": card(noise_m=0.05)}, base, "m1")
    assert code == 1
    worse = set(table.loc[table["verdict"] == "worse", "metric"])
    assert any(m.startswith("t_err_m.p50") for m in worse)


def test_metric_version_change_is_not_comparable_not_a_regression():
    a, b = card(), card(noise_m=0.05)
    b.metric_version = a.metric_version + 1
    t = compare(a, b)
    assert set(t["verdict"]) == {"not comparable"} and "metric version" in t.attrs["not_comparable_reason"]
    table, code = evaluate({"e": b}, make_baseline({"e": a}, "m1", "s"), "m1")
    assert not len(regressions(table))  # nothing is called worse ...
    assert code == 1 and table.attrs["nothing_compared"] == ["e"]  # ... but a gate that compared nothing fails


def test_other_inputs_and_other_machines():
    t = compare(card(), card(inputs={"truth.parquet": "other"}))
    assert set(t["verdict"]) == {"not comparable"}
    t = compare(card(), card(), same_machine=False)
    raw = t[t["metric"].str.startswith(("latency.", "rate."))]
    assert len(raw) and set(raw["verdict"]) == {"not comparable"}  # raw rates only on the same machine
    ratio = t[t["metric"].str.startswith("latency_ratio.")]
    assert len(ratio) and "not comparable" not in set(ratio["verdict"])  # the calibrated ratio on any machine


def test_missing_entry_fails():
    base = make_baseline({"e": card(), "f": card()}, "m1", "s")
    _, code = evaluate({"e": card()}, base, "m1")
    assert code == 1


@pytest.mark.render
@pytest.mark.slow
def test_gate_command_end_to_end(tmp_path, capsys):
    over = {"frames": 10, "rig": {"width_px": 320, "height_px": 240}, "render": {"spp": 2}}
    suite = {
        "name": "tiny",
        "entries": {"short": {"scenario": "short_capture", "variant": "default", "overrides": over}},
    }
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(suite))
    noisy = json.loads(json.dumps(suite))
    noisy["entries"]["short"]["variant"] = str(tmp_path / "noisy.yaml")
    (tmp_path / "noisy.yaml").write_text("name: noisy\nfault_injection: {pose_noise_m: 0.05, pose_noise_deg: 3}\n")
    (tmp_path / "noisy_suite.yaml").write_text(yaml.safe_dump(noisy))
    common = ["--baseline", str(tmp_path / "b.json"), "--cache", str(tmp_path / "c"), "--runs", str(tmp_path / "r")]
    assert main(["gate", "--suite", str(tmp_path / "tiny.yaml"), *common, "--update-baseline"]) == 0
    assert main(["gate", "--suite", str(tmp_path / "tiny.yaml"), *common]) == 0
    assert "gate: pass" in capsys.readouterr().out
    assert main(["gate", "--suite", str(tmp_path / "noisy_suite.yaml"), *common]) == 1
    out = capsys.readouterr().out
    assert "REGRESSION short: t_err_m.p50" in out or "REGRESSION short: r_err_deg.p50" in out
    # a per-frame busy wait twice as long as the frame's work (3x its time): the calibrated latency
    # catches it. One seed of 10 frames resolves no finer: a 2x fault measured 1.66x-1.93x over six
    # runs against the 1.5x tolerance (the machine's speed drifts between runs and the calibration
    # follows it only partly); benchmarks/gate_latency.py measures the gate's sensitivity to 2x
    slow = json.loads(json.dumps(suite))
    slow["entries"]["short"]["variant"] = str(tmp_path / "slow.yaml")
    v = yaml.safe_load((VARIANTS_DIR / "default.yaml").read_text()) | {"name": "default-slow"}
    (tmp_path / "slow.yaml").write_text(yaml.safe_dump(v | {"fault_injection": {"delay_factor": 3.0}}))
    (tmp_path / "slow_suite.yaml").write_text(yaml.safe_dump(slow))
    assert main(["gate", "--suite", str(tmp_path / "slow_suite.yaml"), *common]) == 1
    out = capsys.readouterr().out
    assert "REGRESSION short: latency_ratio.mean[total] worse" in out
    assert "latency short: frame p50" in out and "calibration p50" in out


def test_a_floor_fails_the_gate_although_the_baseline_has_the_same_bad_value():
    bad = card(noise_m=0.5)
    base = make_baseline({"e": bad}, "m1", "s")
    _, code = evaluate({"e": card(noise_m=0.5)}, base, "m1")
    assert code == 0  # unchanged against its own baseline
    floors = {"e": {"requirement.fraction[20-10 m]": {"min": 0.9}, "flipped_frames": {"max": 0}}}
    table, code = evaluate({"e": card(noise_m=0.5)}, base, "m1", floors)
    assert code == 1
    below = table[table["verdict"] == "below floor"]
    assert list(below["metric"]) == ["requirement.fraction[20-10 m]"]
    assert set(table.loc[table["metric"] == "flipped_frames", "verdict"]) >= {"meets floor"}
    with pytest.raises(ValueError, match="min"):
        evaluate({"e": card()}, base, "m1", {"e": {"flipped_frames": {"at_most": 0}}})


def test_nothing_compared_fails():
    base = make_baseline({"e": card()}, "m1", "s")
    table, code = evaluate({"e": card(inputs={"truth.parquet": "changed"})}, base, "m1")
    assert code == 1 and table.attrs["nothing_compared"] == ["e"]
    _, code = evaluate({"e": card()}, {"entries": {}}, "m1")
    assert code == 1


def test_truths_equal_but_for_the_last_bits_are_the_same_truth():
    """Truth computed on another CPU differs in the last bits (and in the sign of a zero): the runs
    are still ranked against each other; a truth that moved by a micrometre is not the same."""
    import pandas as pd

    from harness.core.fileio import TRUTH_DIGEST, same_truth, truth_digest

    rng = np.random.default_rng(3)
    T = [[*rng.normal(size=16), 0.0] for _ in range(5)]
    df = pd.DataFrame({"frame": range(5), "t_s": rng.uniform(0, 9, 5), "T": T, "eclipse": [False] * 5})
    other = df.copy()
    other["t_s"] = np.nextafter(df["t_s"].to_numpy(), 10.0)
    other["T"] = [[*np.nextafter(np.asarray(t[:-1]), 5.0), -0.0] for t in T]
    moved = df.copy()
    moved["t_s"] = df["t_s"] + 2e-6
    a, b, c = ({TRUTH_DIGEST: truth_digest(d), "truth.parquet": str(i)} for i, d in enumerate((df, other, moved)))
    assert same_truth(a, b) and not same_truth(a, c)
    assert compare(card(inputs=a), card(inputs=b))["verdict"].ne("not comparable").all()
    assert (compare(card(inputs=a), card(inputs=c))["verdict"] == "not comparable").all()
    # cards from before the digest fall back to the exact hash
    assert not same_truth({"truth.parquet": "x"}, b) and same_truth({"truth.parquet": "1"}, b)
