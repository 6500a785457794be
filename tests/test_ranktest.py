"""Rank-sum test and Hodges-Lehmann shift: against scipy's exact Mann-Whitney, the no-ties null by
enumeration, coverage of the Moses interval on seeded samples, ties and failed runs."""

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from metrics.ranktest import mann_whitney_u, null_u_cdf, rank_shift


def test_p_value_matches_scipys_exact_test(rng):
    for _ in range(20):
        a, b = rng.normal(size=12), rng.normal(0.5, 1, 3)
        r = rank_shift(a, b)
        ref = stats.mannwhitneyu(b, a, alternative="greater", method="exact").pvalue
        assert r.p_worse == pytest.approx(ref, abs=1e-12)
        ref_b = stats.mannwhitneyu(b, a, alternative="less", method="exact").pvalue
        assert r.p_better == pytest.approx(ref_b, abs=1e-12)


def test_null_distribution_by_enumeration():
    n, m = 5, 3
    us = [
        mann_whitney_u(np.delete(np.arange(8.0), list(c)), np.arange(8.0)[list(c)])
        for c in itertools.combinations(range(8), m)
    ]
    counts = np.bincount(np.array(us, int), minlength=n * m + 1)
    assert np.allclose(null_u_cdf(n, m), np.cumsum(counts) / len(us))
    assert null_u_cdf(12, 3)[0] == pytest.approx(1 / math.comb(15, 3))


def test_shift_interval_covers_the_true_shift(rng):
    hits = 0
    for _ in range(300):
        a, b = rng.normal(0, 1, 12), rng.normal(0.7, 1, 6)
        r = rank_shift(a, b, rng=rng)
        hits += r.low <= 0.7 <= r.high
    assert 0.92 <= hits / 300 <= 0.995  # the interval's level is at least 95 % (discrete: a little more)


def test_ties_and_failures():
    r = rank_shift([0, 0, 0, 0], [0, 0, 0])
    assert r.p_worse == 1.0 and r.shift == 0.0
    r = rank_shift([1.0] * 12, [math.inf] * 3)
    assert r.p_worse == pytest.approx(1 / math.comb(15, 3)) and r.shift == math.inf
    assert rank_shift([math.inf] * 4, [math.inf] * 3).shift == 0.0
    assert math.isnan(rank_shift([], [1.0]).p_worse)
