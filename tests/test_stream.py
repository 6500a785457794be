"""A run on a sequence that is not cached yet steps the pipeline as the frames render: the same
estimates (byte for byte) as a run on the cached sequence, frames read back from their PNGs when
the pipeline lags, render errors at their frame, a stopped consumer stops the render, and a run
killed mid-stream resumes to the uninterrupted result."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pandas as pd
import pytest

from harness import render_job
from harness.cli import main
from harness.core.fileio import file_sha256
from harness.core.seqlayout import SequenceReader
from tests.render_helpers import kill_pipeline_at, tiny_run_args

pytestmark = [pytest.mark.render, pytest.mark.slow]
SCENARIO = "short_capture"  # poses at 320x240 from the first frames: the estimates compared are not all misses
FRAMES = 10
OVER = {"frames": FRAMES, "rig": {"width_px": 320, "height_px": 240}, "render": {"spp": 2}}


def _args(cache, runs, run_id, *extra):
    return tiny_run_args(SCENARIO, FRAMES, cache, runs, "--run-id", run_id, *extra)


def _info(run) -> dict:
    return json.loads((run / "run.json").read_text())


def test_a_streamed_run_gives_the_cached_runs_estimates(tmp_path, capsys):
    cache, runs = tmp_path / "cache", tmp_path / "runs"
    assert main(_args(cache, runs, "streamed")) == 0
    err = capsys.readouterr().err
    assert "the pipeline runs on each frame as it renders" in err
    assert main(_args(cache, runs, "cached")) == 0  # the sequence is cached now: read ahead, not streamed
    streamed, cached = _info(runs / "streamed"), _info(runs / "cached")
    assert "streamed" in streamed and "streamed" not in cached
    assert streamed["sequence"] == cached["sequence"]
    seq = SequenceReader(streamed["sequence"])
    assert streamed["inputs"]["manifest.json"] == file_sha256(seq.root / "manifest.json")
    assert file_sha256(runs / "streamed" / "estimates.parquet") == file_sha256(runs / "cached" / "estimates.parquet")
    assert (pd.read_parquet(runs / "streamed" / "estimates.parquet")["status"] == "ok").sum() >= FRAMES // 2
    assert main(["verify", str(runs / "streamed")]) == 0


def _scenario():
    return render_job.prepare(SCENARIO, OVER)


def test_frames_read_back_from_their_pngs_equal_the_sequence(tmp_path):
    from harness.stream import LiveSequence

    live = LiveSequence(_scenario(), tmp_path / "cache", memory_frames=0)  # nothing held: every frame from its PNG
    got = []
    for f in live.stream(list(range(FRAMES))):
        got.append(f)
        time.sleep(0.05)  # a slow pipeline
    seq = SequenceReader(live.finish().path)
    for f in got:
        ref = seq.frame(f.index)
        assert np.array_equal(f.left, ref.left) and np.array_equal(f.right, ref.right)
        assert (f.index, f.t_s, f.exposure_ms, f.bit_depth) == (ref.index, ref.t_s, ref.exposure_ms, ref.bit_depth)
        assert f.left.dtype == ref.left.dtype


def test_a_render_error_is_raised_at_its_frame(tmp_path, monkeypatch):
    from harness.stream import LiveSequence, RenderFailedError
    from renderers.mitsuba.renderer import MitsubaStereoRenderer

    real = MitsubaStereoRenderer.set_frame

    def failing(self, i):
        if i == 4:
            raise RuntimeError("the GPU fell off")
        return real(self, i)

    monkeypatch.setattr(MitsubaStereoRenderer, "set_frame", failing)
    live = LiveSequence(_scenario(), tmp_path / "cache")
    got = []
    with pytest.raises(RenderFailedError, match="frame 4: the render stopped: RuntimeError: the GPU fell off"):
        for f in live.stream(list(range(FRAMES))):
            got.append(f.index)
    assert got == [0, 1, 2, 3]
    with pytest.raises(RenderFailedError):
        live.finish()


def test_a_consumer_that_stops_stops_the_render(tmp_path):
    from harness.stream import LiveSequence

    cache = tmp_path / "cache"
    live = LiveSequence(_scenario(), cache)
    gen = live.stream(list(range(FRAMES)))
    next(gen)
    gen.close()
    assert not any(t.name == "proxbench-render" for t in threading.enumerate())
    assert not live.root.exists()  # the sequence did not finish
    assert render_job.cached(_scenario(), cache) is None


def test_a_run_killed_mid_stream_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch):
    import harness.runner as runner
    from algorithms.pipeline import Pipeline
    from renderers.mitsuba.renderer import MitsubaStereoRenderer

    runs = tmp_path / "runs"
    assert main(_args(tmp_path / "cache1", runs, "whole")) == 0
    monkeypatch.setattr(runner, "CHECKPOINT_S", 0.0)
    real_frame = MitsubaStereoRenderer.set_frame
    kill_seen = threading.Event()

    def held_frame(self, i):  # the render waits for the kill past frame 6, so the kill comes before
        if i > 6:  # it ends however slow the machine (a fixed 0.5 s per frame did not, under load)
            kill_seen.wait(60)
            time.sleep(0.5)
        return real_frame(self, i)

    monkeypatch.setattr(MitsubaStereoRenderer, "set_frame", held_frame)
    real_step = Pipeline.step
    kill_pipeline_at(monkeypatch, 6)
    dying_step = Pipeline.step

    def step(self, frame, *next_frame):
        if frame.index == 6:
            kill_seen.set()
        return dying_step(self, frame, *next_frame)

    monkeypatch.setattr(Pipeline, "step", step)
    cache2 = tmp_path / "cache2"
    assert main(_args(cache2, runs, "killed")) == 130
    killed = runs / "killed"
    info = _info(killed)
    assert info["status"] == "interrupted" and info["frames_done"] == 6
    assert not (cache2 / "sequences" / info["sequence"].rsplit("/", 1)[-1] / "manifest.json").exists()
    monkeypatch.setattr(Pipeline, "step", real_step)
    assert main(["run", "--resume", str(killed), "--no-progress", "--cache", str(cache2)]) == 0
    assert _info(killed)["status"] == "finished"
    assert file_sha256(runs / "whole" / "estimates.parquet") == file_sha256(killed / "estimates.parquet")
    assert main(["verify", str(killed)]) == 0
