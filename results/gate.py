"""The CI regression gate: a suite's scorecards against a committed baseline.

The baseline file holds, per suite entry, the scorecard's measurements, its metric version and
input hashes, the machine it was made on and the tolerance rules. Only the gated metrics are
judged. Latency is gated only as ``latency_ratio.mean[total]`` (frame time over a calibration
workload timed right after each frame, ``harness.calibration``), which holds on a slower or loaded
machine; raw wall-clock latency is reported beside it, never gated.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from harness.core.errors import UsageError
from harness.core.fileio import DamagedFileError
from metrics.scorecard import NOT_APPLICABLE, Scorecard
from results.compare import DEFAULT_RULES, compare, matches, regressions

GATED = (
    "availability",
    "count.*",
    "t_err_m.p50*",
    "r_err_deg.p50*",
    "requirement.fraction*",
    "false_acquisitions",
    "divergences",
    "track_losses",
    "supervisor.chatter",
    "latency_ratio.mean[total]",
)


def gated(name: str, patterns=GATED) -> bool:
    return any(matches(name, p) for p in patterns)


def make_baseline(cards: dict[str, Scorecard], machine: str, suite: str) -> dict:
    return {
        "suite": suite,
        "machine": machine,
        "gated": list(GATED),
        "rules": [list(r) for r in DEFAULT_RULES],
        "entries": {k: json.loads(c.to_json()) for k, c in sorted(cards.items())},
    }


def check_floors(cards: dict[str, Scorecard], floors: dict[str, dict[str, dict[str, float]]]) -> pd.DataFrame:
    """Absolute requirements, whatever the baseline says: ``floors[entry][metric] = {"min": x}`` or
    ``{"max": x}``. Verdict ``below floor`` (a regression) when the value breaks the bound, is missing
    or failed; ``meets floor``; ``not applicable`` when the metric does not apply to the run."""
    rows = []
    for key, bounds in sorted(floors.items()):
        card = cards.get(key)
        for metric, b in sorted(bounds.items()):
            unknown = set(b) - {"min", "max"}
            if unknown or not b:
                raise ValueError(f"floor {key}/{metric}: use 'min' and/or 'max' (got {sorted(b)})")
            m = card.measurements.get(metric) if card is not None else None
            text = ", ".join(f"{k} {v:g}" for k, v in sorted(b.items()))
            if m is not None and m.status == NOT_APPLICABLE:
                verdict = "not applicable"
            elif m is None or m.value is None:
                verdict = "below floor"
            else:
                ok = m.value >= b.get("min", -np.inf) and m.value <= b.get("max", np.inf)
                verdict = "meets floor" if ok else "below floor"
            rows.append(
                {
                    "entry": key,
                    "metric": metric,
                    "a": None,
                    "b": m.value if m else None,
                    "verdict": verdict,
                    "unit": m.unit if m else "",
                    "floor": text,
                }
            )
    return pd.DataFrame(rows, columns=["entry", "metric", "a", "b", "verdict", "unit", "floor"])


def evaluate(
    cards: dict[str, Scorecard], baseline: dict, machine: str, floors: dict | None = None
) -> tuple[pd.DataFrame, int]:
    """All verdicts (entry, metric, a, b, verdict) of the gated metrics and of the floors, and the
    exit code (1 on a regression, a floor broken or a missing entry)."""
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
    if floors:
        parts.append(check_floors(cards, floors))
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["entry", "metric", "verdict"])
    compared = table["verdict"].isin(["within noise", "better", "worse", "newly failing"])
    empty = [k for k in baseline["entries"] if k in cards and not compared[table["entry"] == k].any()]
    if not baseline["entries"]:
        empty = ["(the baseline has no entries)"]
    code = 1 if missing or empty or len(regressions(table)) else 0
    table.attrs["missing"] = missing
    table.attrs["nothing_compared"] = empty  # an entry none of whose metrics could be compared fails
    return table, code


def load_baseline(path: Path) -> dict:
    """The baseline file, checked: a missing or damaged baseline is an error, never an empty pass."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"baseline: no file {path} (make one with --update-baseline)")
    try:
        b = json.loads(path.read_text())
        entries = b["entries"]
        for ref in entries.values():
            Scorecard.from_json(json.dumps(ref))
    except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        raise DamagedFileError(path, "not a proxbench baseline (JSON with scorecards under 'entries')") from None
    if not isinstance(entries, dict):
        raise DamagedFileError(path, "'entries' is not a mapping")
    return b


LATENCY_FIGURES = ("latency.p50_ms[total]", "latency.p50_ms[calibration]", "latency_ratio.mean[total]")


def latency_lines(cards: dict[str, Scorecard], baseline: dict, table: pd.DataFrame) -> list[str]:
    """Per entry: frame time, calibration time and their ratio, baseline -> now, and the ratio's verdict."""
    lines = []
    for key, card in sorted(cards.items()):
        ref = baseline.get("entries", {}).get(key, {}).get("measurements", {})
        now = [card.measurements.get(m) for m in LATENCY_FIGURES]
        was = [ref.get(m, {}).get("value") for m in LATENCY_FIGURES]
        v = table[(table["entry"] == key) & (table["metric"] == LATENCY_FIGURES[2])]["verdict"]
        verdict = v.iloc[0] if len(v) else "not gated"
        f = [fmt_value(w) + " -> " + fmt_value(n.value if n else None) for w, n in zip(was, now, strict=True)]
        lines.append(
            f"latency {key}: frame p50 {f[0]} ms, calibration p50 {f[1]} ms, "
            f"frame/calibration (mean) {f[2]} ({verdict})"
        )
    return lines


def fmt_value(v) -> str:
    return "None" if v is None or v != v else f"{v:.4g}"
