"""The CI regression gate: a suite's runs against a committed baseline, as distributions over seeds.

Each suite entry runs on N seeds; its baseline holds the scorecards of ``baseline_seeds`` runs
(N or more; the first N seeds are the ones CI's seed set 0 draws), the entry's definition, the
machine it was made on and the tolerance rules. Two comparisons:

- **The same seeds** (CI: seed set 0, the baseline's first runs): run by run the same inputs, so a
  change is the code's. A gated metric regresses when the bootstrap 95 % interval of the median of
  the run-by-run differences (now minus baseline, in the worse direction) lies beyond the metric's
  tolerance: ``low > max(abs, rel * |median|)``.
- **Fresh seeds** (``--seed-set K``): the runs are a new sample of the same distribution. A metric
  regresses when the one-sided rank-sum test (exact permutation, ``metrics.ranktest``) gives
  p <= ``ALPHA`` (0.005) *and* the 95 % interval of the Hodges-Lehmann shift lies beyond the
  tolerance (``low > tol``, as for the same seeds). With 3 runs against the baseline's 12 the test
  needs the 3 runs to be worse in all but at most one of the 36 pairs. The bootstrap used before on
  3 against 3 runs rated a seed-to-seed spread as significant: 2 of 20 fresh-seed reruns of
  unchanged code failed on it. The shift's point estimate beyond the tolerance, used next, failed 1
  of the first 6 reruns of unchanged code: ``full``'s 5-2 m rotation median, shift 0.14 deg against
  a tolerance of 0.135, interval 0.04 .. 0.26 deg (issue 12's note).

A failed measurement counts as the worst value (``+inf``): when failing runs take the median, the
verdict is ``newly failing``. Latency is gated only as ``latency_ratio.mean[total]`` (frame time
over a calibration workload timed right after each frame, ``harness.calibration``), which holds on
a slower or loaded machine; raw wall-clock latency is reported beside it, never gated. Floors are
absolute and hold on every seed's run.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from harness.core.errors import UsageError
from harness.core.fileio import DamagedFileError, same_truth
from metrics.aggregate import paired_median_ci
from metrics.ranktest import rank_shift
from metrics.scorecard import FAILED, NOT_APPLICABLE, Measurement, Scorecard
from results.compare import DEFAULT_RULES, RATE_PATTERNS, matches, regressions, tolerance

BASELINE_FORMAT = 2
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
COLUMNS = ["entry", "metric", "a", "b", "ci_low", "ci_high", "verdict", "unit", "floor"]
# One-sided level of the rank-sum test on fresh seeds, per metric. A gate run judges ~70 metrics
# that move in about ten groups (per entry: accuracy, availability and rejections, failures,
# latency): 0.05 / 10 keeps the run's false-alarm rate near 5 %. With 3 runs against 12 it fires when
# at most one of the 36 pairs is in the baseline's favour (p = 1/455 or 2/455); a whole run of
# seeds shifted, as a 2 cm bias shifts every t_err, gives p = 1/455.
ALPHA = 0.005


@dataclass(frozen=True)
class EntryRuns:
    """One suite entry's runs: a scorecard per seed, the seeds (None: unknown, a format-1 baseline)
    and the entry's definition (scenario, variant, overrides) that the seeds were drawn for."""

    cards: list[Scorecard]
    seeds: list[int] | None = None
    spec: dict = field(default_factory=dict)


def _as_runs(x) -> EntryRuns:
    return x if isinstance(x, EntryRuns) else EntryRuns([x])


def gated(name: str, patterns=GATED) -> bool:
    return any(matches(name, p) for p in patterns)


def make_baseline(runs: dict, machine: str, suite: str) -> dict:
    entries = {}
    for k, r in sorted(runs.items()):
        r = _as_runs(r)
        entries[k] = {"seeds": r.seeds, "entry": r.spec, "cards": [json.loads(c.to_json()) for c in r.cards]}
    return {
        "format": BASELINE_FORMAT,
        "suite": suite,
        "machine": machine,
        "gated": list(GATED),
        "rules": [list(r) for r in DEFAULT_RULES],
        "entries": entries,
    }


def baseline_runs(baseline: dict) -> dict[str, EntryRuns]:
    """The baseline's entries as EntryRuns (a format-1 file: one scorecard per entry, seeds unknown)."""
    out = {}
    for k, e in baseline["entries"].items():
        if "cards" in e:
            cards = [Scorecard.from_json(json.dumps(c)) for c in e["cards"]]
            out[k] = EntryRuns(cards, e.get("seeds"), e.get("entry") or {})
        else:
            out[k] = EntryRuns([Scorecard.from_json(json.dumps(e))])
    return out


def matched_runs(a: EntryRuns, b: EntryRuns) -> EntryRuns | None:
    """A's runs on B's seeds, in B's order, when every seed of B is one of A's (CI's seed set 0
    against a baseline made on more seeds); A itself for a baseline that does not know its seeds
    (format 1); None when B ran on other seeds."""
    if a.seeds is None:
        return a
    if b.seeds is None or not set(b.seeds) <= set(a.seeds):
        return None
    where = {s: i for i, s in enumerate(a.seeds)}
    return EntryRuns([a.cards[where[s]] for s in b.seeds], list(b.seeds), a.spec)


def not_comparable_reason(a: EntryRuns, b: EntryRuns) -> str:
    """Why two entries' runs cannot be ranked ('' when they can)."""
    versions = {c.metric_version for c in a.cards} | {c.metric_version for c in b.cards}
    if len(versions) > 1:
        return f"metric versions {sorted(versions)}"
    if not all(c.complete for c in a.cards + b.cards):
        return "a partial run is not ranked"
    same = matched_runs(a, b)
    if same is not None:  # the same seeds: the same inputs, run by run
        if len(same.cards) != len(b.cards):
            return f"{len(same.cards)} baseline runs, {len(b.cards)} now"
        for ca, cb in zip(same.cards, b.cards, strict=True):
            if not same_truth(ca.inputs, cb.inputs):
                return "different input (truth) hashes"
        return ""
    if a.spec and b.spec and _inputs(a.spec) != _inputs(b.spec):  # other seeds: the same scenario inputs
        return "the suite entry's scenario or overrides changed since the baseline"
    return ""


def _inputs(spec: dict) -> dict:
    """What an entry's seeds are drawn for: scenario and overrides. The variant is the system under
    test: another variant (or injected faults) is what the gate compares; the number of seeds is
    the sample's size, not its distribution."""
    return {k: spec.get(k) for k in ("scenario", "overrides")}


def _worse_value(m: Measurement) -> float:
    if m.status == FAILED or m.value is None:
        return math.inf
    return float(m.value) if m.better == "lower" else -float(m.value)


def judge_samples(name: str, ma: list, mb: list, rules=DEFAULT_RULES, rng=None, paired: bool = False) -> dict:
    """Verdict of one metric over seeds: B's runs against A's (``Measurement | None`` per run).
    ``paired``: run i of A and of B had the same inputs (bootstrap of the median of differences);
    otherwise B is a fresh sample (rank-sum test and Hodges-Lehmann shift)."""
    row = {"metric": name, "a": None, "b": None, "ci_low": None, "ci_high": None, "unit": ""}
    if any(m is None for m in ma) or any(m is None for m in mb):
        return row | {"verdict": "not comparable"}
    row["unit"] = (mb or ma)[0].unit if (mb or ma) else ""
    a = [m for m in ma if m.status != NOT_APPLICABLE]
    b = [m for m in mb if m.status != NOT_APPLICABLE]
    if not a or not b:
        return row | {"verdict": "not applicable" if not a and not b else "not comparable"}
    row["a"], row["b"] = _median_ok(a), _median_ok(b)
    better = a[0].better
    if better == "none":
        return row | {"verdict": "within noise"}
    wa, wb = np.array([_worse_value(m) for m in a]), np.array([_worse_value(m) for m in b])
    tol_abs, tol_rel = tolerance(name, rules)
    finite = wa[np.isfinite(wa)]
    tol = max(tol_abs, tol_rel * abs(float(np.median(finite)))) if len(finite) else tol_abs
    if paired:
        _, lo, hi = paired_median_ci(wa, wb, rng=rng)
        worse, improved = lo > tol, hi < -tol
    else:
        r = rank_shift(wa, wb, rng=rng)
        lo, hi = r.low, r.high
        worse = r.p_worse <= ALPHA and r.low > tol
        improved = r.p_better <= ALPHA and r.high < -tol
    sign = 1.0 if better == "lower" else -1.0  # back to the metric's own direction: b - a
    row["ci_low"], row["ci_high"] = sorted([sign * lo, sign * hi])
    if worse:
        failing = np.isinf(np.median(wb)) and np.isfinite(np.median(wa))
        return row | {"verdict": "newly failing" if failing else "worse"}
    if improved:
        return row | {"verdict": "better"}
    return row | {"verdict": "within noise"}


def _median_ok(ms: list[Measurement]) -> float | None:
    v = [m.value for m in ms if m.status != FAILED and m.value is not None]
    return float(np.median(v)) if v else None


def compare_entry(a: EntryRuns, b: EntryRuns, same_machine: bool, rules=DEFAULT_RULES, patterns=GATED, seed=0):
    """Per gated metric of one entry: medians, the interval of their difference and the verdict."""
    reason = not_comparable_reason(a, b)
    same = matched_runs(a, b)
    a = same or a  # the same seeds: the baseline's runs on them, paired with B's
    names = sorted({n for c in a.cards + b.cards for n in c.measurements if gated(n, patterns)})
    rng = np.random.default_rng(seed)
    rows = []
    for name in names:
        if reason or (not same_machine and any(matches(name, p) for p in RATE_PATTERNS)):
            rows.append({"metric": name, "verdict": "not comparable"})
            continue
        ma = [c.measurements.get(name) for c in a.cards]
        mb = [c.measurements.get(name) for c in b.cards]
        rows.append(judge_samples(name, ma, mb, rules, rng, paired=same is not None))
    t = pd.DataFrame(rows, columns=[c for c in COLUMNS if c not in ("entry", "floor")])
    t.attrs["not_comparable_reason"] = reason
    return t


def check_floors(runs: dict, floors: dict[str, dict[str, dict[str, float]]]) -> pd.DataFrame:
    """Absolute requirements, whatever the baseline says: ``floors[entry][metric] = {"min": x}``
    and/or ``{"max": x}``, held by every seed's run (``"of": "every"``, the default) or by the
    median over seeds (``"of": "median"``). Verdict ``below floor`` (a regression) when the bound is
    broken or a value is missing or failed; ``meets floor``; ``not applicable`` when the metric
    applies to none of the runs. ``b`` is the worst run's value (or the median)."""
    rows = []
    for key, bounds in sorted(floors.items()):
        cards = _as_runs(runs[key]).cards if key in runs else []
        for metric, bd in sorted(bounds.items()):
            unknown = set(bd) - {"min", "max", "of"}
            if unknown or not set(bd) & {"min", "max"} or bd.get("of", "every") not in ("every", "median"):
                raise ValueError(f"floor {key}/{metric}: use 'min' and/or 'max', and 'of': every, median (got {bd})")
            ms = [c.measurements.get(metric) for c in cards]
            row = {"entry": key, "metric": metric, "floor": _floor_text(bd)}
            rows.append(row | _floor_verdict(ms, bd))
    return pd.DataFrame(rows, columns=COLUMNS)


def _floor_text(bd: dict) -> str:
    text = ", ".join(f"{k} {bd[k]:g}" for k in ("min", "max") if k in bd)
    return text + (" (median over seeds)" if bd.get("of") == "median" else "")


def _floor_verdict(ms: list, bd: dict) -> dict:
    lo, hi = bd.get("min", -np.inf), bd.get("max", np.inf)
    applicable = [m for m in ms if m is None or m.status != NOT_APPLICABLE]
    if ms and not applicable:
        return {"verdict": "not applicable", "unit": ms[0].unit}
    if not ms or any(m is None or m.value is None for m in applicable):
        return {"verdict": "below floor", "unit": next((m.unit for m in ms if m), "")}
    values = [m.value for m in applicable]
    if bd.get("of") == "median":
        values = [float(np.median(values))]
    worst = min(values) if "min" in bd else max(values)
    ok = all(lo <= v <= hi for v in values)
    return {"b": worst, "verdict": "meets floor" if ok else "below floor", "unit": applicable[0].unit}


def evaluate(runs: dict, baseline: dict, machine: str, floors: dict | None = None) -> tuple[pd.DataFrame, int]:
    """All verdicts (entry, metric, a, b, ci_low, ci_high, verdict) of the gated metrics and of the
    floors, and the exit code (1 on a regression, a floor broken, a missing entry or an entry of
    which nothing could be compared). ``runs[entry]`` is an EntryRuns (or one Scorecard)."""
    rules = tuple(tuple(r) for r in baseline.get("rules", DEFAULT_RULES))
    patterns = tuple(baseline.get("gated", GATED))
    same = baseline.get("machine") == machine
    parts, missing, reasons = [], [], {}
    for key, ref in baseline_runs(baseline).items():
        if key not in runs:
            missing.append(key)
            continue
        t = compare_entry(ref, _as_runs(runs[key]), same, rules, patterns)
        reasons[key] = t.attrs["not_comparable_reason"]
        parts.append(t.assign(entry=key))
    if floors:
        parts.append(check_floors(runs, floors))
    parts = [p for p in parts if len(p)]
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=COLUMNS)
    table = table.reindex(columns=COLUMNS)
    compared = table["verdict"].isin(["within noise", "better", "worse", "newly failing"])
    empty = [k for k in baseline["entries"] if k in runs and not compared[table["entry"] == k].any()]
    if not baseline["entries"]:
        empty = ["(the baseline has no entries)"]
    code = 1 if missing or empty or len(regressions(table)) else 0
    table.attrs["missing"] = missing
    table.attrs["nothing_compared"] = empty  # an entry none of whose metrics could be compared fails
    table.attrs["reasons"] = reasons
    return table, code


def load_baseline(path: Path) -> dict:
    """The baseline file, checked: a missing or damaged baseline is an error, never an empty pass."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"baseline: no file {path} (make one with --update-baseline)")
    try:
        b = json.loads(path.read_text())
        if not isinstance(b["entries"], dict):
            raise TypeError
        baseline_runs(b)
    except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        raise DamagedFileError(path, "not a proxbench baseline (JSON with scorecards under 'entries')") from None
    return b


LATENCY_FIGURES = ("latency.p50_ms[total]", "latency.p50_ms[calibration]", "latency_ratio.mean[total]")


def _median_figure(cards: list[Scorecard], name: str) -> float | None:
    v = [c.measurements[name].value for c in cards if name in c.measurements]
    v = [x for x in v if x is not None]
    return float(np.median(v)) if v else None


def latency_lines(runs: dict, baseline: dict, table: pd.DataFrame) -> list[str]:
    """Per entry: frame time, calibration time and their ratio (medians over seeds), baseline -> now,
    and the ratio's verdict."""
    ref = baseline_runs(baseline)
    lines = []
    for key, r in sorted(runs.items()):
        now = [_median_figure(_as_runs(r).cards, m) for m in LATENCY_FIGURES]
        was = [_median_figure(ref[key].cards, m) if key in ref else None for m in LATENCY_FIGURES]
        v = table[(table["entry"] == key) & (table["metric"] == LATENCY_FIGURES[2])]["verdict"]
        verdict = v.iloc[0] if len(v) else "not gated"
        f = [fmt_value(w) + " -> " + fmt_value(n) for w, n in zip(was, now, strict=True)]
        lines.append(
            f"latency {key}: frame p50 {f[0]} ms, calibration p50 {f[1]} ms, "
            f"frame/calibration (mean) {f[2]} ({verdict}; medians over seeds)"
        )
    return lines


def fmt_value(v) -> str:
    return "None" if v is None or v != v else f"{v:.4g}"
