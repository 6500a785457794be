"""Issue 10 without rendering: ownership of folders, one error path, strict input, the sandboxed
query, partial runs, content hashes. Each test names the row of the issue it covers."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from harness.cli import main
from harness.core.fileio import DamagedFileError, atomic_write_bytes, table_hash
from harness.core.rundir import check_replaceable, write_run_info
from metrics.scorecard import Scorecard
from results.compare import compare
from tests.docs import with_field

ROOT = Path(__file__).resolve().parents[1]
BASE = {
    "name": "ok",
    "duration_s": 10,
    "frames": 2,
    "rig": {"width_px": 64, "height_px": 48},
    "trajectory": {"kind": "approach", "axis": "vbar", "range_start_m": 20, "range_end_m": 10},
}


def _cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _one_error(err: str, expected: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert expected in lines[0], lines[0]
    assert "Traceback" not in err


def _spec_file(tmp_path: Path, doc, name="spec.yaml") -> Path:
    f = tmp_path / name
    f.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return f


def _render_args(tmp_path: Path, spec: Path, *extra) -> list:
    return ["render", spec, "--cache", tmp_path / "cache", "--out", tmp_path / "out", *extra]


# --- data loss -------------------------------------------------------------------------------


def _suite(tmp_path: Path, key: str = "medium") -> Path:
    doc = {"name": "t", "entries": {key: {"scenario": "medium_approach", "overrides": {"frames": 2}}}}
    return _spec_file(tmp_path, doc, "suite.yaml")


def _baseline(tmp_path: Path) -> Path:
    b = tmp_path / "baseline.json"
    b.write_text(json.dumps({"suite": "t", "machine": "m", "entries": {}}))
    return b


def test_gate_never_deletes_a_folder_it_did_not_write(tmp_path, capsys):
    """Row: `gate --runs DIR` removed DIR/<entry> (a user's thesis.txt)."""
    user = tmp_path / "runs" / "medium-s0"
    user.mkdir(parents=True)
    (user / "thesis.txt").write_text("four years")
    code, _, err = _cli(
        capsys,
        "gate",
        "--suite",
        _suite(tmp_path),
        "--baseline",
        _baseline(tmp_path),
        "--runs",
        tmp_path / "runs",
        "--cache",
        tmp_path / "cache",
    )
    assert code == 2
    _one_error(err, "is not a proxbench run")
    assert (user / "thesis.txt").read_text() == "four years"
    assert not (tmp_path / "cache").exists()


def test_a_run_holding_a_users_file_is_not_replaced(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    write_run_info(run, {"status": "finished", "frames_done": 1, "frames_total": 1})
    check_replaceable(run)  # only its own files: may be replaced
    (run / "notes.md").write_text("mine")
    with pytest.raises(Exception, match=r"holds files proxbench did not write \(notes.md\)"):
        check_replaceable(run)


@pytest.mark.parametrize("key", ["../../x", "a/b", ".hidden", ".."])
def test_suite_keys_that_leave_the_runs_root_are_rejected(tmp_path, capsys, key):
    """Row: a suite entry key `../../x` reached outside the runs root."""
    code, _, err = _cli(
        capsys, "gate", "--suite", _suite(tmp_path, key), "--baseline", _baseline(tmp_path), "--runs", tmp_path / "runs"
    )
    assert code == 2 and "cannot be a folder name" in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists()


def test_gate_follows_proxbench_runs(tmp_path, capsys, monkeypatch):
    """Row: `gate` ignored PROXBENCH_RUNS."""
    monkeypatch.setenv("PROXBENCH_RUNS", str(tmp_path / "elsewhere"))
    (tmp_path / "elsewhere" / "gate-t" / "medium-s0").mkdir(parents=True)
    code, _, err = _cli(capsys, "gate", "--suite", _suite(tmp_path), "--baseline", _baseline(tmp_path))
    assert code == 2 and str(tmp_path / "elsewhere" / "gate-t" / "medium-s0") in err


def test_report_never_overwrites_a_users_file(tmp_path, capsys):
    """Row: `report -o README` destroyed README.md; `-o X.md` overwrote the HTML with Markdown."""
    readme = tmp_path / "README.md"
    readme.write_text("# my project\n")
    code, _, err = _cli(capsys, "report", tmp_path, "-o", tmp_path / "README")
    assert code == 2
    _one_error(err, "is not a proxbench report")
    assert readme.read_text() == "# my project\n"
    code, _, err = _cli(capsys, "report", tmp_path, "-o", tmp_path / "x.md")
    assert code == 2
    _one_error(err, "must name the HTML page")


def test_report_paths_and_rewrite_of_a_report(tmp_path):
    from results.report import MD_MARK, REPORT_MARK, report_paths

    html, md = report_paths(tmp_path / "r")
    assert (html.name, md.name) == ("r.html", "r.md")
    html.write_text("<!doctype html>" + REPORT_MARK + "<html></html>")
    md.write_text(MD_MARK + "\n")
    assert report_paths(tmp_path / "r.html") == (html, md)  # its own report may be rewritten


# --- the query sandbox -----------------------------------------------------------------------


def _scored_run(root: Path, name: str = "r1", status: str = "finished", done: int = 3, total: int = 3) -> Path:
    run = root / name
    run.mkdir(parents=True)
    (run / "config.yaml").write_text("scenario: s\nvariant: {name: v}\n")
    frames = pd.DataFrame({"frame": range(done), "t_err_m": np.linspace(0, 1, done)})
    frames.to_parquet(run / "frames_scored.parquet")
    card = Scorecard(name, inputs={"truth.parquet": "abc"})
    card.add("availability", 0.9, "fraction", "higher", n=done)
    card.run = {"status": status, "frames_done": done, "frames_total": total}
    (run / "scorecard.json").write_text(card.to_json())
    write_run_info(run, {"status": status, "frames_done": done, "frames_total": total, "git_commit": "x"})
    return run


@pytest.mark.parametrize(
    "sql",
    [
        "COPY (SELECT 1) TO '{t}/x.csv'",
        "SELECT * FROM read_csv('{t}/r1/pose_bands.csv')",
        "SELECT * FROM read_text('/etc/hostname')",
        "SELECT * FROM glob('/*')",
        "ATTACH '{t}/x.db'",
        "CREATE TABLE x AS SELECT 1",
        "SELECT 1; SELECT 2",
        "SET enable_external_access = true",
    ],
)
def test_query_is_read_only_over_the_store(tmp_path, capsys, sql):
    """Row: `query "COPY (...) TO 'file'"` overwrote a scorecard; read_csv/glob/ATTACH reached any file."""
    run = _scored_run(tmp_path)
    before = (run / "scorecard.json").read_bytes()
    code, _, err = _cli(capsys, "query", sql.format(t=tmp_path), "--runs", tmp_path)
    assert code == 2
    _one_error(err, "query: ")
    assert (run / "scorecard.json").read_bytes() == before
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "x.db").exists()


def test_query_still_answers_selects_and_names_bad_sql(tmp_path, capsys):
    _scored_run(tmp_path)
    code, out, _ = _cli(capsys, "query", "SELECT count(*) AS n FROM frames", "--runs", tmp_path)
    assert code == 0 and "3" in out
    code, _, err = _cli(capsys, "query", "SELEKT nonsense", "--runs", tmp_path)
    assert code == 2
    _one_error(err, "query: ")


# --- partial runs ----------------------------------------------------------------------------


def test_compare_refuses_to_rank_a_partial_run(tmp_path, capsys):
    """Row: a kill -9'd run (20 of 60 frames) was called better by compare, with no warning."""
    a = _scored_run(tmp_path, "full", done=60, total=60)
    b = _scored_run(tmp_path, "killed", status="running", done=20, total=60)
    code, out, _ = _cli(capsys, "compare", a, b)
    assert code == 0
    assert "not comparable: a partial run is not ranked" in out and "running, 20 of 60 frames" in out
    assert "better" not in out.split("verdicts:")[1]


def test_compare_of_old_scorecards_without_a_run_record_still_works():
    a, b = Scorecard("a"), Scorecard("b")
    a.add("availability", 0.9, "fraction", "higher")
    b.add("availability", 0.5, "fraction", "higher")
    t = compare(a, b)
    assert t.attrs["not_comparable_reason"] == "" and t["verdict"].tolist() == ["worse"]


def test_report_marks_a_partial_run(tmp_path):
    from results.store import load_scorecards, run_meta

    b = _scored_run(tmp_path, "killed", status="running", done=20, total=60)
    meta = run_meta(b)
    assert meta["partial"] and meta["run_status"] == "running, 20 of 60 frames"
    assert set(load_scorecards([b])["run_status"]) == {"running, 20 of 60 frames"}


def test_a_damaged_run_is_reported_as_such(tmp_path, capsys):
    """Row: a corrupt run.json or Parquet file gave a traceback."""
    run = _scored_run(tmp_path)
    (run / "frames_scored.parquet").write_bytes(b"PAR1 garbage")
    code, _, err = _cli(capsys, "query", "SELECT 1 FROM frames", "--runs", tmp_path)
    assert code == 2
    _one_error(err, "damaged file: ")
    (run / "run.json").write_text("{not json")
    code, _, err = _cli(capsys, "compare", run, run)
    assert code == 2
    _one_error(err, "run.json: not valid JSON")


# --- gate verdicts and a damaged baseline -------------------------------------------------------


@pytest.mark.parametrize("text", ["{", "[]", '{"entries": {"e": {"bad": 1}}}', "\x00\x01"])
def test_a_damaged_baseline_is_one_line_not_a_traceback(tmp_path, capsys, text):
    b = tmp_path / "baseline.json"
    b.write_text(text)
    code, _, err = _cli(capsys, "gate", "--suite", _suite(tmp_path), "--baseline", b, "--runs", tmp_path / "runs")
    assert code == 2
    _one_error(err, "not a proxbench baseline")
    assert not (tmp_path / "runs").exists()


# --- strict input ----------------------------------------------------------------------------


def _with(path: tuple, value) -> dict:
    return with_field(BASE, path, value)


STRICT_CASES = {
    "inf_range": (_with(("trajectory", "range_start_m"), float("inf")), "trajectory.range_start_m: "),
    "inf_baseline": (_with(("rig", "baseline_m"), float("inf")), "rig.baseline_m: "),
    "nan_sun": (_with(("lighting", "sun_phase_deg"), float("nan")), "lighting.sun_phase_deg: "),
    "inf_duration": (_with(("duration_s",), float("inf")) | {"frames": None}, "duration_s: "),
    "huge_duration": (_with(("duration_s",), 1e9) | {"frames": None, "frame_rate_hz": 1000}, "more than 100000"),
    "huge_work": (
        _with(("frames",), 20000) | {"rig": {"width_px": 4096, "height_px": 4096}, "render": {"spp": 512}},
        "days of rendering",
    ),
    "huge_disk": (
        _with(("frames",), 60000) | {"rig": {"width_px": 8192, "height_px": 8192}, "render": {"spp": 1}},
        "GB on disk",
    ),
    "name_dotdot": (_with(("name",), "../x"), "name: "),
    "name_math": (_with(("name",), "$\\x$"), "name: "),
    "inf_param": (_with(("target", "params"), {"scale": float("inf")}), "target.params.scale: "),
}


@pytest.mark.parametrize("case", sorted(STRICT_CASES))
def test_non_finite_huge_and_path_like_values_are_rejected(tmp_path, capsys, case):
    """Rows: `.inf` passed validation; duration x rate was not capped; `name: ../x` left --runs."""
    doc, expected = STRICT_CASES[case]
    doc = {k: v for k, v in doc.items() if v is not None}
    code, _, err = _cli(capsys, *_render_args(tmp_path, _spec_file(tmp_path, doc)))
    assert code == 2
    _one_error(err, expected)
    assert not (tmp_path / "cache").exists() and not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "text,expected",
    [
        ("name: a\nrig: {width_px: 64}\nrig: {width_px: 128}\n", "duplicate key 'rig'"),
        ("name: a\nname: b\n", "duplicate key 'name'"),
        (b"\xff\xfe\x00garbage\x89PNG", "is not UTF-8 text"),
        ("a: [1, 2\n", "is not valid YAML"),
        ("- 1\n- 2\n", "must hold a mapping"),
    ],
)
def test_bad_yaml_is_one_line(tmp_path, capsys, text, expected):
    """Rows: duplicate keys were accepted; binary YAML gave UnicodeDecodeError."""
    f = tmp_path / "spec.yaml"
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    code, _, err = _cli(capsys, *_render_args(tmp_path, f))
    assert code == 2
    _one_error(err, expected)
    assert not (tmp_path / "cache").exists()


@pytest.mark.parametrize(
    "text,expected",
    [
        ("stereo: {name: edges\n", "is not valid YAML"),
        ("- stereo\n- motion\n", "must hold a mapping"),
        ("stereo: {name: edges}\nstereo: {name: edges}\n", "duplicate key 'stereo'"),
        ("stereo: {name: nope}\n", "unknown stereo matcher 'nope'"),
        ("medium: {max_jump_m: .inf}\n", "variant.medium.max_jump_m"),
        ("name: ../evil\n", "variant.name"),
    ],
)
def test_bad_variant_files_are_one_line(tmp_path, capsys, text, expected):
    """Row: a variant YAML with a syntax error or a list at top level gave a traceback."""
    f = tmp_path / "v.yaml"
    f.write_text(text)
    code, _, err = _cli(
        capsys, "run", "medium_approach", "--variant", f, "--runs", tmp_path / "runs", "--cache", tmp_path / "cache"
    )
    assert code == 2
    _one_error(err, expected)
    assert not (tmp_path / "runs").exists() and not (tmp_path / "cache").exists()


@pytest.mark.parametrize(
    "extra,expected",
    [(["--threads", "-1"], "threads: must be between 1"), (["--backend", "nope_rgb"], "unknown Mitsuba variant")],
)
def test_bad_render_options_are_one_line(tmp_path, capsys, extra, expected):
    code, _, err = _cli(capsys, *_render_args(tmp_path, _spec_file(tmp_path, BASE), *extra))
    assert code == 2
    _one_error(err, expected)
    assert not (tmp_path / "cache").exists()


def test_runs_root_that_is_a_file_fails_before_rendering(tmp_path, capsys):
    """Row: a read-only output folder failed with PermissionError after rendering."""
    (tmp_path / "runs").write_text("not a folder")
    code, _, err = _cli(
        capsys, "run", _spec_file(tmp_path, BASE), "--runs", tmp_path / "runs", "--cache", tmp_path / "cache"
    )
    assert code == 2
    _one_error(err, "is not a folder")
    assert not (tmp_path / "cache" / "sequences").exists()


def test_an_unwritable_runs_root_fails_before_rendering(tmp_path, capsys, monkeypatch):
    """Row: read-only output folders gave PermissionError after rendering (as root, os.access is
    the only check that can be made to say no)."""
    import harness.run_job as rj

    monkeypatch.setattr(rj.os, "access", lambda *a, **k: False)
    code, _, err = _cli(
        capsys, "run", _spec_file(tmp_path, BASE), "--runs", tmp_path / "ro", "--cache", tmp_path / "cache"
    )
    assert code == 3
    _one_error(err, "is not writable")
    assert not (tmp_path / "cache").exists()


def test_machine_problems_exit_3_and_bugs_exit_70():
    from harness.errors import classify

    assert classify(PermissionError(13, "Permission denied", "/runs"))[0] == 3
    assert classify(OSError(28, "No space left on device", "/cache"))[0] == 3
    assert classify(MemoryError())[0] == 3
    code, lines = classify(ZeroDivisionError("x"))
    assert code == 70 and "bug in proxbench" in lines[0] and "--debug" in lines[0]
    assert classify(DamagedFileError("/x/truth.parquet", "sha256 differs"))[0] == 2


def test_debug_shows_the_traceback(tmp_path):
    f = _spec_file(tmp_path, _with(("rig", "colour"), "red"))
    with pytest.raises(Exception, match=r"rig\.colour"):
        main(["--debug", *map(str, _render_args(tmp_path, f))])


def test_dry_run_writes_nothing_and_prints_the_size(tmp_path, capsys):
    code, _, err = _cli(capsys, *_render_args(tmp_path, _spec_file(tmp_path, BASE), "--dry-run"))
    assert code == 0 and "2 frames at 64x48" in err and " MB under " in err
    assert not (tmp_path / "cache").exists() and not (tmp_path / "out").exists()


# --- files proxbench writes ------------------------------------------------------------------


def test_atomic_writes_follow_the_umask(tmp_path):
    """Row: files written by the atomic writers were mode 0600 whatever the umask."""
    old = os.umask(0o022)
    try:
        import harness.core.fileio as fio

        fio._UMASK = None
        atomic_write_bytes(tmp_path / "a.txt", b"x")
    finally:
        os.umask(old)
        fio._UMASK = None
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644


def test_table_hash_is_over_values_not_file_bytes(tmp_path):
    """Row: the truth hash was over file bytes, so a Parquet writer upgrade could change it."""
    df = pd.DataFrame({"frame": [0, 1], "T": [list(np.eye(4).ravel()), list(np.ones(16))], "x": [0.5, np.nan]})
    df.to_parquet(tmp_path / "a.parquet", compression="snappy")
    df.to_parquet(tmp_path / "b.parquet", compression="zstd", row_group_size=1)
    assert (tmp_path / "a.parquet").read_bytes() != (tmp_path / "b.parquet").read_bytes()
    ha, hb = (table_hash(pd.read_parquet(tmp_path / n)) for n in ("a.parquet", "b.parquet"))
    assert ha == hb
    df.loc[1, "x"] = 0.25
    assert table_hash(df) != ha


def test_radiance_key_holds_only_what_changes_radiance():
    """Row: `--depth`, `--mask`, the name and the description re-rendered the radiance."""
    from harness import render_job
    from renderers.sequence import sequence_keys

    base = {"frames": 2, "rig": {"width_px": 64, "height_px": 48}}
    k0 = sequence_keys(render_job.prepare("medium_approach", base), "r", "llvm_ad_rgb")
    for over in ({"render": {"depth": True}}, {"render": {"mask": True}}, {"name": "other"}, {"description": "words"}):
        k = sequence_keys(render_job.prepare("medium_approach", base | over), "r", "llvm_ad_rgb")
        assert k.radiance_hash == k0.radiance_hash, over
    assert (
        sequence_keys(
            render_job.prepare("medium_approach", base | {"render": {"depth": True}}), "r", "llvm_ad_rgb"
        ).sequence_hash
        != k0.sequence_hash
    )
    k = sequence_keys(render_job.prepare("medium_approach", base | {"render": {"spp": 3}}), "r", "llvm_ad_rgb")
    assert k.radiance_hash != k0.radiance_hash


def test_a_run_of_the_previous_schema_may_be_replaced_but_not_its_users_files(tmp_path):
    run = tmp_path / "old"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"schema_version": 1, "status": "finished", "sequence": "/s"}))
    (run / "estimates.parquet").write_bytes(b"x")
    check_replaceable(run)
    (run / "thesis.txt").write_text("mine")
    with pytest.raises(Exception, match=r"thesis\.txt"):
        check_replaceable(run)
