"""Two-sample rank statistics for small samples over seeds: the one-sided Mann-Whitney / Wilcoxon
rank-sum test by exact permutation (ties and failed runs included), and the Hodges-Lehmann shift
with its distribution-free interval (Moses 1953; Hollander, Wolfe & Chicken, *Nonparametric
Statistical Methods*, 3rd ed., section 4.3).

Samples are in the *worse* orientation: larger is worse, ``+inf`` marks a failed run (the worst
value). The null hypothesis is that the two samples come from one distribution (the seeds are
exchangeable), which is what a gate rerun on fresh seeds of unchanged code satisfies.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

MAX_EXACT = 50_000  # subsets enumerated for an exact p-value; more are sampled


@dataclass(frozen=True)
class RankShift:
    """``p_worse``: P(U >= U_obs) under relabelling (B stochastically larger than A: worse);
    ``p_better``: P(U <= U_obs). ``shift``: the Hodges-Lehmann estimate, the median of the
    pairwise differences b_j - a_i; ``low``, ``high``: its interval at ``level`` (Moses)."""

    p_worse: float
    p_better: float
    shift: float
    low: float
    high: float


def mann_whitney_u(a: np.ndarray, b: np.ndarray) -> float:
    """U of B over A: the number of pairs (a_i, b_j) with b_j > a_i, ties counting one half.
    ``+inf`` ties with ``+inf``. a (n,), b (m,); any unit."""
    a, b = np.asarray(a, float)[:, None], np.asarray(b, float)[None, :]
    return float(np.sum(b > a) + 0.5 * np.sum(b == a))


def _perm_u(pooled: np.ndarray, m: int, rng: np.random.Generator) -> np.ndarray:
    """U of every way (or of sampled ways) to label ``m`` of the pooled values as B."""
    n_tot = len(pooled)
    gt = (pooled[None, :] > pooled[:, None]).astype(float) + 0.5 * (pooled[None, :] == pooled[:, None])
    if math.comb(n_tot, m) <= MAX_EXACT:
        idx = np.array(list(itertools.combinations(range(n_tot), m)), int)
    else:
        idx = np.argsort(rng.random((20_000, n_tot)), axis=1)[:, :m]
    is_b = np.zeros((len(idx), n_tot), bool)
    np.put_along_axis(is_b, idx, True, axis=1)
    # U = sum over b in B, a not in B of [b > a] + half ties = sum_{j in B} sum_{i not in B} gt[i, j]
    return np.einsum("ki,ij,kj->k", (~is_b).astype(float), gt, is_b.astype(float))


def null_u_cdf(n: int, m: int) -> np.ndarray:
    """P(U <= u), u = 0..n*m, of the Mann-Whitney U with no ties (counts by the recurrence
    c(n, m, u) = c(n, m-1, u-n) + c(n-1, m, u))."""
    c = np.zeros((n + 1, m + 1, n * m + 1))
    c[:, 0, 0] = 1.0
    c[0, :, 0] = 1.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c[i, j] = c[i - 1, j]
            c[i, j, i:] += c[i, j - 1, : n * m + 1 - i]
    counts = c[n, m]
    return np.cumsum(counts) / counts.sum()


def rank_shift(a: np.ndarray, b: np.ndarray, level: float = 0.95, rng: np.random.Generator | None = None) -> RankShift:
    """Rank-sum test and Hodges-Lehmann shift of B (m,) against A (n,), both in the worse
    orientation (see the module docstring). Exact over all C(n+m, m) relabellings up to
    ``MAX_EXACT`` of them (3 of 15: 455), else 20 000 sampled with ``rng``. The interval takes
    the order statistics of the n*m pairwise differences that the no-ties null of U gives; with
    samples too small for ``level`` (P(U = 0) > (1 - level) / 2) it is the whole range of them."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) == 0 or len(b) == 0:
        nan = float("nan")
        return RankShift(nan, nan, nan, nan, nan)
    rng = rng or np.random.default_rng(0)
    u = mann_whitney_u(a, b)
    perm = _perm_u(np.concatenate([a, b]), len(b), rng)
    p_worse = float(np.mean(perm >= u - 1e-9))
    p_better = float(np.mean(perm <= u + 1e-9))
    with np.errstate(invalid="ignore"):
        d = (b[None, :] - a[:, None]).ravel()
    d = np.sort(np.where(np.isnan(d), 0.0, d))  # a failed run against a failed run: no difference
    cdf = null_u_cdf(len(a), len(b))
    k = int(np.searchsorted(cdf, (1 - level) / 2, side="right"))  # u* = k - 1: P(U <= u*) <= alpha / 2
    low, high = (d[k - 1], d[len(d) - k]) if 1 <= k <= len(d) / 2 else (d[0], d[-1])
    return RankShift(p_worse, p_better, float(np.median(d)), float(low), float(high))
