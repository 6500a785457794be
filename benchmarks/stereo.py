"""Sparse stereo speed on rendered 1024x768 pairs at N = 2000 (target: <= 50 ms per pair).

Renders a short ``medium_approach`` (cached under --cache) and times each matcher per pair, after
two frames of warm-up for the threshold control; prints per-stage medians and the point count.

    .venv/bin/python benchmarks/stereo.py [--frames 24] [--cache DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from algorithms.base import STEREO
from algorithms.components import build
from harness import render_job
from renderers.sequence_io import SequenceReader


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "proxbench-bench-cache")
    args = ap.parse_args()
    sc = render_job.prepare("medium_approach", {"frames": args.frames, "render": {"spp": 8}})
    res = render_job.render(sc, args.cache, progress=False)
    seq = SequenceReader(res.path)
    frames = [seq.frame(i) for i in range(len(seq))]
    W, H = frames[0].left.shape[1], frames[0].left.shape[0]
    print(f"# {len(frames)} pairs of {W}x{H} from medium_approach (20 m -> 2 m), one process, N = 2000")
    print(f"{'matcher':<8} {'median ms':>10} {'p95 ms':>8} {'points':>7}  stages (median ms)")
    for name in ("edges", "sgbm"):
        st = build(STEREO, name, {"n_points": 2000}, rig=seq.rig)
        for f in frames[:2]:
            st.compute(f)
        st.reset()
        ms, n, stages = [], [], {}
        for f in frames:
            best = np.inf
            for _ in range(2):  # best of two: the second run sees the same threshold state
                state = (getattr(st, "high", None), getattr(st, "_last_disp", None))
                t0 = time.perf_counter()
                c = st.compute(f)
                best = min(best, (time.perf_counter() - t0) * 1e3)
                if state[0] is not None:
                    st.high, st._last_disp = state
            st.compute(f)  # advance the control law once per frame
            ms.append(best)
            n.append(len(c))
            for k, v in c.stage_ms.items():
                stages.setdefault(k, []).append(v)
        stage_txt = ", ".join(f"{k} {np.median(v):.1f}" for k, v in stages.items())
        print(f"{name:<8} {np.median(ms):>10.1f} {np.percentile(ms, 95):>8.1f} {int(np.median(n)):>7}  {stage_txt}")


if __name__ == "__main__":
    main()
