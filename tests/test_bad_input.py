"""Bad input: one line naming the field and the problem, exit code 2, no traceback, nothing written."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.docs import with_field

ROOT = Path(__file__).resolve().parents[1]
BASE = {
    "name": "bad",
    "duration_s": 10,
    "trajectory": {"kind": "approach", "axis": "vbar", "range_start_m": 20, "range_end_m": 10},
}


def _with(path: tuple, value) -> dict:
    return with_field(BASE, path, value)


CASES = {
    "unknown_key": (_with(("rig", "colour"), "red"), [], "rig.colour: unknown key"),
    "negative_range": (_with(("trajectory", "range_start_m"), -5), [], "trajectory.range_start_m: "),
    "fov_180": (_with(("rig", "hfov_deg"), 180), [], "rig.hfov_deg: "),
    "unknown_mockup": (_with(("target", "mockup"), "hubble"), [], "target.mockup: unknown mockup 'hubble'"),
    "unknown_mockup_param": (_with(("target", "params"), {"wingspan": 3}), [], "target.params.wingspan: unknown key"),
    "enters_target": (_with(("trajectory", "range_end_m"), 0.3), [], "trajectory: a camera"),
    "zero_frames_option": (BASE, ["--frames", "0"], "frames: must be at least 1"),
    "zero_frames_spec": (_with(("frames",), 0), [], "frames: "),
    "missing_trajectory": ({"name": "x", "duration_s": 5}, [], "trajectory: required field is missing"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input(case, tmp_path):
    spec, extra, expected = CASES[case]
    f = tmp_path / "spec.yaml"
    f.write_text(yaml.safe_dump(spec))
    cache, out = tmp_path / "cache", tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "harness.cli", "render", str(f), "--cache", str(cache), "--out", str(out), *extra],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: " + expected), lines[0]
    assert "Traceback" not in proc.stderr
    assert not cache.exists() and not out.exists()


def test_unknown_scenario_name():
    proc = subprocess.run(
        [sys.executable, "-m", "harness.cli", "render", "no_such_scenario"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "unknown scenario 'no_such_scenario' (known: " in proc.stderr


def test_scenarios_list_and_show():
    out = subprocess.run(
        [sys.executable, "-m", "harness.cli", "scenarios", "list"], capture_output=True, text=True, cwd=ROOT, check=True
    ).stdout
    for name in (
        "medium_approach",
        "short_capture",
        "full_approach",
        "tumbling_hold",
        "eclipse_transition",
        "sun_glare",
    ):
        assert name in out
    shown = subprocess.run(
        [sys.executable, "-m", "harness.cli", "scenarios", "show", "short_capture"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    ).stdout
    spec = yaml.safe_load(shown)
    assert spec["trajectory"]["range_end_m"] == 0.2 and spec["sensor"]["bit_depth"] == 12


def test_out_folder_that_is_not_a_sequence_is_kept(tmp_path):
    out = tmp_path / "precious"
    out.mkdir()
    (out / "thesis.txt").write_text("keep me")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "render",
            "medium_approach",
            "--frames",
            "1",
            "--resolution",
            "32x24",
            "--spp",
            "1",
            "--cache",
            str(tmp_path / "cache"),
            "--out",
            str(out),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 2 and "is not a proxbench sequence" in proc.stderr
    assert (out / "thesis.txt").read_text() == "keep me"
