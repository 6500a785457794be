"""Time to summarise and to query a sweep of 1000 finished samples.

The sweep folder is synthetic in values but real in layout and size (``tests/sweep_fixtures.py``):
the nightly spec's plan (1000 samples), one results row per sample with every measurement a real
scorecard holds (as columns, with their statuses), and 60 per-frame rows per sample. Timed:
``proxbench sweep summary`` and ``proxbench query`` as commands (a fresh process each, so Python
start-up and imports count), and the same work in this process. Best of 3.

    .venv/bin/python benchmarks/sweep_results.py [--samples 1000] [--frames 60]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from results.sweep import load_results, sensitivity, summary  # noqa: E402
from results.sweep_query import query_sweeps  # noqa: E402
from scenarios.sweep import load_sweep  # noqa: E402
from tests.sweep_fixtures import synthetic_sweep  # noqa: E402

SQL = (
    'SELECT "target.mockup" AS mockup, count(*) AS frames, avg(t_err_m) AS mean_t_err_m '
    "FROM frames JOIN samples USING (sample_id) WHERE range_m < 10 GROUP BY 1 ORDER BY 1"
)


def make_sweep(folder: Path, n: int, k: int) -> None:
    spec = load_sweep(ROOT / "scenarios/sweeps/nightly.yaml").model_copy(update={"samples": n})
    synthetic_sweep(folder, spec, lambda t, rng: 0.3 + rng.gamma(2, 0.2, len(t)), frames_per_sample=k)


def best_of(fn, n: int = 3) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--frames", type=int, default=60)
    args = ap.parse_args()
    exe = str(ROOT / ".venv/bin/proxbench")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "sw"
        make_sweep(folder, args.samples, args.frames)
        res, _ = load_results(folder)
        print(f"sweep: {len(res)} samples x {res.shape[1]} columns, {len(res) * args.frames} frame rows")

        def cli(*a: str) -> None:
            subprocess.run([exe, *a], check=True, capture_output=True)

        def in_process_summary() -> None:
            r, m = load_results(folder)
            summary(r)
            sensitivity(r, [d["path"] for d in m["spec"]["dispersions"]])

        rows = [
            ("sweep summary (command)", best_of(lambda: cli("sweep", "summary", str(folder)))),
            ("sweep summary (in process)", best_of(in_process_summary)),
            ("query (command)", best_of(lambda: cli("query", SQL, "--runs", str(folder)))),
            ("query (in process: load tables + SQL)", best_of(lambda: query_sweeps(SQL, [folder]).fetchall())),
        ]
        start = [sys.executable, "-c", "import harness.cli"]
        rows.append(("start-up (python -c 'import harness.cli')", best_of(lambda: subprocess.run(start, check=True))))
        for name, t in rows:
            print(f"  {name:<44} {t:6.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
