"""The external-estimator protocol end to end: the reference client (the built-in pipeline behind
JSON lines) reproduces the built-in run exactly; timeouts, late and bad replies and an estimator
that exits are recorded, never dropped."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.interop.protocol import EstimatorExitedError

pytestmark = [pytest.mark.render, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]
OVER = {"frames": 10, "rig": {"width_px": 320, "height_px": 240}, "render": {"spp": 2}}


def _run(tmp: Path, name: str, command: str | None, timeout_s: float = 30.0):
    from harness.experiment import prepare_entry, prepare_external, run_entry

    cache = tmp / "cache"
    if command is None:
        entry = prepare_entry("short_capture", OVER, "default", cache)
    else:
        entry = prepare_external("short_capture", OVER, command, timeout_s)
    return run_entry(entry, tmp / "runs" / name, cache, progress=False).run.root


def test_the_reference_client_reproduces_the_builtin_pipeline_exactly(tmp_path):
    builtin = _run(tmp_path, "builtin", None)
    client = f"{sys.executable} {ROOT / 'examples' / 'builtin_client.py'} --cache {tmp_path / 'cache'}"
    external = _run(tmp_path, "external", client)
    a, b = (pd.read_parquet(r / "estimates.parquet") for r in (builtin, external))
    assert (a["status"] == "ok").sum() >= 3
    for col in ("frame", "status", "mode", "reason", "confidence"):
        assert a[col].tolist() == b[col].tolist(), col
    assert np.array_equal(np.stack(a["T_cam_target"]), np.stack(b["T_cam_target"]), equal_nan=True)
    cfg = (external / "config.yaml").read_text()
    assert "external process" in cfg and "builtin_client.py" in cfg
    t = pd.read_parquet(external / "timings.parquet")
    assert (t[t["stage"] == "total"]["ms"] > 0).all()  # the round trip, timed by proxbench


FAKE = textwrap.dedent("""
    import json, sys, time
    for line in sys.stdin:
        m = json.loads(line)
        i = m["frame"]
        if i == 0:
            assert "rig" in m and "protocol" in m and m["left"].endswith("left/000000.png")
        if i == 1:
            time.sleep(3.0)  # past the timeout: its late reply must be skipped
        if i == 2:
            print("not json", flush=True)
            continue
        if i == EXIT_AT:
            sys.exit(3)
        T = [1, 0, 0, 0,  0, 1, 0, 0,  0, 0, 1, 5.0,  0, 0, 0, 1]
        print(json.dumps({"frame": i, "status": "ok", "T_cam_target": T}), flush=True)
""")


def test_timeouts_bad_replies_and_an_exit_are_recorded(tmp_path):
    (tmp_path / "fake.py").write_text(FAKE.replace("EXIT_AT", "99"))
    # 2 s: frame 0's reply includes the fake's start-up, which is slow on a loaded machine
    run = _run(tmp_path, "fake", f"{sys.executable} {tmp_path / 'fake.py'}", timeout_s=2.0)
    est = pd.read_parquet(run / "estimates.parquet").set_index("frame")
    assert len(est) == 10  # every frame has a row
    assert est.loc[1, "status"] == "no_estimate" and "no reply within 2 s" in est.loc[1, "reason"]
    assert est.loc[2, "status"] == "rejected" and "unreadable reply" in est.loc[2, "reason"]
    assert (est.loc[[0, 3, 4, 9], "status"] == "ok").all()
    (tmp_path / "exits.py").write_text(FAKE.replace("EXIT_AT", "4"))
    with pytest.raises(EstimatorExitedError, match="exited \\(code 3\\)"):
        _run(tmp_path, "exits", f"{sys.executable} {tmp_path / 'exits.py'}", timeout_s=5)
    info = json.loads((tmp_path / "runs" / "exits" / "run.json").read_text())
    assert info["status"] == "crashed" and info["frames_done"] == 4
