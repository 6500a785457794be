"""Sensitivity of a metric to the dispersed parameters of a sweep: rank correlation with an interval,
a rank test for categorical parameters, Sobol indices of a Saltelli design, and event rates binned
by one or two parameters. Inputs are per-sample arrays (one value per sweep sample)."""

from __future__ import annotations

import numpy as np
import pandas as pd


def spearman_ci(x: np.ndarray, y: np.ndarray, level: float = 0.95) -> tuple[float, float, float, int]:
    """(rho, low, high, n): Spearman's rank correlation of the finite pairs and its interval by the
    Fisher z transform with the standard error sqrt(1.06 / (n - 3)) (Fieller, Hartley & Pearson 1957).
    NaN where fewer than 4 pairs remain or either side is constant."""
    from scipy.stats import norm, spearmanr

    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    n = len(x)
    if n < 4 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan"), float("nan"), float("nan"), n
    rho = float(spearmanr(x, y).statistic)
    z, se = np.arctanh(np.clip(rho, -0.999999, 0.999999)), np.sqrt(1.06 / (n - 3))
    half = float(norm.ppf(1 - (1 - level) / 2)) * se
    return rho, float(np.tanh(z - half)), float(np.tanh(z + half)), n


def kruskal_effect(groups: list[np.ndarray]) -> tuple[float, float, int]:
    """(epsilon squared, p value, n) of the Kruskal-Wallis H test across the groups of a categorical
    parameter (Tomczak & Tomczak 2014: epsilon^2 = H / (n - 1)); NaN with fewer than two groups."""
    from scipy.stats import kruskal

    gs = [np.asarray(g, float)[np.isfinite(np.asarray(g, float))] for g in groups]
    gs = [g for g in gs if len(g)]
    n = int(sum(len(g) for g in gs))
    if len(gs) < 2 or n < 3 or np.ptp(np.concatenate(gs)) == 0:
        return float("nan"), float("nan"), n
    h, p = kruskal(*gs)
    return float(h / (n - 1)), float(p), n


def saltelli_problem(names: list[str]) -> dict:
    """SALib's problem for a sweep's dispersions: one unit interval per parameter (the sweep maps
    each through its distribution's inverse CDF)."""
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def sobol_first_order(problem: dict, y: np.ndarray, seed: int = 0) -> pd.DataFrame:
    """First-order and total Sobol indices (S1, S1_conf, ST, ST_conf) per parameter from the outputs
    ``y`` of a Saltelli design made by ``SALib.sample.sobol.sample(problem, N,
    calc_second_order=False)``, in that design's row order (Saltelli et al. 2010; SALib)."""
    from SALib.analyze import sobol

    res = sobol.analyze(problem, np.asarray(y, float), calc_second_order=False, seed=seed)
    cols = {k: res[k] for k in ("S1", "S1_conf", "ST", "ST_conf")}
    return pd.DataFrame({"parameter": problem["names"], **cols})


def binned_rate(df: pd.DataFrame, event: str, x: str, y: str | None = None, bins: int = 5) -> pd.DataFrame:
    """Rate of a boolean ``event`` column per bin of ``x`` (and of ``y``): numeric columns are cut
    into ``bins`` equal-width bins, categorical ones kept. Returns columns x (and y), samples, events
    and rate; bins without samples are left out."""
    cols = [c for c in (x, y) if c]
    d = df[[*cols, event]].dropna(subset=cols).copy()
    for c in cols:
        if pd.api.types.is_numeric_dtype(d[c]) and d[c].nunique() > bins:
            d[c] = pd.cut(d[c], bins)
    g = d.groupby(cols, observed=True)[event]
    out = pd.DataFrame({"samples": g.size(), "events": g.sum().astype(int)}).reset_index()
    out["rate"] = out["events"] / out["samples"]
    return out
