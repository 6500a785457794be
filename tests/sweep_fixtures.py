"""A synthetic sweep folder in the real layout (sweep.json, samples.parquet, results.parquet,
frames.parquet) from a real plan, with errors made to depend on the dispersed values by a given
function: for summary, sensitivity, query and report tests, and for benchmarks/sweep_results.py."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from metrics.pose import ALL_BANDS_M, band_label
from metrics.scorecard import FAILED, NOT_APPLICABLE, OK
from results.sweep import FRAMES, RESULTS, SAMPLES, STATUS_PREFIX, SWEEP_JSON
from scenarios.sweep import SweepSpec, plan


def _accept(scenario, over) -> None:
    return None


def real_measurement_names() -> list[str]:
    """Every measurement name a scorecard of a full approach holds (from the real scorer)."""
    from metrics.score import build_scorecard
    from tests.test_metrics import run_tables

    frames, T_est, T_true, tim = run_tables(np.random.default_rng(0))
    return list(build_scorecard("r", frames, T_est, T_true, tim).measurements)


def synthetic_sweep(
    folder: Path,
    spec: SweepSpec,
    error_pct: Callable[[pd.DataFrame, np.random.Generator], np.ndarray],
    frames_per_sample: int = 20,
    seed: int = 0,
) -> pd.DataFrame:
    """Write the sweep folder; ``error_pct(plan, rng)`` gives each sample's translation error in
    percent of range, which drives the SPEED score, the band errors, availability and the
    requirement. Every measurement column is one the real scorer writes. Returns the results."""
    rng = np.random.default_rng(seed)
    table = plan(spec, _accept)
    n = len(table)
    err = np.asarray(error_pct(table, rng), float)
    res = table.assign(result="finished", error="", run="")
    names = real_measurement_names()
    cols: dict[str, np.ndarray] = {name: rng.random(n) for name in names}
    cols["speed2019.mean"] = err / 100 + 0.01 * rng.random(n)
    cols["availability"] = np.clip(1 - err / 20, 0, 1)
    cols["gross_error_frames"] = np.round(np.maximum(err - 1.0, 0) * 10)
    cols["flipped_frames"] = (rng.random(n) < 0.05).astype(float)
    for hi, lo in ALL_BANDS_M:
        b = band_label(lo, hi)
        cols[f"t_err_m.p50[{b}]"] = err / 100 * (hi + lo) / 2
        cols[f"t_err_pct.p50[{b}]"] = err
        cols[f"requirement.pass[{b}]"] = (err < 1.0).astype(float)
    unknown = set(cols) - set(names)
    assert not unknown, f"not measurements of the real scorer: {sorted(unknown)}"
    res = pd.concat([res, pd.DataFrame(cols, index=res.index)], axis=1)
    res = pd.concat([res, pd.DataFrame({STATUS_PREFIX + k: OK for k in cols}, index=res.index)], axis=1)
    res.loc[res.index[:2], STATUS_PREFIX + "t_err_m.p50[0.5-0.2 m]"] = NOT_APPLICABLE
    res.loc[res.index[2:3], STATUS_PREFIX + "t_err_m.p50[20-10 m]"] = FAILED
    res.loc[res.index[2:3], "t_err_m.p50[20-10 m]"] = None
    folder.mkdir(parents=True, exist_ok=True)
    (folder / SWEEP_JSON).write_text(json.dumps({"kind": "sweep", "spec": spec.model_dump(mode="json")}))
    table.to_parquet(folder / SAMPLES, index=False)
    res.to_parquet(folder / RESULTS, index=False)
    _frames(res, err, frames_per_sample, rng).to_parquet(folder / FRAMES, index=False)
    return res


def _frames(res: pd.DataFrame, err: np.ndarray, k: int, rng: np.random.Generator) -> pd.DataFrame:
    n = len(res)
    range_m = np.tile(np.geomspace(20, 0.25, k), n)
    e = np.repeat(err, k) / 100 * range_m * (1 + 0.2 * rng.standard_normal(n * k))
    return pd.DataFrame(
        {
            "sample_id": np.repeat(res["sample_id"].to_numpy(), k),
            "frame": np.tile(np.arange(k), n),
            "status": "ok",
            "range_m": range_m,
            "t_err_m": np.abs(e),
            "r_err_deg": np.abs(rng.normal(0.5, 0.2, n * k)),
        }
    )
