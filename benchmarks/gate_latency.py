"""Reruns of the unchanged CI gate, idle and with both cores loaded, plus an injected slowdown.

Each rerun is the real command (``proxbench gate --suite SUITE --baseline BASELINE``) in a fresh
process; the sequences come from the cache after the first. A "loaded" rerun starts one busy-loop
process per core first and kills them by PID when the gate returns. The "slow" rerun uses the same
suite with ``fault_injection.delay_factor: 2`` (every frame sleeps as long as it worked), which the
gate must fail. Printed: verdict per rerun and, per entry, the raw p50 frame time, the calibration
time and their ratio; then the ratio's spread, from which ``LATENCY_RATIO_TOLERANCE`` is chosen.

    .venv/bin/python benchmarks/gate_latency.py [--idle 7] [--loaded 3] [--slow 1]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from algorithms.config import VARIANTS_DIR  # noqa: E402
from harness.results_cli import load_suite  # noqa: E402
from results.compare import LATENCY_RATIO_TOLERANCE  # noqa: E402
from results.gate import baseline_runs  # noqa: E402

BUSY = "while True:\n    pass\n"
FIGS = ("latency.p50_ms[total]", "latency.p50_ms[calibration]", "latency_ratio.mean[total]")


def start_load(n: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(n)]


def stop_load(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        os.kill(p.pid, 9)
        p.wait()


def faulty_suite(suite: dict, tmp: Path, tag: str, faults: dict) -> Path:
    """The same suite with every entry's variant given the ``fault_injection`` settings ``faults``
    (variant files ``<entry>-<tag>.yaml`` and the suite ``<tag>.yaml`` under ``tmp``)."""
    out = json.loads(json.dumps(suite))
    for key, e in out["entries"].items():
        name = e.get("variant", "default")
        src = Path(name) if Path(name).suffix else VARIANTS_DIR / f"{name}.yaml"
        v = yaml.safe_load(src.read_text()) or {}
        v["name"] = f"{src.stem}-{tag}"
        v.setdefault("fault_injection", {}).update(faults)
        (tmp / f"{key}-{tag}.yaml").write_text(yaml.safe_dump(v))
        e["variant"] = str(tmp / f"{key}-{tag}.yaml")
    (tmp / f"{tag}.yaml").write_text(yaml.safe_dump(out))
    return tmp / f"{tag}.yaml"


def slow_suite(suite: dict, tmp: Path) -> Path:
    """The same suite with every entry's variant slowed down 2x by a per-frame sleep."""
    return faulty_suite(suite, tmp, "slow", {"delay_factor": 2.0})


def gate_once(suite_arg: str, baseline: Path, runs: Path, cache: str | None) -> tuple[int, str, dict]:
    cmd = [
        str(ROOT / ".venv/bin/proxbench"),
        "gate",
        "--suite",
        suite_arg,
        "--baseline",
        str(baseline),
        "--runs",
        str(runs),
    ]
    if cache:
        cmd += ["--cache", cache]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    figs = {}
    for d in sorted(runs.iterdir()) if runs.is_dir() else []:
        card = d / "scorecard.json"
        if card.is_file():
            m = json.loads(card.read_text())["measurements"]
            figs[d.name] = [m.get(f, {}).get("value") for f in FIGS]
    verdict = next((ln for ln in p.stdout.splitlines() if ln.startswith("gate:")), "gate: (no verdict)")
    regress = [ln for ln in p.stdout.splitlines() if ln.startswith("REGRESSION")]
    return p.returncode, verdict + ("" if not regress else "  " + "; ".join(regress)), figs


KINDS = ("idle", "loaded", "slow")


def summarise(rows: list[tuple[str, int, dict]], base: dict) -> None:
    """Per entry: the ratio now / baseline, min and max for each kind of rerun; then the verdict counts."""
    print(f"\ncalibrated latency now / baseline per entry (gate tolerance +{LATENCY_RATIO_TOLERANCE:.0%}):")
    print(f"{'entry':<8} {'baseline':>8} " + " ".join(f"{k + ' min/max':>16}" for k in KINDS))
    for key, runs in sorted(baseline_runs(base).items()):
        values = [c.measurements[FIGS[2]].value for c in runs.cards if FIGS[2] in c.measurements]
        b = float(np.median([v for v in values if v])) if any(values) else None
        if not b:
            continue
        cells = []
        for kind in KINDS:
            # each seed's run folder is <entry>-s<i>
            r = [
                x[2] / b for k, _, f in rows if k == kind for d, x in f.items() if d.rsplit("-s", 1)[0] == key and x[2]
            ]
            cells.append(f"{min(r):.2f}/{max(r):.2f}" if r else "-")
        print(f"{key:<8} {b:>8.2f} " + " ".join(f"{c:>16}" for c in cells))
    ok = {k: sum(c == 0 for kk, c, _ in rows if kk == k) for k in KINDS}
    n = {k: sum(kk == k for kk, _, _ in rows) for k in KINDS}
    print(
        f"\nunchanged gate passed {ok['idle'] + ok['loaded']} of {n['idle'] + n['loaded']} "
        f"(idle {ok['idle']}/{n['idle']}, loaded {ok['loaded']}/{n['loaded']}); "
        f"slowed 2x failed {n['slow'] - ok['slow']} of {n['slow']}"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="ci")
    ap.add_argument("--baseline", type=Path, default=ROOT / "results/baselines/ci.json")
    ap.add_argument("--idle", type=int, default=7)
    ap.add_argument("--loaded", type=int, default=3)
    ap.add_argument("--slow", type=int, default=1)
    ap.add_argument("--cache", default=None)
    args = ap.parse_args()
    base = json.loads(args.baseline.read_text())
    suite = load_suite(args.suite)
    plan = ["idle"] * args.idle + ["loaded"] * args.loaded + ["slow"] * args.slow
    rows = []
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        slow = str(slow_suite(suite, tmp))
        for i, kind in enumerate(plan):
            load = start_load(os.cpu_count() or 2) if kind == "loaded" else []
            try:
                code, verdict, figs = gate_once(
                    slow if kind == "slow" else args.suite, args.baseline, tmp / f"runs{i}", args.cache
                )
            finally:
                stop_load(load)
            rows.append((kind, code, figs))
            cells = "  ".join(
                f"{k}: {f[0]:.1f} ms / {f[1]:.2f} ms, ratio {f[2]:.2f}" for k, f in figs.items() if None not in f
            )
            print(f"{i + 1:>2} {kind:<6} exit {code}  {cells}\n   {verdict}", flush=True)
    summarise(rows, base)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
