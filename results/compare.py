"""Compare two scorecards metric by metric, and gate a candidate against a baseline.

Verdicts: ``worse`` / ``better`` (beyond the tolerance), ``within noise``, ``newly failing`` (a value
before, a failure now), ``not comparable`` (another metric version, other inputs, a partial
run against another run, or a rate from another machine), ``not applicable``. Tolerance rules:
|b - a| <= max(abs, rel * |a|).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import pandas as pd

from harness.core.fileio import same_truth
from metrics.scorecard import FAILED, NOT_APPLICABLE, Measurement, Scorecard

# Relative tolerance of the calibrated latency (frame time / calibration time), from its measured
# spread over reruns, idle and with both cores loaded: `python benchmarks/gate_latency.py`.
LATENCY_RATIO_TOLERANCE = 0.5
# (pattern, abs, rel): the first matching pattern applies
DEFAULT_RULES: tuple[tuple[str, float, float], ...] = (
    ("count.*", 1.0, 0.1),
    ("availability", 0.03, 0.0),
    ("requirement.fraction*", 0.05, 0.0),
    ("requirement.pass*", 0.0, 0.0),
    ("t_err_m.*", 0.002, 0.25),
    ("t_err_pct.*", 0.05, 0.25),
    ("r_err_deg.*", 0.05, 0.25),
    ("latency_ratio.*", 0.0, LATENCY_RATIO_TOLERANCE),
    ("latency.*", 2.0, 0.5),
    ("rate.*", 0.05, 0.5),
    ("*", 1e-9, 0.1),
)
# raw wall-clock figures: compared only on the same machine (latency_ratio.* is machine-independent)
RATE_PATTERNS = ("latency.*", "rate.*")


@dataclass(frozen=True)
class Verdict:
    metric: str
    a: float | None
    b: float | None
    verdict: str
    unit: str


def matches(name: str, pattern: str) -> bool:
    """Glob match where only ``*`` is special (metric names contain brackets)."""
    return re.fullmatch(".*".join(re.escape(p) for p in pattern.split("*")), name) is not None


def tolerance(metric: str, rules=DEFAULT_RULES) -> tuple[float, float]:
    for pat, a, r in rules:
        if matches(metric, pat):
            return a, r
    return 0.0, 0.0


def judge(name: str, a: Measurement | None, b: Measurement | None, rules=DEFAULT_RULES) -> str:
    if a is None or b is None:
        return "not comparable"
    if a.status == NOT_APPLICABLE or b.status == NOT_APPLICABLE:
        return "not applicable" if a.status == b.status else "not comparable"
    if b.status == FAILED:
        return "within noise" if a.status == FAILED else "newly failing"
    if a.status == FAILED:
        return "better"
    if a.better == "none":
        return "within noise"
    tol_abs, tol_rel = tolerance(name, rules)
    d = b.value - a.value
    if abs(d) <= max(tol_abs, tol_rel * abs(a.value)):
        return "within noise"
    worse = d > 0 if a.better == "lower" else d < 0
    return "worse" if worse else "better"


def compare(a: Scorecard, b: Scorecard, same_machine: bool = True, rules=DEFAULT_RULES) -> pd.DataFrame:
    """Per-metric verdicts of B against A."""
    reason = ""
    if a.metric_version != b.metric_version:
        reason = f"metric version {a.metric_version} vs {b.metric_version}"
    elif not same_truth(a.inputs, b.inputs):
        reason = "different input (truth) hashes"
    elif not (a.complete and b.complete) and a.run != b.run:
        reason = f"a partial run is not ranked against another (A: {a.completeness()}; B: {b.completeness()})"
    rows = []
    for name in sorted(set(a.measurements) | set(b.measurements)):
        ma, mb = a.measurements.get(name), b.measurements.get(name)
        if reason or (not same_machine and any(matches(name, p) for p in RATE_PATTERNS)):
            v = "not comparable"
        else:
            v = judge(name, ma, mb, rules)
        unit = (mb or ma).unit
        rows.append(Verdict(name, ma.value if ma else None, mb.value if mb else None, v, unit))
    df = pd.DataFrame([r.__dict__ for r in rows])
    df.attrs["not_comparable_reason"] = reason
    return df


def regressions(table: pd.DataFrame) -> pd.DataFrame:
    return table[table["verdict"].isin(["worse", "newly failing", "below floor"])]
