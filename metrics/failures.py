"""Failure modes, counted and time-stamped, from per-frame statuses, modes and errors.

Inputs are per-frame arrays in time order: ``status`` (ok / no_estimate / lost / rejected), ``mode``
(the supervisor's state), ``t_s``, ``range_m`` (truth), and the errors (NaN without an estimate).
"""

from __future__ import annotations

import itertools

import numpy as np

from harness.core.estimates import Mode, Status


def availability(status: np.ndarray) -> float:
    """Fraction of frames with a pose."""
    s = np.asarray(status)
    return float(np.mean(s == Status.OK.value)) if len(s) else float("nan")


def time_to_first_pose_s(status: np.ndarray, t_s: np.ndarray) -> float:
    """Seconds from the first frame to the first pose; NaN when none came."""
    ok = np.flatnonzero(np.asarray(status) == Status.OK.value)
    return float(t_s[ok[0]] - t_s[0]) if len(ok) else float("nan")


def losses(status: np.ndarray, t_s: np.ndarray) -> list[tuple[float, float]]:
    """Each track loss: (time lost, seconds until the next pose; NaN if never re-acquired)."""
    s = np.asarray(status)
    out = []
    for i in np.flatnonzero(s == "lost"):
        nxt = np.flatnonzero(s[i + 1 :] == Status.OK.value)
        out.append((float(t_s[i]), float(t_s[i + 1 + nxt[0]] - t_s[i]) if len(nxt) else float("nan")))
    return out


def gross_errors(ok: np.ndarray, within_envelope: np.ndarray) -> np.ndarray:
    """Frames with a pose outside the requirement envelope (a false or diverged estimate)."""
    return np.asarray(ok, bool) & ~np.asarray(within_envelope, bool)


def false_acquisitions(status: np.ndarray, mode: np.ndarray, within: np.ndarray) -> int:
    """Acquisitions (first pose after frames without one) that were outside the envelope."""
    ok = np.asarray(status) == Status.OK.value
    starts = ok & ~np.r_[False, ok[:-1]]
    return int(np.count_nonzero(starts & ~np.asarray(within, bool)))


def divergences(ok: np.ndarray, within: np.ndarray, min_frames: int = 3) -> int:
    """Runs of >= ``min_frames`` consecutive poses outside the envelope that began inside it."""
    bad = np.asarray(ok, bool) & ~np.asarray(within, bool)
    n, run, prev_good = 0, 0, False
    for b, o in zip(bad, ok, strict=True):
        if b:
            run += 1
            if run == min_frames and prev_good:
                n += 1
        else:
            prev_good = bool(o)
            run = 0
    return n


def chatter(mode: np.ndarray, window: int = 3) -> int:
    """Mode changes undone within ``window`` frames (A -> B -> A)."""
    m = list(mode)
    changes = [i for i in range(1, len(m)) if m[i] != m[i - 1]]
    n = 0
    for a, b in itertools.pairwise(changes):
        if b - a <= window and m[b] == m[a - 1]:
            n += 1
    return n


def handover_range_m(mode: np.ndarray, range_m: np.ndarray, to_mode: str = Mode.SR_TRACK.value) -> float:
    """True range at the first frame in ``to_mode`` (NaN if it never came)."""
    i = np.flatnonzero(np.asarray(mode) == to_mode)
    return float(range_m[i[0]]) if len(i) else float("nan")


FLIP_DEG = 90.0


def flipped(ok: np.ndarray, r_err_deg: np.ndarray, threshold_deg: float = FLIP_DEG) -> np.ndarray:
    """Frames whose pose is turned by more than ``threshold_deg`` from the truth (N,) bool: the pose
    of a near-symmetric target wrong by a symmetry (a half turn about an axis), not an inaccurate
    one. proxbench's own failure mode (the ASTRA 2002 seed has no name for it); BOP's ADI/ADD-S,
    reported beside ADD, shows such an error as small where ADD shows it as large."""
    return np.asarray(ok, bool) & (np.nan_to_num(np.asarray(r_err_deg, float), nan=0.0) > threshold_deg)
