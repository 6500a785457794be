"""The sensor / PNG worker beside the renderer: byte-identical to the inline (serial) path, frame
order kept, a failure stops the render naming its frame and no later frame is written (the render's
folder is ``.partial`` until the end, so a half-written frame is never used)."""

import numpy as np
import pytest

from harness.core.seqlayout import EYES, frame_name
from renderers.frame_writer import FrameWriteError, FrameWriter
from scenarios.spec import SensorSpec


def radiance(rng, n=6, shape=(48, 64)):
    return [{eye: rng.gamma(2.0, 0.02, shape).astype(np.float32) for eye in EYES} for _ in range(n)]


def write_all(root, frames, depth, sensor=None):
    for eye in EYES:
        (root / eye).mkdir(parents=True, exist_ok=True)
    with FrameWriter(root, sensor or SensorSpec(), 7, lambda i: {"frame": i, "t_s": 0.5 * i} | seeds(i), depth) as w:
        for i, rad in enumerate(frames):
            w.submit(i, rad)
    return w


def seeds(i):
    return {f"render_seed_{eye}": 100 * i + k for k, eye in enumerate(EYES)}


def test_threaded_writes_equal_the_inline_ones(tmp_path, rng):
    frames = radiance(rng)
    serial = write_all(tmp_path / "serial", frames, depth=0)
    threaded = write_all(tmp_path / "threaded", frames, depth=2)
    for i in range(len(frames)):
        for eye in EYES:
            a = (tmp_path / "serial" / eye / frame_name(i, "png")).read_bytes()
            assert a == (tmp_path / "threaded" / eye / frame_name(i, "png")).read_bytes()
        assert serial.rows[i] == threaded.rows[i]
    assert list(threaded.rows[0]) == [
        "frame",
        "t_s",
        "exposure_ms",
        "render_seed_left",
        "saturated_fraction_left",
        "render_seed_right",
        "saturated_fraction_right",
    ]
    assert threaded.cpu_s["sensor"] > 0 and threaded.wall_s["encode_write"] > 0


@pytest.mark.parametrize("depth", [0, 2])
def test_a_failure_stops_the_render_naming_the_frame(tmp_path, rng, depth):
    frames = radiance(rng, n=8)
    frames[3]["right"] = np.zeros((5, 5, 5), np.float32)  # a broken frame: the sensor cannot take it
    with pytest.raises(FrameWriteError, match="frame 3"):
        write_all(tmp_path, frames, depth)
    written = sorted(p.name for p in (tmp_path / "left").iterdir())
    assert frame_name(2, "png") in written  # frame 3 may be half written: the render's folder is .partial
    assert not any(frame_name(i, "png") in written for i in range(4, 8))
