"""False-alarm rate and power of the statistical gate: the unchanged gate rerun on fresh seeds.

Each rerun is the real command, ``proxbench gate --suite SUITE --baseline BASELINE --seed-set K``,
in a fresh process, on seed sets the baseline was not built on (K = 1, 2, ...). ``--parallel 2``
runs two reruns at a time, each under the other's load; ``--loaded N`` more reruns run one at a
time with a busy loop on every core. Then one rerun of the same suite with a constant 2 cm
translation bias on every output pose (``fault_injection.pose_bias_m``), which the gate must fail.
Printed: each rerun's verdict and regressions, the pass count, and per entry the spread over all
fresh-seed runs of every floored metric.

    .venv/bin/python benchmarks/gate_stats.py [--reruns 20] [--parallel 2] [--loaded 2] [--work DIR]

``--rejudge`` runs nothing: it judges the run folders a previous call left in ``--work`` again
(the biased set's too), with today's gate code and baseline (produce, then score: a change of the statistics is measured
in seconds on the same runs).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.gate_latency import faulty_suite  # noqa: E402
from harness.results_cli import load_suite  # noqa: E402

BUSY = "while True:\n    pass\n"


def biased_suite(suite: dict, work: Path, bias_m: float) -> Path:
    """The same suite with every entry's variant given a constant camera-frame bias of ``bias_m``."""
    return faulty_suite(suite, work, "biased", {"pose_bias_m": [bias_m, 0.0, 0.0]})


def gate(suite: str, baseline: Path, seed_set: int, runs: Path, cache: str | None, load: int = 0) -> dict:
    cmd = [str(ROOT / ".venv/bin/proxbench"), "gate", "--suite", suite, "--baseline", str(baseline)]
    cmd += ["--seed-set", str(seed_set), "--runs", str(runs)] + (["--cache", cache] if cache else [])
    busy = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(load)]
    try:
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    finally:
        for b in busy:
            b.kill()
            b.wait()
    lines = p.stdout.splitlines()
    verdict = next((ln for ln in lines if ln.startswith("gate:")), "gate: (no verdict) " + p.stderr[-300:])
    bad = [ln for ln in lines if ln.startswith(("REGRESSION", "FLOOR"))]
    return {"seed_set": seed_set, "exit": p.returncode, "verdict": verdict, "regressions": bad, "runs": str(runs)}


def rejudge(suite: dict, baseline_path: Path, seed_set: int, runs: Path) -> dict:
    """The verdict of the gate on run folders that exist, without running anything."""
    from harness.results_cli import entry_definition, entry_seeds, machine_id, run_folder
    from results.gate import EntryRuns, evaluate, load_baseline
    from results.store import load_scorecard

    cards = {}
    for key, e in suite["entries"].items():
        seeds = entry_seeds(key, e.get("seeds") or 1, seed_set)
        paths = [run_folder(runs, key, i) for i in range(len(seeds))]
        cards[key] = EntryRuns([load_scorecard(q) for q in paths], seeds, entry_definition(e))
    floors = {k: e["floors"] for k, e in suite["entries"].items() if e.get("floors")}
    table, code = evaluate(cards, load_baseline(baseline_path), machine_id(), floors)
    bad = table[table["verdict"].isin(["worse", "newly failing", "below floor"])]
    lines = [f"{r.verdict.upper()} {r.entry}: {r.metric} ({r.a} -> {r.b})" for r in bad.itertuples()]
    return {"seed_set": seed_set, "exit": code, "verdict": f"gate: {'FAIL' if code else 'pass'}", "regressions": lines}


def floor_spread(suite: dict, results: list[dict]) -> list[str]:
    """Per entry and floored metric: min, p10 and median over every fresh-seed run."""
    lines = []
    for key, e in suite["entries"].items():
        for metric in sorted(e.get("floors", {})):
            v = []
            for r in results:
                for card in sorted(Path(r["runs"]).glob(f"{key}-s*/scorecard.json")):
                    x = json.loads(card.read_text())["measurements"].get(metric, {}).get("value")
                    v.append(np.nan if x is None else x)
            v = np.array(v, float)
            if len(v):
                q = np.nanpercentile(v, [0, 10, 50, 100]) if np.isfinite(v).any() else [np.nan] * 4
                lines.append(
                    f"  {key:<7} {metric:<30} runs {len(v):3d}  min {q[0]:.3f}  p10 {q[1]:.3f}  "
                    f"median {q[2]:.3f}  max {q[3]:.3f}  floor {e['floors'][metric]}"
                )
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="ci")
    ap.add_argument("--baseline", type=Path, default=ROOT / "results/baselines/ci.json")
    ap.add_argument("--reruns", type=int, default=20)
    ap.add_argument("--parallel", type=int, default=2)
    ap.add_argument("--loaded", type=int, default=2)
    ap.add_argument("--bias-m", type=float, default=0.02)
    ap.add_argument("--cache", default=None)
    ap.add_argument("--work", type=Path, default=Path("/tmp/proxbench-gate-stats"))
    ap.add_argument("--rejudge", action="store_true", help="judge the run folders in --work again; run nothing")
    args = ap.parse_args()
    if args.rejudge:
        return rejudge_all(args)
    args.work.mkdir(parents=True, exist_ok=True)
    suite = load_suite(args.suite)
    ncpu = os.cpu_count() or 2

    def one(k: int, load: int = 0) -> dict:
        r = gate(args.suite, args.baseline, k, args.work / f"runs{k}", args.cache, load)
        kind = "loaded" if load else f"x{args.parallel}"
        r["kind"] = kind
        print(f"seed set {k:2d} ({kind}): exit {r['exit']}  {r['verdict']}", flush=True)
        for line in r["regressions"]:
            print(f"    {line}", flush=True)
        return r

    with ThreadPoolExecutor(args.parallel) as pool:
        results = list(pool.map(one, range(1, args.reruns + 1)))
    results += [one(k, ncpu) for k in range(args.reruns + 1, args.reruns + 1 + args.loaded)]
    k_bias = args.reruns + args.loaded + 1
    suite_b = str(biased_suite(suite, args.work, args.bias_m))
    biased = gate(suite_b, args.baseline, k_bias, args.work / f"runs{k_bias}-biased", args.cache)
    print(f"seed set {k_bias:2d} (bias {args.bias_m * 100:.0f} cm): exit {biased['exit']}  {biased['verdict']}")
    for line in biased["regressions"]:
        print(f"    {line}")
    passed = {kind: sum(r["exit"] == 0 for r in results if r["kind"] == kind) for kind in {r["kind"] for r in results}}
    total = {kind: sum(r["kind"] == kind for r in results) for kind in passed}
    print(
        f"\nunchanged gate on fresh seeds passed {sum(passed.values())} of {len(results)} "
        f"({', '.join(f'{k} {passed[k]}/{total[k]}' for k in sorted(passed))}); "
        f"{args.bias_m * 100:.0f} cm bias {'caught' if biased['exit'] == 1 else 'NOT caught'} (exit {biased['exit']})"
    )
    print("floored metrics over all fresh-seed runs:")
    print("\n".join(floor_spread(suite, results)))
    (args.work / "results.json").write_text(json.dumps([*results, biased], indent=1))
    return 0


def rejudge_all(args) -> int:
    suite = load_suite(args.suite)
    n = 0
    sets = sorted(int(p.name[4:]) for p in args.work.glob("runs*") if p.name[4:].isdigit())
    for k in sets:
        try:
            r = rejudge(suite, args.baseline, k, args.work / f"runs{k}")
        except (FileNotFoundError, ValueError) as e:  # a set still running, or never finished
            print(f"seed set {k:2d}: not judged ({e})")
            continue
        n += r["exit"] == 0
        print(f"seed set {k:2d}: {r['verdict']}" + "".join(f"\n    {line}" for line in r["regressions"]))
    print(f"\nunchanged gate, judged again: passed {n} of the fresh seed sets above")
    for runs in sorted(args.work.glob("runs*-biased")):  # the power check, judged again too
        k = int(runs.name[4:].split("-")[0])
        r = rejudge(load_suite(str(args.work / "biased.yaml")), args.baseline, k, runs)
        print(f"seed set {k:2d} (biased): {r['verdict']}, {'caught' if r['exit'] else 'NOT caught'}")
        print("".join(f"    {line}\n" for line in r["regressions"]), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
