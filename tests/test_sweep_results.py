"""Issue 12, the results side: summary, sensitivity (Spearman, Kruskal, Sobol), query over a sweep
folder and the sweep report, on synthetic sweeps in the real layout (no render)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from harness.cli import main
from metrics.sensitivity import binned_rate, sobol_first_order, spearman_ci
from results.sweep import format_summary, load_results, sensitivity, sobol_table, summary
from scenarios.sweep import SweepSpec, saltelli_problem, unit_points
from tests.sweep_fixtures import synthetic_sweep

SPEC = {
    "name": "syn",
    "scenarios": ["medium_approach"],
    "samples": 120,
    "seed": 3,
    "dispersions": [
        {"path": "lighting.sun_phase_deg", "dist": {"kind": "uniform", "low": 0, "high": 170}},
        {"path": "lighting.sun_elevation_deg", "dist": {"kind": "uniform", "low": 0, "high": 70}},
        {"path": "sensor.read_noise_e", "dist": {"kind": "truncnormal", "mean": 5, "std": 3, "low": 1, "high": 20}},
        {"path": "target.mockup", "dist": {"kind": "choice", "values": ["radarsat", "comms", "cubesat"]}},
    ],
}


def _phase_driven(table, rng):
    """The error depends on the Sun phase only (plus noise)."""
    return 0.3 + 0.01 * table["lighting.sun_phase_deg"].to_numpy() + rng.normal(0, 0.1, len(table))


def test_the_parameter_that_drives_the_error_ranks_first_with_an_interval_excluding_zero(tmp_path):
    res = synthetic_sweep(tmp_path / "sw", SweepSpec.model_validate(SPEC), _phase_driven)
    sens = sensitivity(res, [d["path"] for d in SPEC["dispersions"]])
    top = sens[sens["metric"] == "speed2019.mean"].iloc[0]
    assert top["parameter"] == "lighting.sun_phase_deg" and top["low"] > 0
    others = sens[(sens["metric"] == "speed2019.mean") & (sens["kind"] == "spearman")].iloc[1:]
    assert (others["low"] < 0).all() and (others["high"] > 0).all()  # the others' intervals hold 0
    mockup = sens[(sens["metric"] == "speed2019.mean") & (sens["parameter"] == "target.mockup")].iloc[0]
    assert mockup["kind"] == "kruskal eps2" and mockup["p"] > 0.01


def test_spearman_interval_covers_the_population_value(rng):
    """Bivariate normal with r = 0.6: Spearman's population value is (6/pi) asin(r/2)."""
    rho_true = 6 / np.pi * np.arcsin(0.3)
    hits = 0
    for _ in range(200):
        x = rng.normal(size=80)
        y = 0.6 * x + 0.8 * rng.normal(size=80)
        _, lo, hi, _ = spearman_ci(x, y)
        hits += lo <= rho_true <= hi
    assert 0.9 <= hits / 200 <= 0.99


def ishigami(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_sobol_first_order_indices_of_the_ishigami_function_match_the_analytic_values():
    """Ishigami & Homma (1990), a = 7, b = 0.1: S1 = 0.3139, 0.4424, 0 (Saltelli et al. 2008, 4.5)."""
    spec = SweepSpec.model_validate(
        {
            "name": "ishigami",
            "scenarios": ["medium_approach"],
            "design": "saltelli",
            "samples": 4096,
            "dispersions": [
                {"path": p, "dist": {"kind": "uniform", "low": -np.pi, "high": np.pi}}
                for p in ("lighting.sun_phase_deg", "lighting.sun_elevation_deg", "sensor.read_noise_e")
            ],
        }
    )
    u = unit_points(spec, spec.samples, np.random.default_rng(spec.seed))
    assert u.shape == (4096 * 5, 3)
    x = -np.pi + 2 * np.pi * u
    s = sobol_first_order(saltelli_problem(spec), ishigami(x))
    np.testing.assert_allclose(s["S1"], [0.3139, 0.4424, 0.0], atol=0.05)


def test_sobol_table_of_a_saltelli_sweep(tmp_path):
    spec = SweepSpec.model_validate(
        SPEC | {"design": "saltelli", "samples": 64, "dispersions": SPEC["dispersions"][:2]}
    )
    res = synthetic_sweep(tmp_path / "sw", spec, _phase_driven)
    assert len(res) == 64 * 4
    _, meta = load_results(tmp_path / "sw")
    t = sobol_table(res, meta)
    row = t[t["metric"] == "speed2019.mean"].set_index("parameter")
    assert row.loc["lighting.sun_phase_deg", "S1"] > 0.7 and abs(row.loc["lighting.sun_elevation_deg", "S1"]) < 0.1


def test_summary_counts_failed_and_not_applicable_apart_and_gives_wilson_rates(tmp_path):
    res = synthetic_sweep(tmp_path / "sw", SweepSpec.model_validate(SPEC), _phase_driven)
    t = summary(res)
    far = t[(t["band"] == "20-10 m") & (t["quantity"] == "t_err_m.p50")].iloc[0]
    assert far["failed"] == 1 and far["samples"] == 120
    near = t[(t["band"] == "0.5-0.2 m") & (t["quantity"] == "t_err_m.p50")].iloc[0]
    assert near["samples"] == 118  # two not applicable: left out, not failed
    assert far["low"] <= far["median"] <= far["high"]
    rate = t[(t["band"] == "10-5 m") & (t["quantity"] == "requirement.pass")].iloc[0]
    assert rate["rate"] == pytest.approx((res["t_err_pct.p50[10-5 m]"] < 1).mean())
    assert rate["low"] < rate["rate"] < rate["high"]
    assert "rate" in format_summary(t) and "Wilson" in format_summary(t)


def test_binned_rate_one_and_two_parameters(tmp_path):
    res = synthetic_sweep(tmp_path / "sw", SweepSpec.model_validate(SPEC), _phase_driven)
    res["fail"] = res["gross_error_frames"] > 0
    one = binned_rate(res, "fail", "lighting.sun_phase_deg", bins=4)
    assert one["samples"].sum() == len(res) and one["rate"].is_monotonic_increasing
    two = binned_rate(res, "fail", "lighting.sun_phase_deg", "target.mockup", bins=4)
    assert two["samples"].sum() == len(res) and set(two["target.mockup"]) == {"radarsat", "comms", "cubesat"}


def test_sweep_summary_query_and_report_commands(tmp_path, capsys):
    from tests.test_report import CHROMIUM, open_in_chromium

    synthetic_sweep(tmp_path / "sw", SweepSpec.model_validate(SPEC), _phase_driven)
    assert main(["sweep", "summary", str(tmp_path / "sw")]) == 0
    out = capsys.readouterr().out
    assert "medium_approach / default" in out and "lighting.sun_phase_deg rho +" in out
    sql = "SELECT count(*) AS n, count(DISTINCT sample_id) AS s FROM frames JOIN samples USING (sample_id)"
    assert main(["query", sql, "--runs", str(tmp_path / "sw")]) == 0
    assert re.search(r"│\s+2400 │\s+120 │", capsys.readouterr().out)
    assert main(["report", str(tmp_path / "sw"), "-o", str(tmp_path / "sweep.html")]) == 0
    page = (tmp_path / "sweep.html").read_text()
    n_figs = len(re.findall(r'<img class="fig"', page))
    assert n_figs == 3 and "Worst samples" in page
    if CHROMIUM:
        dom, console = open_in_chromium(tmp_path / "sweep.html")
        assert not console, console
        m = re.search(r'data-figures="(\d+)/(\d+)"', dom)
        assert m and m.group(1) == m.group(2) == str(n_figs)
    refused = {
        "DROP TABLE samples": "one SELECT statement only",
        "SELECT * FROM read_csv('/etc/passwd')": "reads only the views samples, frames",
    }
    for bad, why in refused.items():
        assert main(["query", bad, "--runs", str(tmp_path / "sw")]) == 2
        assert why in capsys.readouterr().err
    # not a sweep folder: one line, exit 2
    assert main(["sweep", "summary", str(tmp_path)]) == 2
    assert "is not a sweep folder" in capsys.readouterr().err
