"""Per-frame pose errors and their summary by range band.

All poses are ``T_cam_target`` (4, 4) in the OpenCV camera frame, metres; stacks are (N, 4, 4).
A frame without an estimate has NaN errors here; the counts of such frames are kept beside the
error statistics, never dropped.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

MEDIUM_BANDS_M: tuple[tuple[float, float], ...] = ((20.0, 10.0), (10.0, 5.0), (5.0, 2.0))
SHORT_BANDS_M: tuple[tuple[float, float], ...] = ((2.0, 1.0), (1.0, 0.5), (0.5, 0.2))
ALL_BANDS_M = MEDIUM_BANDS_M + SHORT_BANDS_M


def translation_error_m(T_est: np.ndarray, T_true: np.ndarray) -> np.ndarray:
    """|t_est - t_true| (N,) in metres: the error of the target origin in the camera frame.

    The translation error of BOP / SPEED (before normalisation). NaN where T_est is NaN.
    """
    return np.linalg.norm(np.asarray(T_est)[..., :3, 3] - np.asarray(T_true)[..., :3, 3], axis=-1)


def rotation_error_deg(T_est: np.ndarray, T_true: np.ndarray) -> np.ndarray:
    """Geodesic angle (N,) in degrees of M = R_est^T R_true: arccos((trace M - 1) / 2).

    The rotation error of BOP (e_RE) and, in radians, the SPEED score's orientation term. Computed
    as atan2(|vee(M - M^T)| / 2, (trace M - 1) / 2), the same angle without arccos' loss of
    precision near 0 and 180 deg.
    """
    R_e, R_t = np.asarray(T_est)[..., :3, :3], np.asarray(T_true)[..., :3, :3]
    M = np.swapaxes(R_e, -1, -2) @ R_t
    c = (np.trace(M, axis1=-2, axis2=-1) - 1.0) / 2.0
    v = np.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]], axis=-1)
    return np.degrees(np.arctan2(np.linalg.norm(v, axis=-1) / 2.0, c))


def relative_translation_error(T_est: np.ndarray, T_true: np.ndarray, range_m: np.ndarray) -> np.ndarray:
    """Translation error as a fraction of the range (N,); the seed's "1 % of range" requirement."""
    return translation_error_m(T_est, T_true) / np.asarray(range_m, dtype=float)


def band_label(lo_m: float, hi_m: float) -> str:
    return f"{hi_m:g}-{lo_m:g} m"


def assign_band(range_m: np.ndarray, bands: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Band label per frame, "" outside every band; bands are (hi, lo) pairs, far to near.

    Bands are closed; a range on a boundary belongs to the nearer band (10 m is in 10-5 m), so that
    the far end of the farthest band and the near end of the nearest one are both included.
    """
    r = np.asarray(range_m, dtype=float)
    out = np.full(len(r), "", dtype=object)
    for hi, lo in bands:
        out[(r <= hi) & (r >= lo)] = band_label(lo, hi)
    return out


def frame_errors(T_est: np.ndarray, T_true: np.ndarray, range_m: np.ndarray) -> pd.DataFrame:
    """Per-frame errors: t_err_m, t_err_pct (of range), r_err_deg; NaN rows where no estimate."""
    t = translation_error_m(T_est, T_true)
    return pd.DataFrame(
        {"t_err_m": t, "t_err_pct": 100.0 * t / np.asarray(range_m), "r_err_deg": rotation_error_deg(T_est, T_true)}
    )


def band_table(frames: pd.DataFrame, bands: tuple[tuple[float, float], ...] = MEDIUM_BANDS_M) -> pd.DataFrame:
    """Summary per band of a frame table with ``range_m``, ``has_estimate`` and the error columns.

    Columns: frames, estimates (count with a pose), median and p95 of t_err_m, t_err_pct and r_err_deg
    over the frames with an estimate.
    """
    labels = assign_band(frames["range_m"].to_numpy(), bands)
    rows = []
    for hi, lo in bands:
        sel = frames[labels == band_label(lo, hi)]
        est = sel[sel["has_estimate"]]
        row = {"band": band_label(lo, hi), "frames": len(sel), "estimates": len(est)}
        for col in ("t_err_m", "t_err_pct", "r_err_deg"):
            v = est[col].to_numpy(dtype=float)
            row[f"{col}_median"] = float(np.median(v)) if len(v) else float("nan")
            row[f"{col}_p95"] = float(np.percentile(v, 95)) if len(v) else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)
