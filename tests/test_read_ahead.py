"""Frames read ahead on a thread come in order, errors at their own frame, and the reader stops
with its consumer."""

import threading

import pytest

from harness.runner import read_ahead


class _Seq:
    def __init__(self, bad: int | None = None):
        self.bad, self.read = bad, []

    def frame(self, i: int) -> int:
        self.read.append(i)
        if i == self.bad:
            raise OSError(f"frame {i} is damaged")
        return i * 10


def test_frames_come_in_order():
    idx = [0, 3, 4, 7, 8, 9]
    assert list(read_ahead(_Seq(), idx)) == [i * 10 for i in idx]


def test_an_error_is_raised_at_its_frame():
    got = []
    with pytest.raises(OSError, match="frame 4"):
        for f in read_ahead(_Seq(bad=4), list(range(8))):
            got.append(f)
    assert got == [0, 10, 20, 30]


def test_the_reader_stops_with_its_consumer():
    seq = _Seq()
    gen = read_ahead(seq, list(range(1000)), depth=2)
    assert next(gen) == 0
    gen.close()
    assert len(seq.read) <= 4  # one handed over, two queued, one waiting to be
    assert not any(t.name == "proxbench-read-ahead" for t in threading.enumerate())
