"""Aggregation of a metric over many runs (Monte-Carlo samples): percentiles and bootstrap
confidence intervals (percentile bootstrap, Efron & Tibshirani 1993, ch. 13)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from metrics.scorecard import FAILED, NOT_APPLICABLE, OK


def bootstrap_ci(
    values: np.ndarray, stat=np.median, n_boot: int = 2000, level: float = 0.95, rng: np.random.Generator | None = None
) -> tuple[float, float, float]:
    """(statistic, low, high) of ``stat`` over the finite values, by resampling with replacement."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan"), float("nan")
    rng = rng or np.random.default_rng(0)
    boots = stat(v[rng.integers(0, len(v), size=(n_boot, len(v)))], axis=1)
    a = (1 - level) / 2
    return float(stat(v)), float(np.quantile(boots, a)), float(np.quantile(boots, 1 - a))


def aggregate(scorecards: pd.DataFrame, by: tuple[str, ...] = ("scenario", "variant"), seed: int = 0) -> pd.DataFrame:
    """Per group and metric over runs: runs, failed runs, p5/p50/p95 and the median's 95 % CI.

    ``scorecards`` is the long table of ``results.store.load_scorecards`` (one row per run and
    metric). Failed measurements are counted, not averaged in; not-applicable ones are left out.
    """
    rng = np.random.default_rng(seed)
    rows = []
    d = scorecards[scorecards["status"] != NOT_APPLICABLE]
    for key, g in d.groupby([*by, "metric"], dropna=False):
        v = g.loc[g["status"] == OK, "value"].astype(float).to_numpy()
        _, lo, hi = bootstrap_ci(v, rng=rng)
        p = np.percentile(v, [5, 50, 95]) if len(v) else [np.nan] * 3
        rows.append(
            dict(zip([*by, "metric"], key, strict=True))
            | {
                "runs": len(g),
                "failed": int((g["status"] == FAILED).sum()),
                "p5": p[0],
                "p50": p[1],
                "p95": p[2],
                "median_ci_low": lo,
                "median_ci_high": hi,
            }
        )
    return pd.DataFrame(rows)
