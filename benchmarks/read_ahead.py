"""The pipeline over a cached sequence with frames read ahead on a thread, against reading each in
turn: wall time of ``run_sequence`` (best of N, alternating) and whether the estimates are the same
(every column but the timings).

    .venv/bin/python benchmarks/read_ahead.py [--scenario medium_approach] [--repeats 2]
    .venv/bin/python benchmarks/read_ahead.py --scenario full_approach --frames 160 --spp 8   # make demo's run
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness import render_job
from harness.experiment import prepare_entry
from harness.runner import READ_AHEAD, run_sequence

TIMING_COLUMNS = ("x_total_ms", "x_gc_ms")


def one_run(scenario: str, over: dict, cache: Path, depth: int, out: Path) -> tuple[float, pd.DataFrame]:
    entry = prepare_entry(scenario, over, "default", cache)
    seq = render_job.render(entry.scenario, cache, progress=False)
    t0 = time.perf_counter()
    paths = run_sequence(seq.path, entry.pipeline, out, {}, progress=False, read_ahead_frames=depth)
    wall = time.perf_counter() - t0
    est = pd.read_parquet(paths.root / "estimates.parquet")
    return wall, est.drop(columns=[c for c in TIMING_COLUMNS if c in est.columns])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="medium_approach")
    ap.add_argument("--cache", type=Path, default=Path("cache"))
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--frames", type=int)
    ap.add_argument("--spp", type=int)
    args = ap.parse_args()
    over = {"frames": args.frames} if args.frames else {}
    over |= {"render": {"spp": args.spp}} if args.spp else {}
    work = Path(tempfile.mkdtemp(prefix="proxbench-read-ahead-"))
    walls: dict[int, list[float]] = {0: [], READ_AHEAD: []}
    tables = {}
    for r in range(args.repeats):
        for depth in (0, READ_AHEAD):
            wall, est = one_run(args.scenario, over, args.cache, depth, work / f"d{depth}-r{r}")
            walls[depth].append(wall)
            tables.setdefault(depth, est)
    same = tables[0].equals(tables[READ_AHEAD])
    print(f"{args.scenario}: {len(tables[0])} frames; run_sequence wall s (best of {args.repeats})")
    print(f"  each frame in turn: {min(walls[0]):.2f}   read ahead ({READ_AHEAD}): {min(walls[READ_AHEAD]):.2f}")
    print(f"  read ahead / in turn: {min(walls[READ_AHEAD]) / min(walls[0]):.3f}; estimates identical: {same}")


if __name__ == "__main__":
    main()
