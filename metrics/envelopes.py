"""The seed's requirements per range band (paper sections 2-3): medium range within 1 % of range and
a few degrees; short range within the capture envelope, strictest 5 cm and 2 deg (its 5-25 cm and
2-10 deg envelope)."""

from __future__ import annotations

import numpy as np

from metrics.pose import ALL_BANDS_M, MEDIUM_BANDS_M, band_label

MEDIUM_REL_T = 0.01  # fraction of range
MEDIUM_ROT_DEG = 3.0  # "a few degrees"
SHORT_T_M = 0.05  # strictest end of the capture envelope
SHORT_ROT_DEG = 2.0
PASS_FRACTION = 0.9  # a band passes when this fraction of its frames meet the requirement


def requirement(band: tuple[float, float]) -> tuple[str, float, float]:
    """(kind, translation limit m or fraction of range, rotation limit deg) for a (hi, lo) band."""
    if band in MEDIUM_BANDS_M:
        return "medium", MEDIUM_REL_T, MEDIUM_ROT_DEG
    return "short", SHORT_T_M, SHORT_ROT_DEG


def within_requirement(range_m: np.ndarray, t_err_m: np.ndarray, r_err_deg: np.ndarray) -> np.ndarray:
    """Per frame: does the estimate meet its band's requirement? False without an estimate (NaN)."""
    r, t, e = (np.asarray(x, float) for x in (range_m, t_err_m, r_err_deg))
    medium = r > ALL_BANDS_M[len(MEDIUM_BANDS_M) - 1][1]
    t_lim = np.where(medium, MEDIUM_REL_T * r, SHORT_T_M)
    r_lim = np.where(medium, MEDIUM_ROT_DEG, SHORT_ROT_DEG)
    with np.errstate(invalid="ignore"):
        return (t <= t_lim) & (e <= r_lim)


def band_requirements(range_m, t_err_m, r_err_deg, bands=ALL_BANDS_M) -> list[dict]:
    """Per band: frames, fraction meeting the requirement (frames without a pose count as not
    meeting it), and the pass/fail line; bands without frames are not applicable."""
    from metrics.pose import assign_band

    labels = assign_band(np.asarray(range_m), bands)
    ok = within_requirement(range_m, t_err_m, r_err_deg)
    out = []
    for b in bands:
        sel = labels == band_label(b[1], b[0])
        n = int(sel.sum())
        frac = float(ok[sel].mean()) if n else float("nan")
        out.append(
            {
                "band": band_label(b[1], b[0]),
                "kind": requirement(b)[0],
                "frames": n,
                "fraction": frac,
                "pass": (frac >= PASS_FRACTION) if n else None,
            }
        )
    return out
