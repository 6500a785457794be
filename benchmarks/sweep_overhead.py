"""Engine overhead of ``proxbench sweep run`` and the worker/thread layout, measured.

The same valid samples of a sweep spec (default ``scenarios/sweeps/smoke.yaml``) run:
- one after another with ``proxbench run`` (all cores: Dr.Jit's default threads), each sample's
  resolved scenario written to a YAML file first;
- as ``proxbench sweep run`` on a LocalCluster with W workers x T Dr.Jit threads (1x2, 2x1, 2x2).
Every configuration starts from an empty cache, so each renders and runs the same work. Printed:
wall seconds per configuration (best of ``--repeats``) and the ratio to the sequential runs.

    .venv/bin/python benchmarks/sweep_overhead.py [--spec scenarios/sweeps/smoke.yaml] [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenarios.library import load_spec  # noqa: E402
from scenarios.sweep import load_sweep, plan  # noqa: E402

EXE = str(ROOT / ".venv/bin/proxbench")
LAYOUTS = ((1, 2), (2, 1), (2, 2))  # (workers, Dr.Jit threads per task)


def sequential(table, work: Path) -> float:
    files = []
    for r in table[table["status"] == "valid"].to_dict("records"):
        spec = load_spec(r["scenario"], json.loads(r["overrides"])).model_dump(mode="json")
        f = work / f"{r['sample_id']}.yaml"
        f.write_text(yaml.safe_dump(spec))
        files.append((f, r["variant"]))
    t0 = time.perf_counter()
    for f, variant in files:
        cmd = [EXE, "run", str(f), "--variant", variant, "--cache", str(work / "cache"), "--runs", str(work / "runs")]
        subprocess.run([*cmd, "--no-progress"], check=True, capture_output=True)
    return time.perf_counter() - t0


def swept(spec: Path, work: Path, workers: int, threads: int) -> float:
    cmd = [EXE, "sweep", "run", str(spec), "--out", str(work / "sw"), "--cache", str(work / "cache")]
    cmd += ["--workers", str(workers), "--threads", str(threads)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", type=Path, default=ROOT / "scenarios/sweeps/smoke.yaml")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    table = plan(load_sweep(args.spec), lambda s, o: None)
    n = int((table["status"] == "valid").sum())
    configs = [("sequential proxbench run", lambda w: sequential(table, w))]
    configs += [(f"sweep run {w}x{t}", lambda d, w=w, t=t: swept(args.spec, d, w, t)) for w, t in LAYOUTS]
    best = {}
    for rep in range(args.repeats):
        for name, fn in configs:
            work = Path(tempfile.mkdtemp(prefix="pb-overhead-"))
            try:
                dt = fn(work)
            finally:
                shutil.rmtree(work, ignore_errors=True)
            best[name] = min(best.get(name, dt), dt)
            print(f"  repeat {rep + 1}: {name:<26} {dt:7.1f} s", flush=True)
    ref = best["sequential proxbench run"]
    print(f"\n{n} samples of {args.spec.name}, best of {args.repeats}, empty cache each time:")
    print(f"{'configuration':<28} {'wall s':>8} {'/ sequential':>13}")
    for name, _ in configs:
        print(f"{name:<28} {best[name]:8.1f} {best[name] / ref:13.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
