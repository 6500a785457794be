"""The next frame's stereo run ahead on a worker thread gives the clouds and the state of the stereo
run frame by frame, across a reset and a skipped frame; a checkpoint taken with a frame in flight
holds the committed state only."""

import pickle

import numpy as np

from algorithms.base import STEREO
from algorithms.components import build
from algorithms.lookahead import StereoLookahead
from harness.core.types import StereoFrame
from tests.test_stereo import rig, textured_pair

RESET_AFTER, SKIPPED = 2, 4  # the caller resets after frame 2 and never computes frame 4


def _frames(rng, n=7) -> list[StereoFrame]:
    out = []
    for i, d in enumerate(np.linspace(20.0, 34.0, n)):
        f = textured_pair(rng, float(d))
        out.append(StereoFrame(i, 0.2 * i, f.left, f.right, f.exposure_ms, f.bit_depth))
    return out


def _stereo():
    return build(STEREO, "edges", {"n_points": 400}, rig=rig())


def test_clouds_ahead_equal_clouds_in_turn(rng):
    frames = _frames(rng)
    serial, ahead = _stereo(), StereoLookahead(_stereo())
    taken = 0
    for i, f in enumerate(frames):
        if i == SKIPPED:
            continue
        a = serial.compute(f)
        b = ahead.compute(f)
        taken += ahead.ahead_ms > 0
        if i + 1 < len(frames):
            ahead.ahead(frames[i + 1])
        assert a.status == b.status
        np.testing.assert_array_equal(a.points_cam_m, b.points_cam_m)
        np.testing.assert_array_equal(a.uv_left, b.uv_left)
        assert serial.high == ahead.high and serial._last_disp == ahead._last_disp
        if i == RESET_AFTER:
            serial.reset()
            ahead.reset()
    # frames 1, 2 and 6 came from the worker; 3 (after the reset) and 5 (after the skip) did not
    assert taken == 3


def test_extra_work_runs_on_the_frame_looked_ahead_to(rng):
    frames = _frames(rng, 2)
    seen = []
    la = StereoLookahead(_stereo())
    la.compute(frames[0])
    la.ahead(frames[1], lambda f: seen.append(f.index))
    la.compute(frames[1])
    assert seen == [1] and la.ahead_ms > 0


def test_a_checkpoint_holds_the_committed_state(rng):
    frames = _frames(rng, 3)
    la = StereoLookahead(_stereo())
    la.compute(frames[0])
    la.ahead(frames[1])
    high_before = la.high
    restored = pickle.loads(pickle.dumps(la))  # taken with frame 1 in flight
    assert restored.high == high_before
    serial = _stereo()
    serial.compute(frames[0])
    for f in frames[1:]:
        np.testing.assert_array_equal(restored.compute(f).points_cam_m, serial.compute(f).points_cam_m)
    la.compute(frames[1])
