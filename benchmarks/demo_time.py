"""``make demo``'s command on a cached install: wall time against another checkout, and the hash of
the estimates against the serial path.

Each repeat runs ``proxbench run full_approach --frames 160 --spp 8`` (make demo's command) once
with this checkout and, with ``--other DIR``, once with that checkout's own ``.venv`` (alternating,
so that a change in the machine's speed hits both; a round in which the host stole more than
``--max-steal`` of the CPU time is run again), each on a sequence cached beforehand (an
untimed first run renders it where it is missing). Then the same scenario once in this process
through the serial path (``run_sequence`` reading each frame in turn) and, with ``--stream``, once
streamed from a cold cache (``proxbench run`` rendering as it runs) and once from another cold
cache with ``--no-stream`` (render, then run), both timed. Printed: every wall
time, the medians and their ratio, and the ``estimates.parquet`` sha256 of every run of this
checkout (they must all be equal).

    .venv/bin/python benchmarks/demo_time.py [--other /path/to/old/checkout] [--repeats 3] [--stream]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.machine import cpu_ticks, steal_fraction  # noqa: E402
from harness.core.fileio import file_sha256  # noqa: E402

SCENARIO, FRAMES, SPP = "full_approach", 160, 8


def demo(root: Path, cache: Path, runs: Path, run_id: str, *extra: str) -> float:
    """Wall seconds of make demo's command run with ``root``'s install."""
    return timed_demo(root, cache, runs, run_id, *extra)[0]


def timed_demo(root: Path, cache: Path, runs: Path, run_id: str, *extra: str) -> tuple[float, float]:
    """(wall seconds, the share of the machine's CPU time stolen meanwhile) of make demo's command
    run with ``root``'s install into ``runs/run_id`` (replaced when there)."""
    cmd = [str(root / ".venv/bin/proxbench"), "run", SCENARIO, "--frames", str(FRAMES), "--spp", str(SPP)]
    cmd += ["--cache", str(cache), "--runs", str(runs), "--run-id", run_id, "--no-progress", *extra]
    shutil.rmtree(runs / run_id, ignore_errors=True)
    ticks = cpu_ticks()
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=root, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    return dt, steal_fraction(ticks, cpu_ticks())


def timed_pairs(sides: dict, work: Path, repeats: int, max_steal: float, tries: int) -> dict[str, list[float]]:
    """``repeats`` alternating runs of each side. A round in which a run had more than
    ``max_steal`` of the CPU stolen is printed and run again (up to ``tries`` rounds per repeat;
    the last is kept, marked)."""
    times: dict[str, list[float]] = {k: [] for k in sides}
    for r in range(repeats):
        for attempt in range(tries):
            got = {name: timed_demo(root, cache, work / name, f"r{r}") for name, (root, cache) in sides.items()}
            stolen = max(st for _, st in got.values())
            ok = not stolen > max_steal
            line = ", ".join(f"{name} {dt:.1f} s ({100 * st:.0f} % stolen)" for name, (dt, st) in got.items())
            last = attempt == tries - 1
            print(f"repeat {r}: {line}{'' if ok else ' (kept: last try)' if last else ' (run again)'}", flush=True)
            if ok or last:
                for name, (dt, _) in got.items():
                    times[name].append(dt)
                break
    return times


def serial_hash(cache: Path, runs: Path) -> str:
    """estimates.parquet sha256 of the same run through the serial path (each frame read in turn)."""
    from harness import render_job
    from harness.experiment import prepare_entry
    from harness.runner import run_sequence

    entry = prepare_entry(SCENARIO, render_job.cli_overrides(FRAMES, SPP, None), "default", cache)
    seq = render_job.render(entry.scenario, cache, progress=False)
    paths = run_sequence(seq.path, entry.pipeline, runs / "serial", {}, progress=False, read_ahead_frames=0)
    return file_sha256(paths.root / "estimates.parquet")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--other", type=Path, help="another checkout with its own .venv (e.g. the code before a change)")
    ap.add_argument("--cache", type=Path, default=ROOT / "cache", help="this checkout's cache")
    ap.add_argument("--other-cache", type=Path, help="the other checkout's cache (default: its ./cache)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--max-steal", type=float, default=0.02, help="a round with more CPU time stolen is run again")
    ap.add_argument("--tries", type=int, default=4, help="rounds per repeat at most")
    ap.add_argument("--stream", action="store_true", help="also one streamed run from a cold cache")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="proxbench-demo-time-"))
    sides = {"this": (ROOT, args.cache)}
    if args.other is not None:
        sides["other"] = (args.other.resolve(), args.other_cache or args.other.resolve() / "cache")
    try:
        for name, (root, cache) in sides.items():  # untimed: renders the sequence where it is missing
            demo(root, cache, work / name, "warm-up")
        times = timed_pairs(sides, work, args.repeats, args.max_steal, args.tries)
        med = {k: float(np.median(v)) for k, v in times.items()}
        for k, v in times.items():
            print(f"{k:5s} ({sides[k][0]}): median {med[k]:.1f} s over {len(v)}: {', '.join(f'{t:.1f}' for t in v)}")
        if "other" in med:
            ratio = med["this"] / med["other"]
            print(f"this / other: {ratio:.3f} ({100 * (1 - ratio):.1f} % shorter)")
        hashes = {f"r{r}": file_sha256(work / "this" / f"r{r}" / "estimates.parquet") for r in range(args.repeats)}
        hashes["serial"] = serial_hash(args.cache, work / "this")
        if args.stream:  # from cold caches: the render and the pipeline together, then one after the other
            t = demo(ROOT, work / "cold-1", work / "this", "streamed")
            print(f"cold cache, streamed (the pipeline beside the render): {t:.1f} s", flush=True)
            hashes["streamed"] = file_sha256(work / "this" / "streamed" / "estimates.parquet")
            shutil.rmtree(work / "cold-1")
            t = demo(ROOT, work / "cold-2", work / "this", "no-stream", "--no-stream")
            print(f"cold cache, --no-stream (render, then the pipeline): {t:.1f} s")
            hashes["no-stream"] = file_sha256(work / "this" / "no-stream" / "estimates.parquet")
        for k, h in hashes.items():
            print(f"estimates.parquet sha256, {k:8s}: {h}")
        print("estimates identical:", len(set(hashes.values())) == 1)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
