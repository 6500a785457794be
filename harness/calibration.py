"""A fixed calibration workload, timed beside the pipeline so that latency can be judged on any machine.

Wall-clock latency against a baseline from another day or another machine is noise: machines of one
kind differ 2-3x in speed, and a loaded machine slows everything. What survives is a *ratio*: the
pipeline's frame time over the time of a fixed workload that uses the same libraries in the same way
(OpenCV's Gaussian blur and Canny on an image, numpy windowed correlation with fancy indexing, small
SVDs as in Kabsch registration, a k-d-tree-free nearest-grid gather as in the closest-point grid),
measured in the same process right after each frame. A load that slows the pipeline slows the
calibration by about as much; a change that slows the pipeline itself does not.

Both are timed with OpenCV on one thread (``harness.core.threads.opencv_threads``, as every run now
is): measured on this 2-core kind of machine, with two busy processes beside it, the ratio of 30
frames moved by -11 % to +7.5 % with one thread and by -35 % to +26 % with OpenCV's default two (the
two share the cores differently from the single-threaded numpy work); one thread cost the pipeline <
5 %. Over whole gate runs (``benchmarks/gate_latency.py``) the loaded ratio stayed within -10 % /
+23 % of the baseline.

``CalibrationWorkload.run_ms()`` runs one chunk and returns its wall-clock duration in ms. The input
data is built once from a seeded ``numpy.random.Generator`` so every chunk does identical work.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

WORKLOAD_VERSION = 1


@dataclass
class CalibrationWorkload:
    """One chunk is about 3-6 ms on this kind of machine (2 cores); ``repeats`` scales it."""

    seed: int = 0
    size_px: tuple[int, int] = (480, 640)
    n_points: int = 2000
    repeats: int = 1
    _data: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        g = np.random.default_rng(self.seed)
        h, w = self.size_px
        img = np.zeros((h, w), np.uint8)
        # a blocky scene (rectangles of random grey) so that Canny finds real edges
        for _ in range(40):
            y, x = g.integers(0, h - 40), g.integers(0, w - 40)
            img[y : y + g.integers(10, 120), x : x + g.integers(10, 160)] = g.integers(30, 255)
        img = (img.astype(np.int16) + g.integers(-6, 7, size=img.shape)).clip(0, 255).astype(np.uint8)
        grid = g.normal(size=(64, 64, 64)).astype(np.float32)
        self._data = {
            "img": img,
            "rows": g.integers(8, h - 8, self.n_points),
            "cols": g.integers(8, w - 8, self.n_points),
            "offsets": np.arange(-5, 6, 2),
            "grid": grid,
            "cells": g.integers(0, 64, size=(self.n_points, 3)),
            "P": g.normal(size=(self.n_points, 3)),
        }

    def _chunk(self) -> float:
        import cv2

        d = self._data
        blur = cv2.GaussianBlur(d["img"], (5, 5), 1.2)
        edges = cv2.Canny(blur, 40, 80)
        # windowed correlation by fancy indexing (the edge stereo's inner loop)
        o = d["offsets"]
        r = d["rows"][:, None, None] + o[None, :, None]
        c = d["cols"][:, None, None] + o[None, None, :]
        win = blur[r, c].reshape(len(r), -1).astype(np.float32)
        win -= win.mean(axis=1, keepdims=True)
        zn = np.einsum("ij,ij->i", win, np.roll(win, 1, axis=0))
        # closest-point grid gather and Kabsch fits (the tracker's inner loop)
        cl = d["cells"]
        v = d["grid"][cl[:, 0], cl[:, 1], cl[:, 2]]
        P = d["P"]
        s = 0.0
        for _ in range(8):
            H = (P - P.mean(0)).T @ (P * (1.0 + 1e-3 * v[:, None]))
            U, _, Vt = np.linalg.svd(H)
            s += float(U[0, 0] * Vt[0, 0])
        return float(edges[0, 0]) + float(zn[0]) + s

    def run_ms(self) -> float:
        """Wall-clock ms of one calibration chunk (``repeats`` times the basic kernel mix)."""
        t0 = time.perf_counter()
        for _ in range(self.repeats):
            self._chunk()
        return (time.perf_counter() - t0) * 1e3

    def warm_up(self, n: int = 3) -> None:
        for _ in range(n):
            self.run_ms()


class BetweenFrames:
    """Python's cyclic garbage collector, run between frames instead of inside them.

    A gen-2 collection walks the whole heap (pandas, pydantic, mitsuba's bindings: 60-70 ms here)
    and lands in whichever frame happens to allocate when it is due: in a 10-frame gate run it
    lifted one frame from 11 to 71 ms and the run's mean latency ratio by 20 %, more than a 2x
    slowdown moved it (measured with ``gc.callbacks``). As ``timeit`` and pyperf do, the collector
    is off while a frame is timed. The heap that exists before the first frame is frozen
    (``gc.freeze``: it is the harness's, not the pipeline's), and what the frames allocate is
    collected after each frame, the generations in the ratios of CPython's default thresholds
    (gen 0 every frame, gen 1 every 10th, gen 2 every 100th); ``collect()`` returns its duration in
    ms, which the runner records as the ``gc`` stage, beside the frame time, never inside it."""

    SCHEDULE = ((100, 2), (10, 1), (1, 0))

    def __init__(self) -> None:
        self.frames = 0

    def collect(self) -> float:
        import gc

        self.frames += 1
        gen = next(g for every, g in self.SCHEDULE if self.frames % every == 0)
        t0 = time.perf_counter()
        gc.collect(gen)
        return (time.perf_counter() - t0) * 1e3


@contextlib.contextmanager
def gc_between_frames() -> Iterator[BetweenFrames]:
    """The block's frames run with the collector off and the earlier heap frozen (both restored)."""
    import gc

    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield BetweenFrames()
    finally:
        gc.unfreeze()
        if was_enabled:
            gc.enable()
