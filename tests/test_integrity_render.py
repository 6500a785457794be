"""Issue 10 on rendered sequences and real runs: damaged files are caught and repaired, `--out` is
never a user's loss, two renders share one cache entry, a killed run resumes to the same result."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness import render_job
from harness.cli import main
from harness.core.fileio import DamagedFileError
from harness.runner import estimate_poses as pose_stack
from renderers.sequence import render_sequence
from renderers.sequence_io import SequenceReader
from tests.render_helpers import kill_pipeline_at, tiny_run_args

pytestmark = pytest.mark.render
ROOT = Path(__file__).resolve().parents[1]
TINY = {"frames": 3, "rig": {"width_px": 96, "height_px": 72}, "render": {"spp": 2}}


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    c = tmp_path_factory.mktemp("cache")
    render_job.render(render_job.prepare("medium_approach", TINY), c, progress=False)
    return c


def _render(cache: Path, out: Path | None = None, overrides=TINY, force=False) -> tuple[Path, bool]:
    res = render_job.render(render_job.prepare("medium_approach", overrides), cache, out, progress=False, force=force)
    return res.path, res.reused


def _copy_seq(cache: Path, tmp_path: Path) -> Path:
    src, _ = _render(cache)
    dst = tmp_path / "seq"
    shutil.copytree(src, dst)
    return dst


def test_a_frame_copied_over_another_is_caught_on_read(cache, tmp_path):
    """Row: a frame copied over another was used silently."""
    seq = _copy_seq(cache, tmp_path)
    r = SequenceReader(seq)
    r.frame(1)
    shutil.copy(seq / "left" / "000000.png", seq / "left" / "000001.png")
    with pytest.raises(DamagedFileError, match=r"000001\.png"):
        SequenceReader(seq).frame(1)


def test_a_verified_reader_still_checks_every_size(cache, tmp_path):
    """A reader told its sequence was hashed just before (``verified``) reads without hashing
    again, and still refuses a file whose size changed since."""
    seq = _copy_seq(cache, tmp_path)
    ref = SequenceReader(seq).frame(1)
    got = SequenceReader(seq, verified=True).frame(1)
    assert np.array_equal(got.left, ref.left) and np.array_equal(got.right, ref.right)
    (seq / "left" / "000001.png").write_bytes((seq / "left" / "000001.png").read_bytes() + b"x")
    with pytest.raises(DamagedFileError, match=r"000001\.png"):
        SequenceReader(seq, verified=True).frame(1)


def test_a_small_png_or_an_edited_truth_fails_on_open(cache, tmp_path):
    """Rows: a 10x10 8-bit PNG in place of a frame; an edited truth.parquet."""
    import cv2

    seq = _copy_seq(cache, tmp_path)
    cv2.imwrite(str(seq / "right" / "000002.png"), np.zeros((10, 10), np.uint8))
    with pytest.raises(DamagedFileError, match=r"000002\.png"):
        SequenceReader(seq)
    seq2 = tmp_path / "seq2"
    shutil.copytree(_render(cache)[0], seq2)
    t = pd.read_parquet(seq2 / "truth.parquet")
    t.loc[0, "range_m"] += 1.0
    t.to_parquet(seq2 / "truth.parquet")
    with pytest.raises(DamagedFileError, match=r"truth\.parquet"):
        SequenceReader(seq2)


def test_verify_command(cache, tmp_path, capsys):
    seq = _copy_seq(cache, tmp_path)
    assert main(["verify", str(seq)]) == 0
    assert "ok: " in capsys.readouterr().out
    data = bytearray((seq / "left" / "000000.png").read_bytes())
    data[-20] ^= 0xFF  # same size, other bytes: only the hash sees it
    (seq / "left" / "000000.png").write_bytes(bytes(data))
    assert main(["verify", str(seq)]) == 1
    assert "DAMAGED: " in capsys.readouterr().out


def test_a_damaged_cached_sequence_is_rendered_again(tmp_path, capsys):
    """Row: a deleted or garbage PNG was never repaired ('re-used from the cache')."""
    cache = tmp_path / "cache"
    path, _ = _render(cache)
    good = (path / "left" / "000001.png").read_bytes()
    (path / "left" / "000001.png").write_bytes(b"garbage")
    (path / "right" / "000002.png").unlink()
    rad = next((cache / "radiance").iterdir())

    def no_render():
        raise AssertionError("the radiance is intact: no rendering")

    sc = render_job.prepare("medium_approach", TINY)
    p2, reused = render_sequence(sc, cache, no_render, "mitsuba-1", "llvm_ad_rgb", progress=False)
    assert p2 == path and not reused
    assert "000001.png" in capsys.readouterr().err
    assert (path / "left" / "000001.png").read_bytes() == good
    SequenceReader(path).frame(2)
    assert rad.exists()


def test_damaged_radiance_is_rendered_again(tmp_path, capsys):
    cache = tmp_path / "cache"
    path, _ = _render(cache)
    rad = next(p for p in (cache / "radiance").iterdir() if not p.name.endswith(".lock"))
    f = rad / "left" / "000001.npy"
    data = bytearray(f.read_bytes())
    data[-8:] = b"\x00\x00\x80\x3f" * 2  # same size, other values (1.0 where the sky was 0)
    f.write_bytes(bytes(data))
    shutil.rmtree(path)
    _render(cache)
    assert "000001.npy is damaged" in capsys.readouterr().err


def test_out_folder_of_another_spec_is_refused_and_never_lost(cache, tmp_path, capsys):
    """Row: `render --out D` of another spec deleted D (a user's labels.csv too), and a failed
    render then left only D.partial."""
    out = tmp_path / "D"
    _render(cache, out)
    other = TINY | {"seed": 7}
    spec_file = tmp_path / "other.yaml"
    spec_file.write_text(json.dumps(json.loads(render_job.prepare("medium_approach", other).spec.model_dump_json())))
    code = main(["render", str(spec_file), "--out", str(out), "--cache", str(cache), "--no-progress"])
    assert code == 2 and "use --force or another folder" in capsys.readouterr().err
    before = {p.name: p.read_bytes() for p in (out / "left").iterdir()}
    # --force with a render that fails: the old sequence stays whole
    sc = render_job.prepare("medium_approach", other)

    def broken():
        raise RuntimeError("renderer broke")

    with pytest.raises(RuntimeError):
        render_sequence(
            sc, tmp_path / "c2", broken, "mitsuba-1", "llvm_ad_rgb", progress=False, out_dir=out, force=True
        )
    assert {p.name: p.read_bytes() for p in (out / "left").iterdir()} == before
    SequenceReader(out).frame(0)
    # a user's file in it: refused even with --force, and kept
    (out / "labels.csv").write_text("frame,label\n")
    code = main(["render", str(spec_file), "--out", str(out), "--cache", str(cache), "--force", "--no-progress"])
    assert code == 2 and "labels.csv" in capsys.readouterr().err
    assert (out / "labels.csv").read_text() == "frame,label\n"
    (out / "labels.csv").unlink()
    # --force on a folder that is all ours: replaced once the new render succeeded
    path, _ = _render(cache, out, other, force=True)
    assert SequenceReader(path).manifest["seed"] == 7


def test_two_renders_of_one_spec_share_the_work(tmp_path):
    """Row: two renders of one spec into one cache: one died with `Directory not empty`."""
    spec = {"frames": 4, "rig": {"width_px": 96, "height_px": 72}, "render": {"spp": 2}, "seed": 3}
    f = tmp_path / "s.yaml"
    f.write_text(json.dumps(json.loads(render_job.prepare("medium_approach", spec).spec.model_dump_json())))
    cmd = [sys.executable, "-m", "harness.cli", "render", str(f), "--cache", str(tmp_path / "cache"), "--no-progress"]
    procs = [
        subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert sum("re-used from the cache" in o for o, _ in outs) == 1
    leftovers = [p.name for p in (tmp_path / "cache" / "sequences").iterdir() if p.name.endswith(".partial")]
    assert not leftovers
    assert main(["verify", str(next((tmp_path / "cache" / "sequences").iterdir()))]) == 0


@pytest.mark.slow
def test_a_killed_run_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch, capsys):
    """Rows: run.json records frames_done; `run --resume` continues from the last checkpoint and
    gives the same estimates as a run that never stopped."""
    import harness.runner as runner
    from algorithms.pipeline import Pipeline

    cache = tmp_path / "cache"
    args = tiny_run_args("medium_approach", 10, cache, tmp_path / "runs")
    assert main([*args, "--run-id", "whole"]) == 0
    monkeypatch.setattr(runner, "CHECKPOINT_S", 0.0)
    real_step = Pipeline.step
    kill_pipeline_at(monkeypatch, 6)
    assert main([*args, "--run-id", "killed"]) == 130
    killed = tmp_path / "runs" / "killed"
    info = json.loads((killed / "run.json").read_text())
    assert info["status"] == "interrupted" and info["frames_done"] == 6 and info["frames_total"] == 10
    capsys.readouterr()
    assert main(["rescore", str(killed)]) == 0
    assert "PARTIAL" in capsys.readouterr().err
    monkeypatch.setattr(Pipeline, "step", real_step)
    assert main(["run", "--resume", str(killed), "--no-progress", "--cache", str(cache)]) == 0
    a = pd.read_parquet(tmp_path / "runs" / "whole" / "estimates.parquet")
    b = pd.read_parquet(killed / "estimates.parquet")
    assert len(b) == 10 and json.loads((killed / "run.json").read_text())["status"] == "finished"
    cols = ["frame", "status", "mode", "source", "confidence", "reason"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    assert np.array_equal(pose_stack(a), pose_stack(b), equal_nan=True)  # frames without a pose are NaN
    assert main(["verify", str(killed)]) == 0
