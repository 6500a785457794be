"""The statistical gate: distributions over seeds; the same seeds compared run by run (bootstrap
interval of the difference of medians), fresh seeds by the rank-sum test; failures as the worst
value, floors on every seed or on the median; Wilson intervals."""

import math

import numpy as np
import pytest

from harness.results_cli import entry_seeds
from metrics.aggregate import median_difference_ci, wilson_interval
from metrics.scorecard import FAILED, NOT_APPLICABLE, OK, Measurement, Scorecard
from results.gate import ALPHA, EntryRuns, check_floors, evaluate, judge_samples, make_baseline


def m(value, status=OK, better="lower", unit="m"):
    return Measurement(None if status != OK else value, unit, better, status)


def cards(values: dict[str, list], truth="t") -> list[Scorecard]:
    n = len(next(iter(values.values())))
    out = []
    for i in range(n):
        c = Scorecard(f"r{i}", inputs={"truth.parquet": f"{truth}{i}"})
        for name, vs in values.items():
            v = vs[i]
            c.measurements[name] = v if isinstance(v, Measurement) else m(v)
        out.append(c)
    return out


def test_one_value_each_side_gives_the_point_difference():
    assert median_difference_ci([1.0], [1.5]) == (0.5, 0.5, 0.5)


def test_interval_covers_the_true_difference_of_medians(rng):
    """Coverage on seeded normal samples (n = 30 each): the 95 % interval holds the true shift."""
    hits = 0
    for k in range(200):
        a, b = rng.normal(0, 1, 30), rng.normal(0.3, 1, 30)
        _, lo, hi = median_difference_ci(a, b, n_boot=1000, rng=np.random.default_rng(k))
        hits += lo <= 0.3 <= hi
    assert 0.88 <= hits / 200 <= 0.99


def test_failures_are_the_worst_value():
    point, lo, _ = median_difference_ci([1.0, 1.0, 1.0], [math.inf, math.inf, 1.0])
    assert point == math.inf and lo <= 0.0  # a majority fails; one bootstrap draw may not
    assert median_difference_ci([math.inf], [math.inf])[0] == 0.0


def test_wilson_interval_matches_published_values():
    # Agresti & Coull (1998), Table 1 style checks; z = 1.96
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert all(math.isnan(x) for x in wilson_interval(0, 0))


def test_noise_over_seeds_is_within_noise_and_a_2cm_bias_is_worse(rng):
    """t_err of 3 fresh seeds against a baseline of 12 of the same system: within noise; the same
    plus 2 cm: worse, with an interval of the shift above 1 cm."""
    a = [m(v) for v in rng.normal(0.010, 0.002, 12)]
    b = [m(v) for v in rng.normal(0.010, 0.002, 3)]
    biased = [m(v + 0.02) for v in rng.normal(0.010, 0.002, 3)]
    assert judge_samples("t_err_m.p50[all]", a, b)["verdict"] == "within noise"
    row = judge_samples("t_err_m.p50[all]", a, biased)
    assert row["verdict"] == "worse" and row["ci_low"] > 0.01
    # higher-is-better metrics are judged in their own direction
    hi = [m(v, better="higher") for v in rng.uniform(0.85, 0.95, 12)]
    lo = [m(v, better="higher") for v in rng.uniform(0.4, 0.5, 3)]
    assert judge_samples("availability", hi, lo)["verdict"] == "worse"
    assert judge_samples("availability", hi[:3], lo, paired=True)["verdict"] == "worse"
    assert judge_samples("availability", lo * 4, hi[:3])["verdict"] == "better"


def test_a_shift_whose_interval_reaches_into_the_tolerance_is_within_noise():
    """Fresh seeds all worse than the baseline's 12 (p = 1 / 455) by a shift just beyond the
    tolerance, but with an interval reaching back inside it (a false alarm measured on unchanged
    code: 0.54 -> 0.68 deg, tolerance 0.135, interval 0.04 .. 0.26): within noise. The same runs
    moved on by 0.2 deg more: worse."""
    a = [m(v) for v in np.linspace(0.45, 0.63, 12)]
    b = [0.66, 0.68, 0.70]
    row = judge_samples("r_err_deg.p50[5-2 m]", a, [m(v) for v in b])
    assert row["verdict"] == "within noise" and row["ci_low"] < 0.135 < row["ci_high"]
    row = judge_samples("r_err_deg.p50[5-2 m]", a, [m(v + 0.2) for v in b])
    assert row["verdict"] == "worse" and row["ci_low"] > 0.135


def test_three_fresh_seeds_against_three_prove_nothing(rng):
    """Unpaired, 3 runs against 3 cannot reach p <= ALPHA (at best 1 / 20): no verdict but noise,
    however far apart. The same seeds (paired) decide."""
    a, b = [m(0.01)] * 3, [m(0.05)] * 3
    assert judge_samples("t_err_m.p50[all]", a, b)["verdict"] == "within noise"
    assert judge_samples("t_err_m.p50[all]", a, b, paired=True)["verdict"] == "worse"


def test_fresh_seeds_of_one_distribution_rarely_fail(rng):
    """The false-alarm rate of one metric, 3 fresh seeds against 12, over 400 seeded draws of one
    skewed distribution (log-normal, as errors over seeds are): at most ALPHA."""
    alarms = 0
    for _ in range(400):
        v = rng.lognormal(np.log(0.02), 0.8, 15)
        row = judge_samples("t_err_m.p50[all]", [m(x) for x in v[:12]], [m(x) for x in v[12:]], rng=rng)
        alarms += row["verdict"] == "worse"
    assert alarms / 400 <= ALPHA + 0.01  # ALPHA plus twice the binomial spread of 400 draws


def test_failing_seeds_beyond_the_interval_are_newly_failing_one_is_not():
    ok = [m(0.01)] * 5
    assert judge_samples("t_err_m.p50[all]", ok, [m(0, FAILED)] * 5)["verdict"] == "newly failing"
    assert judge_samples("t_err_m.p50[all]", ok, [m(0, FAILED)] * 5, paired=True)["verdict"] == "newly failing"
    # 2 of 3 failing is not significant (paired: a resample draws the good run twice 26 % of the time)
    assert (
        judge_samples("t_err_m.p50[all]", ok[:3], [m(0, FAILED)] * 2 + [m(0.01)], paired=True)["verdict"]
        == "within noise"
    )
    assert judge_samples("t_err_m.p50[all]", ok, [m(0, FAILED), m(0.01), m(0.01)])["verdict"] == "within noise"
    na = [m(0, NOT_APPLICABLE)] * 3
    assert judge_samples("t_err_m.p50[all]", na, na)["verdict"] == "not applicable"


def test_gate_over_seeds_end_to_end_in_memory(rng):
    spec = {"scenario": None, "variant": "default"}
    base = EntryRuns(cards({"t_err_m.p50[all]": list(rng.normal(0.01, 0.002, 12))}), list(range(1, 13)), spec)
    same = EntryRuns(cards({"t_err_m.p50[all]": list(rng.normal(0.01, 0.002, 3))}), [15, 16, 17], spec)
    bias = EntryRuns(cards({"t_err_m.p50[all]": list(rng.normal(0.03, 0.002, 3))}), [15, 16, 17], spec)
    b = make_baseline({"e": base}, "m1", "s")
    assert evaluate({"e": same}, b, "m1")[1] == 0
    table, code = evaluate({"e": bias}, b, "m1")
    assert code == 1 and list(table.loc[table["verdict"] == "worse", "metric"]) == ["t_err_m.p50[all]"]
    # other seeds of a changed scenario are not ranked against the baseline: that fails as nothing compared
    changed = EntryRuns(same.cards, same.seeds, {"scenario": "other"})
    table, code = evaluate({"e": changed}, b, "m1")
    assert code == 1 and table.attrs["nothing_compared"] == ["e"] and "changed" in table.attrs["reasons"]["e"]
    # another variant (the system under test, here with an injected bias) is compared, and caught
    other_variant = EntryRuns(bias.cards, bias.seeds, {"scenario": None, "variant": "biased"})
    table, code = evaluate({"e": other_variant}, b, "m1")
    assert code == 1 and "worse" in set(table["verdict"]) and not table.attrs["nothing_compared"]


def test_ci_seeds_are_the_baselines_first_and_compared_run_by_run(rng):
    """CI's seed set 0 is a prefix of the baseline's seeds: its runs pair with the baseline's runs
    on the same seeds (same truth hashes), so 3 runs decide a 2 cm bias."""
    spec = {"scenario": None, "variant": "default"}
    v = list(rng.lognormal(np.log(0.02), 0.8, 12))
    base = EntryRuns(cards({"t_err_m.p50[all]": v}), list(range(1, 13)), spec)
    b = make_baseline({"e": base}, "m1", "s")
    ci = EntryRuns(cards({"t_err_m.p50[all]": v[:3]}), [1, 2, 3], spec)
    assert evaluate({"e": ci}, b, "m1")[1] == 0
    biased = EntryRuns(cards({"t_err_m.p50[all]": [x + 0.02 for x in v[:3]]}), [1, 2, 3], spec)
    table, code = evaluate({"e": biased}, b, "m1")
    assert code == 1 and table.loc[table["metric"] == "t_err_m.p50[all]", "verdict"].item() == "worse"
    assert entry_seeds("medium", 12, 0)[:3] == entry_seeds("medium", 3, 0)


def test_floors_hold_on_every_seed_or_on_the_median():
    runs = {"e": EntryRuns(cards({"flipped_frames": [0, 2, 0], "requirement.fraction[10-5 m]": [0.9, 0.7, 0.85]}))}
    every = check_floors(runs, {"e": {"flipped_frames": {"max": 0}}})
    assert list(every["verdict"]) == ["below floor"] and every["b"].iloc[0] == 2
    med = check_floors(runs, {"e": {"requirement.fraction[10-5 m]": {"min": 0.8, "of": "median"}}})
    assert list(med["verdict"]) == ["meets floor"] and med["b"].iloc[0] == pytest.approx(0.85)
    with pytest.raises(ValueError, match="every, median"):
        check_floors(runs, {"e": {"flipped_frames": {"max": 0, "of": "mean"}}})  # "'of': every, median"


def test_seed_sets_are_disjoint_and_stable():
    s0, s1 = entry_seeds("medium", 5, 0), entry_seeds("medium", 5, 1)
    assert s0 == entry_seeds("medium", 5, 0) and not set(s0) & set(s1)
    assert entry_seeds("short", 5, 0) != s0 and len(set(s0)) == 5


def test_an_entry_without_seeds_runs_its_scenarios_own_seed_in_set_0():
    from harness.results_cli import suite_runs

    suite = {"entries": {"a": {"scenario": "x"}, "b": {"scenario": "y", "seeds": 2}}}
    runs = suite_runs(suite)
    assert [(k, i, s is None) for k, i, s, _ in runs] == [("a", 0, True), ("b", 0, False), ("b", 1, False)]
    assert all(s is not None for _, _, s, _ in suite_runs(suite, seed_set=3))  # fresh seeds elsewhere
