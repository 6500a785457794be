"""Short-range speed on rendered 1024x768 frames, one thread: windowed tracking (target >= 100 Hz)
and full-image acquisition (target >= 20 Hz), against the seed's 10 Hz with 5-10 features.

    .venv/bin/python benchmarks/targets.py [--frames 30] [--cache DIR]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from algorithms.targets import DotTracker, DotTrackerConfig
from harness import render_job
from renderers.sequence_io import SequenceReader


def best_of(fn, n=3) -> float:
    t = np.inf
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "proxbench-bench-cache")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    sc = render_job.prepare("short_capture", {"frames": args.frames, "render": {"spp": 8}})
    seq = SequenceReader(render_job.render(sc, args.cache, progress=False).path)
    frames = [seq.frame(i) for i in range(len(seq))]
    H, W = frames[0].left.shape
    print(f"# short_capture, {len(frames)} rendered frames {W}x{H} (2 m -> 0.2 m), one thread, best of 3 per frame")
    for label, rig in (("left camera only", None), ("with the right camera's refinement", seq.rig)):
        full, win, dots = measure(DotTracker(DotTrackerConfig(), sc.model, seq.rig.left, rig=rig), frames)
        print(f"{label}:")
        print(
            f"  full-image acquisition: median {1e3 * np.median(full):.1f} ms = {1 / np.median(full):.0f} Hz "
            f"(p95 {1e3 * np.percentile(full, 95):.1f} ms)"
        )
        print(
            f"  windowed tracking:      median {1e3 * np.median(win):.2f} ms = {1 / np.median(win):.0f} Hz "
            f"(p95 {1e3 * np.percentile(win, 95):.2f} ms), median {np.median(dots):.0f} dots; "
            f"{0.1 / np.median(win):.0f}x the seed's 10 Hz"
        )


def measure(tr, frames):
    full, win, dots = [], [], []
    for f in frames:
        tr.reset()
        full.append(best_of(lambda f=f: (tr.reset(), tr.step(f.left, f.bit_depth, f.t_s, f.right))))
        r0 = tr.step(f.left, f.bit_depth, f.t_s, f.right)  # acquire, then time a windowed step on the same frame
        if not r0.ok:
            continue
        state = (tr.predictor.t_s, tr.predictor.T.copy(), tr.predictor.v_mps.copy(), tr.predictor.omega_rps.copy())

        def windowed(f=f, state=state):
            tr.predictor.t_s, tr.predictor.T, tr.predictor.v_mps, tr.predictor.omega_rps = (
                state[0],
                state[1].copy(),
                state[2].copy(),
                state[3].copy(),
            )
            return tr.step(f.left, f.bit_depth, f.t_s + 0.05, f.right)

        win.append(best_of(windowed))
        dots.append(windowed().n_dots)
    return full, win, dots


if __name__ == "__main__":
    main()
