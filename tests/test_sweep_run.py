"""Issue 12, the run: a sweep on Dask's LocalCluster end to end, a rerun recomputes nothing, a
damaged sample runs again, a killed worker loses no sample."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from harness.cli import main

pytestmark = [pytest.mark.render, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]
SPEC = """name: tiny
scenarios: [medium_approach]
overrides: {frames: 6, rig: {width_px: 160, height_px: 120}, render: {spp: 2}}
samples: 3
seed: 4
dispersions:
  - {path: lighting.sun_phase_deg, dist: {kind: uniform, low: 10, high: 120}}
"""


def test_sweep_runs_once_and_resumes(tmp_path, capsys):
    spec = tmp_path / "tiny.yaml"
    spec.write_text(SPEC)
    args = [
        "sweep",
        "run",
        str(spec),
        "--out",
        str(tmp_path / "sw"),
        "--cache",
        str(tmp_path / "cache"),
        "--workers",
        "2",
    ]
    assert main(args) == 0
    res = pd.read_parquet(tmp_path / "sw" / "results.parquet")
    assert list(res["result"]) == ["finished"] * 3 and "availability" in res.columns
    assert "3 to run" in capsys.readouterr().err
    assert main(args) == 0
    assert "0 to run" in capsys.readouterr().err
    # a damaged sample (its scorecard edited) runs again, alone
    sid = res["sample_id"][1]
    (tmp_path / "sw" / "samples" / sid / "scorecard.json").write_text("{}")
    assert main(args) == 0
    assert "1 to run" in capsys.readouterr().err
    left = [p.name for p in (tmp_path / "sw" / "samples").iterdir()]
    assert sorted(left) == sorted(res["sample_id"])  # every sample once, no staging folder left
    _results_side(tmp_path, capsys, res)


def _results_side(tmp_path, capsys, res):
    """Summary, query, report and a bit-identical rerun of one sample, on the real sweep."""
    sw = str(tmp_path / "sw")
    assert main(["sweep", "summary", sw]) == 0
    out = capsys.readouterr().out
    assert "medium_approach / default" in out and "requirement.pass" in out and "lighting.sun_phase_deg" in out
    frames = pd.read_parquet(tmp_path / "sw" / "frames.parquet")
    assert len(frames) == 3 * 6 and set(frames["sample_id"]) == set(res["sample_id"])
    assert main(["query", "SELECT count(*) AS n FROM frames JOIN samples USING (sample_id)", "--runs", sw]) == 0
    assert "18" in capsys.readouterr().out
    assert main(["report", sw, "-o", str(tmp_path / "sweep.html")]) == 0
    page = (tmp_path / "sweep.html").read_text()
    assert "Worst samples" in page and "(no thumbnails" not in page  # thumbnails from the cached sequence
    sid = res["sample_id"][0]
    args = ["sweep", "rerun", sw, sid, "--cache", str(tmp_path / "cache")]
    assert main(args) == 0
    assert "bit-identical" in capsys.readouterr().out


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def test_a_killed_worker_loses_no_sample(tmp_path):
    spec = tmp_path / "tiny.yaml"
    spec.write_text(SPEC.replace("samples: 3", "samples: 4"))
    out = tmp_path / "sw"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "sweep",
            "run",
            str(spec),
            "--out",
            str(out),
            "--cache",
            str(tmp_path / "cache"),
            "--workers",
            "2",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.time() + 240
    killed = None
    while time.time() < deadline and killed is None and p.poll() is None:
        time.sleep(0.5)
        done = [q for q in (out / "samples").glob("*")] if (out / "samples").exists() else []
        if not any(not q.name.startswith(".") for q in done):
            continue  # wait for the first finished sample: the workers are up and busy
        workers = [c for c in _children(p.pid) if "spawn_main" in _cmdline(c) or "forkserver" in _cmdline(c)]
        if workers:
            killed = workers[0]
            os.kill(killed, signal.SIGKILL)
    log, _ = p.communicate(timeout=600)
    assert killed is not None, log
    assert p.returncode == 0, log
    res = pd.read_parquet(out / "results.parquet")
    assert list(res["result"]) == ["finished"] * 4, log
    assert sorted(q.name for q in (out / "samples").iterdir()) == sorted(res["sample_id"])
