"""The HTML report opened in headless Chromium (Debian's ``chromium``): no console errors, every
figure decoded; and the Markdown summary for CI logs."""

import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from harness.core import se3
from harness.core.rundir import write_run_info
from metrics.score import build_scorecard
from renderers.assets import build_target_model
from renderers.sequence import write_model_file
from results.report import write_report
from tests.test_metrics import run_tables

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def fake_run(root, rng, name):
    """A run directory as the runner writes it, from synthetic estimates (no render: no thumbnails)."""
    frames, T_est, T_true, tim = run_tables(rng)
    T_est = np.stack([se3.make_T(np.eye(3), rng.normal(size=3) * 0.01) @ T for T in T_true])
    run = root / name
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(f"scenario: synthetic\nvariant: {{name: {name}}}\n")
    n = len(frames)
    write_run_info(
        run,
        {"status": "finished", "frames_done": n, "frames_total": n, "sequence": str(root / "seq"), "git_commit": "abc"},
    )
    from metrics.pose import frame_errors

    scored = pd.concat([frames, frame_errors(T_est, T_true, frames["range_m"].to_numpy())], axis=1)
    scored["has_estimate"] = True
    scored.to_parquet(run / "frames_scored.parquet")
    est = frames[["frame", "t_s", "status", "mode"]].assign(T_cam_target=[T.ravel().tolist() for T in T_est])
    est.to_parquet(run / "estimates.parquet")
    (run / "scorecard.json").write_text(build_scorecard(name, frames, T_est, T_true, tim).to_json())
    write_model_file(run / "model.npz", build_target_model("cubesat"), "cubesat", {})
    write_run_info(
        run,
        {"status": "finished", "frames_done": n, "frames_total": n, "sequence": str(root / "seq"), "git_commit": "abc"},
    )
    return run


def open_in_chromium(path):
    r = subprocess.run(
        [
            CHROMIUM,
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=5000",
            "--dump-dom",
            path.resolve().as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return r.stdout, [ln for ln in r.stderr.splitlines() if ":CONSOLE" in ln]


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
def test_report_opens_without_console_errors_and_every_figure_loads(tmp_path, rng):
    runs = [fake_run(tmp_path, rng, "variant_a"), fake_run(tmp_path, rng, "variant_b")]
    html, md = write_report(runs, tmp_path / "report.html")
    n_figs = len(re.findall(r'<img class="fig"', html.read_text()))
    assert n_figs >= 5
    dom, console = open_in_chromium(html)
    assert not console, console
    m = re.search(r'data-figures="(\d+)/(\d+)"', dom)
    assert m and m.group(1) == m.group(2) == str(n_figs)
    text = md.read_text()
    assert "variant_a" in text and "requirement per band" in text


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
def test_the_console_check_can_fail(tmp_path):
    page = tmp_path / "bad.html"
    page.write_text('<html><body><script>console.error("broken figure")</script></body></html>')
    _, console = open_in_chromium(page)
    assert console


def test_report_of_a_run_named_like_tex_math(tmp_path, rng):
    """Issue 10: a scenario or run name with `$\\x$` crashed the whole report (matplotlib math)."""
    runs = [fake_run(tmp_path, rng, "a$\\x$b")]
    html, md = write_report(runs, tmp_path / "r")
    assert html.name == "r.html" and "a$\\x$b" in md.read_text()
