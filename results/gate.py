"""The CI regression gate: a suite's scorecards against a committed baseline.

The baseline file holds, per suite entry, the scorecard's measurements, its metric version and
input hashes, the machine it was made on and the tolerance rules. Only the gated metrics are
judged; rates only when the machine is the same.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from metrics.scorecard import Scorecard
from results.compare import DEFAULT_RULES, compare, matches, regressions

GATED = (
    "availability", "count.*", "t_err_m.p50*", "r_err_deg.p50*", "requirement.fraction*",
    "false_acquisitions", "divergences", "track_losses", "supervisor.chatter", "latency.p50_ms[total]",
)  # fmt: skip


def gated(name: str, patterns=GATED) -> bool:
    return any(matches(name, p) for p in patterns)


def make_baseline(cards: dict[str, Scorecard], machine: str, suite: str) -> dict:
    return {"suite": suite, "machine": machine, "gated": list(GATED),
            "rules": [list(r) for r in DEFAULT_RULES],
            "entries": {k: json.loads(c.to_json()) for k, c in sorted(cards.items())}}  # fmt: skip


def evaluate(cards: dict[str, Scorecard], baseline: dict, machine: str) -> tuple[pd.DataFrame, int]:
    """All verdicts (entry, metric, a, b, verdict) of the gated metrics, and the exit code (1 on a
    regression or a missing entry)."""
    rules = tuple(tuple(r) for r in baseline.get("rules", DEFAULT_RULES))
    patterns = tuple(baseline.get("gated", GATED))
    same = baseline.get("machine") == machine
    parts, missing = [], []
    for key, ref in baseline["entries"].items():
        if key not in cards:
            missing.append(key)
            continue
        t = compare(Scorecard.from_json(json.dumps(ref)), cards[key], same_machine=same, rules=rules)
        t = t[t["metric"].map(lambda m: gated(m, patterns))].assign(entry=key)
        parts.append(t)
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["entry", "metric", "verdict"])
    code = 1 if missing or len(regressions(table)) else 0
    table.attrs["missing"] = missing
    return table, code


def load_baseline(path: Path) -> dict:
    return json.loads(Path(path).read_text())
