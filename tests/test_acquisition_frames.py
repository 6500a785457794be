"""benchmarks/acquisition_frames.py's seeds: the variant reseeded, and the spread over seeds summarised."""

import numpy as np
import pandas as pd

from algorithms.components import REGISTRIES
from algorithms.config import load_variant
from benchmarks.acquisition_frames import reseeded, summary


def test_reseeded_sets_both_sampling_stages_and_keeps_the_rest():
    v = load_variant("default")
    r = reseeded(v, 7)
    assert r.motion.config["seed"] == 7 and r.acquisition.config["seed"] == 7
    assert {k: x for k, x in r.acquisition.config.items() if k != "seed"} == v.acquisition.config
    assert r.medium == v.medium and r.stereo == v.stereo
    assert reseeded(v, None) is v
    for stage in ("motion", "acquisition"):  # the seed is a key each stage's config accepts
        choice = getattr(r, stage)
        assert REGISTRIES[stage].get(choice.name).Config(**choice.config).seed == 7


def test_summary_prints_each_seed_and_the_starts_that_differ(capsys):
    rng = np.random.default_rng(3)
    rows = []
    for seed, p in ((0, 0.3), (1, 0.6), (2, 0.9)):
        for frame in range(20):
            ok = bool(rng.random() < p)
            rows.append(
                {"scene": "s", "frame": frame, "seed": seed, "range_m": 3.0 + frame / 2, "success": ok}
                | {"accepted": True, "attempt_s": 0.1, "r_err_deg": 1.0 if ok else 179.0, "in_view": frame / 19}
            )
    d = pd.DataFrame(rows)
    summary(d, pipeline=True)
    out = capsys.readouterr().out
    whole = d[d["in_view"] > 0.9]
    assert f"in view >= 0.9   {len(whole):4d} starts: success {100 * whole['success'].mean():5.1f} %" in out
    per = d.groupby("seed")["success"].sum()
    for seed, n in per.items():
        assert f"seed {seed}: {n} of 20 starts succeed, flipped {20 - n}" in out
    assert f"success {per.mean():.1f} +- {per.std(ddof=1):.1f}" in out
    by_start = d.groupby("frame")["success"].sum()
    assert f"under every seed {(by_start == 3).sum()}, under none {(by_start == 0).sum()}" in out
