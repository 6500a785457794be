"""A sweep's results: the summary per scenario, variant and band, the sensitivity of key metrics to
the dispersed parameters, and the tables that ``proxbench query`` sees.

A sweep folder holds ``sweep.json`` (the spec), ``samples.parquet`` (the plan), ``results.parquet``
(one row per sample: the dispersed values, ``result``, every scorecard measurement as a column and
its status as ``status.<name>``) and ``frames.parquet`` (the per-frame rows of every finished
sample, with its ``sample_id``). Everything here reads those files only, never a sample's folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from harness.core.errors import UsageError
from harness.core.fileio import DamagedFileError, read_parquet
from metrics.aggregate import bootstrap_ci, wilson_interval
from metrics.pose import ALL_BANDS_M, band_label
from metrics.scorecard import FAILED, NOT_APPLICABLE

SWEEP_JSON, SAMPLES, RESULTS, FRAMES = "sweep.json", "samples.parquet", "results.parquet", "frames.parquet"
STATUS_PREFIX = "status."
# per band: error medians summarised over samples, and the requirement's pass line
ERROR_QUANTITIES = ("t_err_m.p50", "t_err_pct.p50", "r_err_deg.p50")
# failure modes: the fraction of samples where the count is above zero
FAILURE_MODES = ("flipped_frames", "false_acquisitions", "divergences", "track_losses", "gross_error_frames")
# per sample, over the whole run: the SPEED score (ESA/Stanford 2019), APE translation and rotation
# RMSE (evo), availability and the frames outside the requirement
KEY_METRICS = ("speed2019.mean", "ape_t.rmse", "ape_r.rmse", "availability", "gross_error_frames")
BANDS = [band_label(lo, hi) for hi, lo in ALL_BANDS_M]


def sweep_folder(path: Path) -> Path:
    """The sweep folder named by ``path`` (a folder holding sweep.json); UsageError otherwise."""
    p = Path(path)
    if not (p / SWEEP_JSON).is_file():
        raise UsageError(f"sweep: {p} is not a sweep folder (no {SWEEP_JSON}; `proxbench sweep run SPEC` makes one)")
    return p


def load_results(path: Path) -> tuple[pd.DataFrame, dict]:
    """(results table, sweep.json) of a sweep folder."""
    p = sweep_folder(path)
    if not (p / RESULTS).is_file():
        raise UsageError(f"sweep: {p} has no {RESULTS} yet (`proxbench sweep run` writes it, also when resumed)")
    try:
        meta = json.loads((p / SWEEP_JSON).read_text())
    except (ValueError, UnicodeDecodeError):
        raise DamagedFileError(p / SWEEP_JSON, "not valid JSON") from None
    return read_parquet(p / RESULTS), meta


def dispersed_columns(meta: dict) -> list[str]:
    return [d["path"] for d in meta["spec"].get("dispersions", [])]


def _values(df: pd.DataFrame, name: str) -> tuple[np.ndarray, int, int]:
    """(finite values, failed count, applicable count) of one measurement column over samples."""
    if name not in df:
        return np.array([]), 0, 0
    st = df.get(STATUS_PREFIX + name, pd.Series("ok", index=df.index))
    applicable = st != NOT_APPLICABLE
    v = pd.to_numeric(df.loc[applicable & (st != FAILED), name], errors="coerce").to_numpy(float)
    return v[np.isfinite(v)], int((st == FAILED).sum()), int(applicable.sum())


def summary(results: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """Per scenario, variant, band and quantity over finished samples: samples, failed, median, p95
    and the median's bootstrap 95 % interval (errors); the requirement's pass rate with its Wilson
    interval (``requirement.pass``); per scenario and variant (band ``all``) the failure-mode rates
    (fraction of samples with at least one) and the crashed fraction of all samples."""
    rng = np.random.default_rng(seed)
    rows = []
    for (scenario, variant), g in results.groupby(["scenario", "variant"], sort=True):
        done = g[g["result"] == "finished"]
        for band in BANDS:
            for q in ERROR_QUANTITIES:
                v, failed, n = _values(done, f"{q}[{band}]")
                if n:
                    rows.append(_distribution(scenario, variant, band, q, v, failed, n, rng))
            v, failed, n = _values(done, f"requirement.pass[{band}]")
            if n:
                rows.append(_rate(scenario, variant, band, "requirement.pass", int(v.sum()), n))
        for mode in FAILURE_MODES:
            v, failed, n = _values(done, mode)
            if n:
                rows.append(_rate(scenario, variant, "all", f"{mode}>0", int((v > 0).sum()) + failed, n))
        rows.append(_rate(scenario, variant, "all", "crashed", int((g["result"] == "crashed").sum()), len(g)))
    return pd.DataFrame(rows)


def _distribution(scenario, variant, band, quantity, v, failed, n, rng) -> dict:
    med, lo, hi = bootstrap_ci(v, rng=rng)
    p95 = float(np.percentile(v, 95)) if len(v) else float("nan")
    key = {"scenario": scenario, "variant": variant, "band": band, "quantity": quantity}
    return key | {"samples": n, "failed": failed, "median": med, "p95": p95, "low": lo, "high": hi}


def _rate(scenario, variant, band, quantity, events: int, n: int) -> dict:
    lo, hi = wilson_interval(events, n)
    key = {"scenario": scenario, "variant": variant, "band": band, "quantity": quantity}
    return key | {"samples": n, "failed": 0, "rate": events / n if n else float("nan"), "low": lo, "high": hi}


def format_summary(table: pd.DataFrame) -> str:
    """The summary as text: one block per scenario and variant."""
    lines = []
    for (scenario, variant), g in table.groupby(["scenario", "variant"], sort=True):
        lines.append(f"\n{scenario} / {variant}")
        lines.append(f"  {'band':<10} {'quantity':<28} {'samples':>7} {'failed':>6}  value [95 % interval]")
        for _, r in g.iterrows():
            if "rate" in r and pd.notna(r.get("rate")):
                val = f"rate {r['rate']:.3f} [{r['low']:.3f}, {r['high']:.3f}] (Wilson)"
            else:
                val = f"median {r['median']:.4g} [{r['low']:.4g}, {r['high']:.4g}], p95 {r['p95']:.4g}"
            lines.append(f"  {r['band']:<10} {r['quantity']:<28} {r['samples']:>7} {r['failed']:>6}  {val}")
    return "\n".join(lines)


def sensitivity(results: pd.DataFrame, params: list[str], metrics=KEY_METRICS) -> pd.DataFrame:
    """Per dispersed parameter and key metric over finished samples: Spearman's rho with its 95 %
    interval (numeric parameters) or the Kruskal-Wallis epsilon squared with its p value
    (categorical ones), ranked per metric by |rho| (or epsilon squared)."""
    from metrics.sensitivity import kruskal_effect, spearman_ci

    done = results[results["result"] == "finished"]
    rows = []
    for metric in metrics:
        if metric not in done:
            continue
        y = pd.to_numeric(done[metric], errors="coerce").to_numpy(float)
        for p in params:
            x = done[p]
            row = {"metric": metric, "parameter": p, "low": np.nan, "high": np.nan, "p": np.nan}
            if pd.api.types.is_numeric_dtype(x) and not pd.api.types.is_bool_dtype(x):
                rho, lo, hi, n = spearman_ci(x.to_numpy(float), y)
                rows.append(row | {"kind": "spearman", "effect": rho, "low": lo, "high": hi, "n": n})
            else:
                labels = x.astype(str).to_numpy()
                eps, pv, n = kruskal_effect([y[labels == c] for c in sorted(set(labels))])
                rows.append(row | {"kind": "kruskal eps2", "effect": eps, "p": pv, "n": n})
    t = pd.DataFrame(rows, columns=["metric", "parameter", "kind", "effect", "low", "high", "p", "n"])
    t["rank"] = t.groupby("metric")["effect"].transform(lambda e: e.abs().rank(ascending=False, method="min"))
    return t.sort_values(["metric", "rank"]).reset_index(drop=True)


def sobol_table(results: pd.DataFrame, meta: dict, metrics=KEY_METRICS) -> pd.DataFrame:
    """First-order and total Sobol indices of the key metrics for a Saltelli design (SALib), per
    scenario and variant; empty for other designs or when a sample of the design did not finish."""
    from metrics.sensitivity import saltelli_problem, sobol_first_order

    if meta["spec"].get("design") != "saltelli":
        return pd.DataFrame()
    problem = saltelli_problem([d["path"] for d in meta["spec"]["dispersions"]])
    parts = []
    for (scenario, variant), g in results.groupby(["scenario", "variant"], sort=True):
        g = g.sort_values("index")
        for metric in metrics:
            y = pd.to_numeric(g.get(metric), errors="coerce").to_numpy(float) if metric in g else None
            if y is None or (g["result"] != "finished").any() or not np.isfinite(y).all():
                continue
            t = sobol_first_order(problem, y)
            parts.append(t.assign(scenario=scenario, variant=variant, metric=metric))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def format_sensitivity(table: pd.DataFrame, top: int = 3) -> str:
    lines = ["\nsensitivity (the parameters that drive each key metric, strongest first):"]
    for metric, g in table.groupby("metric", sort=False):
        cells = []
        for _, r in g.head(top).iterrows():
            if r["kind"] == "spearman":
                cells.append(f"{r['parameter']} rho {r['effect']:+.2f} [{r['low']:+.2f}, {r['high']:+.2f}]")
            else:
                cells.append(f"{r['parameter']} eps2 {r['effect']:.2f} (p {r['p']:.2g})")
        lines.append(f"  {metric:<22} " + "; ".join(cells))
    return "\n".join(lines)
