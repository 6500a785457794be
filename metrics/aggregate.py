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


def median_difference_ci(
    a: np.ndarray, b: np.ndarray, n_boot: int = 4000, level: float = 0.95, rng: np.random.Generator | None = None
) -> tuple[float, float, float]:
    """(median(b) - median(a), low, high): percentile-bootstrap interval of the difference of medians,
    A and B resampled independently (Efron & Tibshirani 1993, ch. 13; the two-sample case of ch. 16).

    ``a`` (n,) and ``b`` (m,) are samples of one metric over seeds, in any unit; ``+inf`` marks a
    failed measurement (the worst value), so a majority of failures makes that median infinite.
    The interval ends use observed order statistics (no interpolation), so infinities stay exact;
    a difference of two infinite medians counts as 0. With one value on each side the interval is
    the point difference."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) == 0 or len(b) == 0:
        return float("nan"), float("nan"), float("nan")
    rng = rng or np.random.default_rng(0)
    ma = np.median(a[rng.integers(0, len(a), size=(n_boot, len(a)))], axis=1)
    mb = np.median(b[rng.integers(0, len(b), size=(n_boot, len(b)))], axis=1)
    d = _difference(mb, ma)
    q = (1 - level) / 2
    point = float(_difference(np.median(b), np.median(a)))
    return point, float(np.quantile(d, q, method="lower")), float(np.quantile(d, 1 - q, method="higher"))


def paired_median_ci(
    a: np.ndarray, b: np.ndarray, n_boot: int = 4000, level: float = 0.95, rng: np.random.Generator | None = None
) -> tuple[float, float, float]:
    """(median(b - a), low, high): percentile-bootstrap interval of the median of the paired
    differences, pairs resampled together (Efron & Tibshirani 1993, ch. 13). ``a`` (n,), ``b`` (n,):
    one metric on the same n inputs (seeds) before and after, any unit; ``+inf`` marks a failed
    measurement, and a failure on both sides is no difference. With the same inputs a
    deterministic system gives exact differences: a constant shift gives the interval [shift,
    shift], no change gives [0, 0]."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) == 0 or len(a) != len(b):
        return float("nan"), float("nan"), float("nan")
    rng = rng or np.random.default_rng(0)
    d = _difference(b, a)
    boots = np.median(d[rng.integers(0, len(d), size=(n_boot, len(d)))], axis=1)
    q = (1 - level) / 2
    return (
        float(np.median(d)),
        float(np.quantile(boots, q, method="lower")),
        float(np.quantile(boots, 1 - q, method="higher")),
    )


def _difference(x, y):
    with np.errstate(invalid="ignore"):
        d = np.asarray(x, float) - np.asarray(y, float)
    return np.where(np.isnan(d), 0.0, d)


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927; Agresti & Coull 1998).
    Returns (low, high) in [0, 1]; (nan, nan) when ``n`` is 0."""
    from scipy.stats import norm

    if n <= 0:
        return float("nan"), float("nan")
    z = float(norm.ppf(1 - (1 - level) / 2))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))
