"""Rate: per-stage latency and deadline misses (from a run's timings table)."""

from __future__ import annotations

import numpy as np
import pandas as pd

# deadlines per phase, ms: medium range "several Hz" (4 Hz, twice the seed's 2 Hz), short range 10 Hz
DEADLINE_MS = {"medium": 250.0, "short": 100.0}
SHORT_MODES = ("sr_track", "contact")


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
