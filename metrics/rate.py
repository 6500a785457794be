"""Rate: per-stage latency and deadline misses (from a run's timings table)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from harness.core.estimates import SHORT_RANGE_MODES

# deadlines per phase, ms: medium range "several Hz" (4 Hz, twice the seed's 2 Hz), short range 10 Hz
DEADLINE_MS = {"medium": 250.0, "short": 100.0}
SHORT_MODES = tuple(m.value for m in SHORT_RANGE_MODES)


def latency_table(timings: pd.DataFrame) -> pd.DataFrame:
    """p50/p95/max ms and count per stage; ``timings`` has columns frame, stage, ms (long format).

    Stages are summed per frame first (a stage may run several times in one frame).
    """
    t = timings.dropna(subset=["ms"]).groupby(["frame", "stage"], as_index=False)["ms"].sum()
    g = t.groupby("stage")["ms"]
    return pd.DataFrame({"p50_ms": g.median(), "p95_ms": g.quantile(0.95), "max_ms": g.max(), "frames": g.size()})


def deadline_misses(total_ms: np.ndarray, modes: np.ndarray) -> dict[str, tuple[int, int]]:
    """Per phase (medium, short): (frames over the deadline, frames in that phase)."""
    short = np.isin(modes, SHORT_MODES)
    out = {}
    for phase, sel in (("medium", ~short), ("short", short)):
        ms = np.asarray(total_ms)[sel]
        out[phase] = (int(np.count_nonzero(ms > DEADLINE_MS[phase])), int(sel.sum()))
    return out


def achieved_hz(total_ms: np.ndarray) -> float:
    """1000 / median frame time: the rate the pipeline sustains on this machine."""
    ms = np.asarray(total_ms, float)
    ms = ms[np.isfinite(ms)]
    return float(1000.0 / np.median(ms)) if len(ms) else float("nan")


def calibrated_latency(total_ms: np.ndarray, calibration_ms: np.ndarray, statistic: str = "mean") -> float:
    """Frame time in units of a fixed calibration workload timed beside it.

    ``total_ms`` (N,) the pipeline's wall-clock ms per frame; ``calibration_ms`` (N,) the wall-clock
    ms of one chunk of ``harness.calibration.CalibrationWorkload`` timed right after the same frame,
    in the same process. ``statistic="mean"``: sum of frame times over sum of calibration times
    (the gated figure: stable when frame times are bimodal, as acquisition vs tracking frames
    are); ``"p50"``: the median of the per-frame ratios. Timing the two together cancels the
    machine's speed and, to within -10 % / +23 % over gate reruns with both cores busy
    (``benchmarks/gate_latency.py``), a load from other processes (cf. pyperf and asv, which
    compare timings only as ratios measured together).
    Frames lacking either time are skipped; NaN where none has both.
    """
    t, c = np.asarray(total_ms, float), np.asarray(calibration_ms, float)
    ok = np.isfinite(t) & np.isfinite(c) & (c > 0)
    if not ok.any():
        return float("nan")
    if statistic == "mean":
        return float(t[ok].sum() / c[ok].sum())
    if statistic == "p50":
        return float(np.median(t[ok] / c[ok]))
    raise ValueError(f"unknown statistic '{statistic}' (known: mean, p50)")
