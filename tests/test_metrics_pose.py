"""metrics.pose: hand-computed cases, truth as estimate, bands."""

import numpy as np
import pandas as pd

from harness.core import se3
from metrics.pose import (
    MEDIUM_BANDS_M,
    assign_band,
    band_table,
    frame_errors,
    relative_translation_error,
    rotation_error_deg,
    translation_error_m,
)


def test_hand_computed_errors():
    T_true = se3.make_T(np.eye(3), [0, 0, 10.0])
    T_est = se3.make_T(se3.so3_exp([0, 0, np.radians(3.0)]), [0.03, 0.04, 10.0])
    assert np.isclose(translation_error_m(T_est[None], T_true[None])[0], 0.05)
    assert np.isclose(rotation_error_deg(T_est[None], T_true[None])[0], 3.0)
    assert np.isclose(relative_translation_error(T_est[None], T_true[None], [10.0])[0], 0.005)


def test_truth_as_estimate_is_perfect(rng):
    T = np.stack([se3.make_T(se3.random_rotation(rng), rng.normal(size=3)) for _ in range(20)])
    assert np.allclose(translation_error_m(T, T), 0)
    assert np.allclose(rotation_error_deg(T, T), 0, atol=1e-5)


def test_rotation_error_is_symmetric_and_geodesic(rng):
    A = np.stack([se3.make_T(se3.random_rotation(rng), np.zeros(3)) for _ in range(50)])
    B = np.stack([se3.make_T(se3.random_rotation(rng), np.zeros(3)) for _ in range(50)])
    e = rotation_error_deg(A, B)
    assert np.allclose(e, rotation_error_deg(B, A))
    ref = [se3.rotation_angle_deg(a[:3, :3].T @ b[:3, :3]) for a, b in zip(A, B, strict=True)]
    assert np.allclose(e, ref, atol=1e-6)


def test_missing_estimates_are_nan_not_dropped():
    T_true = np.stack([np.eye(4)] * 3)
    T_est = T_true.copy()
    T_est[1] = np.nan
    df = frame_errors(T_est, T_true, np.array([5.0, 5.0, 5.0]))
    assert len(df) == 3 and np.isnan(df["t_err_m"][1]) and df["t_err_m"][0] == 0


def test_bands_include_both_ends_and_boundaries_go_near():
    labels = assign_band(np.array([20.0, 15.0, 10.0, 7.0, 5.0, 2.0, 1.9, 25.0]), MEDIUM_BANDS_M)
    assert list(labels) == ["20-10 m", "20-10 m", "10-5 m", "10-5 m", "5-2 m", "5-2 m", "", ""]


def test_band_table_counts_frames_and_estimates():
    frames = pd.DataFrame(
        {
            "range_m": [15.0, 12.0, 8.0, 3.0],
            "has_estimate": [True, False, True, True],
            "t_err_m": [0.1, np.nan, 0.02, 0.01],
            "t_err_pct": [0.67, np.nan, 0.25, 0.33],
            "r_err_deg": [1.0, np.nan, 0.5, 0.2],
        }
    )
    t = band_table(frames).set_index("band")
    assert t.loc["20-10 m", "frames"] == 2 and t.loc["20-10 m", "estimates"] == 1
    assert np.isclose(t.loc["20-10 m", "t_err_m_median"], 0.1)
    assert np.isclose(t.loc["5-2 m", "r_err_deg_p95"], 0.2)
