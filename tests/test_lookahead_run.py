"""A run that looks ahead (the next frame's stereo on a worker thread) gives the estimates of a run
that steps each frame in turn, byte for byte, and counts the worker's time in each frame's total."""

from __future__ import annotations

import pandas as pd
import pytest

from harness import render_job
from harness.core.fileio import file_sha256
from harness.experiment import prepare_entry
from harness.runner import run_sequence

pytestmark = [pytest.mark.render, pytest.mark.slow]
OVER = {"frames": 12, "rig": {"width_px": 320, "height_px": 240}, "render": {"spp": 2}}


def test_looking_ahead_changes_no_estimate(tmp_path):
    cache = tmp_path / "cache"
    seq = render_job.render(render_job.prepare("medium_approach", OVER), cache, progress=False)
    runs = {}
    for name, depth in (("in_turn", 0), ("ahead", 2)):  # read_ahead_frames 0: no thread beside a frame
        entry = prepare_entry("medium_approach", OVER, "default", cache)
        runs[name] = run_sequence(
            seq.path, entry.pipeline, tmp_path / name, {}, progress=False, read_ahead_frames=depth
        )
    a, b = (file_sha256(runs[k].root / "estimates.parquet") for k in ("in_turn", "ahead"))
    assert a == b
    t = pd.read_parquet(runs["ahead"].root / "timings.parquet")
    ahead = t[t.stage == "ahead"].set_index("frame").ms
    assert len(ahead) >= 6  # most medium-range frames had their stereo made ahead
    total = t[t.stage == "total"].set_index("frame").ms
    assert (total[ahead.index] >= ahead).all()  # the worker's ms are part of the frame's total
    assert not (pd.read_parquet(runs["in_turn"].root / "timings.parquet").stage == "ahead").any()
