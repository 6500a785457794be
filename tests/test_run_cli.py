"""``proxbench run`` end to end on a tiny rendered sequence; bad variants fail before rendering."""

import json

import pandas as pd
import pytest

from harness.cli import main


@pytest.mark.render
@pytest.mark.slow
def test_run_writes_estimates_first_and_scores_every_frame(tmp_path, capsys):
    args = [
        "run",
        "medium_approach",
        "--frames",
        "6",
        "--resolution",
        "320x240",
        "--spp",
        "2",
        "--cache",
        str(tmp_path / "cache"),
        "--runs",
        str(tmp_path / "runs"),
        "--run-id",
        "r1",
        "--no-progress",
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "error by range band" in out and "mode timeline" in out
    run = tmp_path / "runs" / "r1"
    for name in (
        "config.yaml",
        "run.json",
        "estimates.parquet",
        "timings.parquet",
        "modes.parquet",
        "frames_scored.parquet",
        "pose_bands.csv",
    ):
        assert (run / name).is_file(), name
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "finished" and info["schema_version"] == 2 and info["frames_done"] == 6
    assert info["git_commit"] is None or len(info["git_commit"]) >= 7
    est = pd.read_parquet(run / "estimates.parquet")
    assert list(est["frame"]) == list(range(6))  # every frame has a row: none dropped
    assert set(est["status"]) <= {"ok", "no_estimate", "lost", "rejected"}
    assert (est.loc[est["status"] != "ok", "reason"] != "").all()  # a missing pose says why
    # re-running the variant re-uses the rendered sequence
    assert main([*args[:-3], "--run-id", "r2", "--no-progress"]) == 0
    assert "re-used from the cache" in capsys.readouterr().out


def test_unknown_variant_fails_with_the_known_names(tmp_path, capsys):
    code = main(["run", "medium_approach", "--variant", "nope", "--runs", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "unknown variant 'nope'" in err and "default" in err and "seed" in err
    assert not any(tmp_path.iterdir())


def test_bad_variant_key_fails_cleanly(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("stereo: {name: edges, config: {n_pionts: 5}}\n")
    assert main(["run", "medium_approach", "--variant", str(bad), "--runs", str(tmp_path / "runs")]) == 2
    assert "n_pionts" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()
