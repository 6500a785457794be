"""Issue 12, the plan: sweep specs, designs, seeds, invalid samples kept with their reason."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.cli import main
from scenarios.library import SpecError
from scenarios.sweep import SweepSpec, plan

BASE = {"name": "t", "scenarios": ["medium_approach"], "overrides": {"frames": 2}}


def _spec(**over) -> SweepSpec:
    return SweepSpec.model_validate(BASE | over)


def test_latin_hypercube_is_stratified_and_seeded():
    spec = _spec(
        samples=20,
        dispersions=[
            {"path": "lighting.sun_phase_deg", "dist": {"kind": "uniform", "low": 0, "high": 100}},
            {"path": "sensor.read_noise_e", "dist": {"kind": "uniform", "low": 0, "high": 10}},
        ],
    )
    t = plan(spec)
    assert len(t) == 20 and set(t["status"]) == {"valid"}
    for col, width in (("lighting.sun_phase_deg", 100), ("sensor.read_noise_e", 10)):
        bins = np.floor(t[col].to_numpy() / width * 20).astype(int)
        assert sorted(bins) == list(range(20)), col  # one sample in each of the 20 strata
    assert t["seed"].nunique() == 20 and t["sample_id"].nunique() == 20
    pd.testing.assert_frame_equal(t, plan(spec))  # the same spec, the same plan
    assert not plan(_spec(**(spec.model_dump() | {"seed": 9}))).equals(t)


def test_factorial_and_choice_and_truncated_normal():
    spec = _spec(
        design="factorial",
        variants=["default", "seed"],
        dispersions=[
            {"path": "target.mockup", "dist": {"kind": "choice", "values": ["radarsat", "cubesat"]}},
            {"path": "trajectory.axis", "dist": {"kind": "values", "values": ["vbar", "rbar", "interface"]}},
        ],
    )
    t = plan(spec)
    assert len(t) == 2 * 2 * 3 and t.groupby("variant").size().tolist() == [6, 6]
    s = _spec(
        samples=200,
        design="sobol",
        dispersions=[
            {"path": "sensor.read_noise_e", "dist": {"kind": "truncnormal", "mean": 5, "std": 3, "low": 1, "high": 8}}
        ],
    )
    v = plan(s)["sensor.read_noise_e"].to_numpy()
    assert v.min() >= 1 and v.max() <= 8 and abs(np.median(v) - 4.8) < 0.5


def test_an_invalid_sample_is_kept_with_its_reason():
    spec = _spec(
        samples=10, dispersions=[{"path": "rig.hfov_deg", "dist": {"kind": "uniform", "low": 100, "high": 250}}]
    )
    t = plan(spec)
    bad = t[t["status"] == "invalid"]
    assert 0 < len(bad) < 10 and len(t) == 10
    assert all("rig.hfov_deg" in r for r in bad["reason"])


@pytest.mark.parametrize(
    "over,expected",
    [
        (
            {"dispersions": [{"path": "lighting.sun_phaze_deg", "dist": {"kind": "uniform", "low": 0, "high": 1}}]},
            "no scenario field 'lighting.sun_phaze_deg'",
        ),
        (
            {"dispersions": [{"path": "rig.hfov_deg", "dist": {"kind": "uniform", "low": 5, "high": 1}}]},
            "high must exceed low",
        ),
        (
            {
                "design": "factorial",
                "dispersions": [{"path": "rig.hfov_deg", "dist": {"kind": "uniform", "low": 1, "high": 5}}],
            },
            "factorial design needs",
        ),
        ({"samples": 0}, "samples"),
        ({"colour": "red"}, "unknown key"),
    ],
)
def test_bad_sweep_specs_are_one_line(tmp_path, capsys, over, expected):
    import yaml

    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(BASE | over))
    assert main(["sweep", "plan", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    with pytest.raises(SpecError):
        from scenarios.sweep import load_sweep

        load_sweep(f)


def test_sweep_plan_command_writes_the_table(tmp_path, capsys):
    out = tmp_path / "sw"
    smoke = Path(__file__).resolve().parents[1] / "scenarios" / "sweeps" / "smoke.yaml"
    assert main(["sweep", "plan", str(smoke), "--out", str(out)]) == 0
    t = pd.read_parquet(out / "samples.parquet")
    assert len(t) == 4 and (out / "sweep.json").is_file()
    assert "sweep smoke: 4 samples" in capsys.readouterr().out
