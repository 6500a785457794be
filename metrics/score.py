"""Build a run's Scorecard from its per-frame table and timings (pure: arrays in, Scorecard out)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from harness.core.estimates import Mode, Status
from metrics import envelopes, failures, rate, speed, trajectory
from metrics.pose import ALL_BANDS_M, assign_band, band_label, frame_errors
from metrics.scorecard import Key, Scorecard


def build_scorecard(
    run_id: str,
    frames: pd.DataFrame,
    T_est: np.ndarray,
    T_true: np.ndarray,
    timings: pd.DataFrame,
    model_points_m: np.ndarray | None = None,
    inputs: dict | None = None,
) -> Scorecard:
    """``frames``: one row per frame in time order with frame, t_s, status, mode, range_m; ``T_est``
    (N, 4, 4) NaN where there is no pose; ``T_true`` (N, 4, 4); ``timings`` long (frame, stage, ms)."""
    sc = Scorecard(run_id, inputs=inputs or {})
    status, mode = frames["status"].to_numpy(), frames["mode"].to_numpy()
    t_s, range_m = frames["t_s"].to_numpy(float), frames["range_m"].to_numpy(float)
    ok = status == Status.OK.value
    err = frame_errors(T_est, T_true, range_m)
    within = envelopes.within_requirement(range_m, err["t_err_m"], err["r_err_deg"])
    _counts(sc, status, ok)
    _bands(sc, range_m, err, ok)
    _flips(sc, range_m, err, ok)
    _requirements(sc, range_m, err)
    _scores(sc, T_est, T_true, ok, model_points_m)
    _failures(sc, status, mode, t_s, range_m, ok, within)
    _rate(sc, timings, frames)
    return sc


def _counts(sc, status, ok):
    n = len(status)
    sc.add("frames", n, "count", "none", n)
    for s in (Status.OK, Status.NO_ESTIMATE, Status.REJECTED, Status.LOST):
        better = "higher" if s is Status.OK else "lower"
        sc.add(Key("count", s.value), int(np.count_nonzero(status == s.value)), "count", better, n)
    sc.add("availability", failures.availability(status), "fraction", "higher", n)


def _bands(sc, range_m, err, ok):
    labels = assign_band(range_m, ALL_BANDS_M)
    for hi, lo in ALL_BANDS_M:
        b = band_label(lo, hi)
        sel = labels == b
        for col, unit in (("t_err_m", "m"), ("t_err_pct", "%"), ("r_err_deg", "deg")):
            for q in (50, 95):
                name = Key(col, statistic=f"p{q}", band=b)
                if not sel.any():
                    sc.na(name, unit, "lower")
                    continue
                v = err[col].to_numpy()[sel & ok]
                sc.add(name, np.percentile(v, q) if len(v) else None, unit, "lower", len(v))


def _flips(sc, range_m, err, ok):
    flip = failures.flipped(ok, err["r_err_deg"].to_numpy())
    sc.add("flipped_frames", int(flip.sum()), "count", "lower", len(ok))
    labels = assign_band(range_m, ALL_BANDS_M)
    for hi, lo in ALL_BANDS_M:
        b = band_label(lo, hi)
        sel = labels == b
        if sel.any():
            sc.add(Key("flipped_frames", band=b), int(flip[sel].sum()), "count", "lower", int(sel.sum()))
        else:
            sc.na(Key("flipped_frames", band=b), "count", "lower")


def _requirements(sc, range_m, err):
    for row in envelopes.band_requirements(range_m, err["t_err_m"], err["r_err_deg"]):
        frac, ok_ = Key("requirement", "fraction", band=row["band"]), Key("requirement", "pass", band=row["band"])
        if row["frames"] == 0:
            sc.na(frac, "fraction", "higher")
            sc.na(ok_, "bool", "higher")
        else:
            sc.add(frac, row["fraction"], "fraction", "higher", row["frames"])
            sc.add(ok_, float(row["pass"]), "bool", "higher", row["frames"])


def _scores(sc, T_est, T_true, ok, points):
    e, t = T_est[ok], T_true[ok]
    n = int(ok.sum())
    if n == 0:
        for name, unit in (
            (Key("speed2019", "mean"), "1"),
            (Key("speed2021", "mean"), "1"),
            (Key("ape_t", "rmse"), "m"),
            (Key("ape_r", "rmse"), "deg"),
            (Key("rpe_t", "rmse"), "m"),
            (Key("add", "mean"), "m"),
            (Key("adi", "mean"), "m"),
            (Key("mssd", "mean"), "m"),
        ):
            sc.add(name, None, unit, "lower", 0)
        return
    sc.add(Key("speed2019", "mean"), float(np.mean(speed.speed_score_2019(e, t))), "1", "lower", n)
    sc.add(Key("speed2021", "mean"), float(np.mean(speed.speed_score_2021(e, t))), "1", "lower", n)
    sc.add(Key("ape_t", "rmse"), trajectory.rmse(trajectory.ape_translation_m(e, t)), "m", "lower", n)
    sc.add(Key("ape_r", "rmse"), trajectory.rmse(trajectory.ape_rotation_deg(e, t)), "deg", "lower", n)
    pair = ok[:-1] & ok[1:]  # RPE only between consecutive frames that both have a pose
    if pair.any():
        E = trajectory.rpe_translation_m(T_est, T_true)[pair]
        sc.add(Key("rpe_t", "rmse"), trajectory.rmse(E), "m", "lower", int(pair.sum()))
    else:
        sc.add(Key("rpe_t", "rmse"), None, "m", "lower", 0)
    if points is not None:
        sc.add(Key("add", "mean"), float(np.mean(speed.add(e, t, points))), "m", "lower", n)
        sc.add(Key("adi", "mean"), float(np.mean(speed.adi(e, t, points))), "m", "lower", n)  # ADD-S, beside ADD
        sc.add(Key("mssd", "mean"), float(np.mean(speed.mssd(e, t, points))), "m", "lower", n)  # BOP19
    else:
        for name in ("add", "adi", "mssd"):
            sc.na(Key(name, "mean"), "m", "lower")


def _failures(sc, status, mode, t_s, range_m, ok, within):
    n = len(status)
    sc.add("time_to_first_pose_s", failures.time_to_first_pose_s(status, t_s), "s", "lower", n)
    lo = failures.losses(status, t_s)
    sc.add("track_losses", len(lo), "count", "lower", n)
    reacq = [d for _, d in lo if np.isfinite(d)]
    if lo:
        sc.add(Key("reacquisition_s", "mean"), float(np.mean(reacq)) if reacq else None, "s", "lower", len(lo))
    else:
        sc.na(Key("reacquisition_s", "mean"), "s", "lower")
    sc.add("false_acquisitions", failures.false_acquisitions(status, mode, within), "count", "lower", n)
    sc.add("divergences", failures.divergences(ok, within), "count", "lower", n)
    sc.add("gross_error_frames", int(failures.gross_errors(ok, within).sum()), "count", "lower", n)
    sc.add("supervisor.chatter", failures.chatter(mode), "count", "lower", n)
    h = failures.handover_range_m(mode, range_m)
    if np.isfinite(h):
        sc.add("supervisor.handover_range_m", h, "m", "none", 1)
    else:
        sc.na("supervisor.handover_range_m", "m", "none")
    contact = np.flatnonzero(mode == Mode.CONTACT.value)
    if len(contact):
        i = contact[-1]
        sc.add("contact.out_of_envelope", float(not (ok[i] and within[i])), "bool", "lower", 1)
    else:
        sc.na("contact.out_of_envelope", "bool", "lower")


def _rate(sc, timings, frames):
    t = timings.assign(stage=timings["stage"].str.split(".").str[:2].str.join("."))  # module.stage
    for stage, row in rate.latency_table(t).iterrows():
        for q in ("p50", "p95", "max"):
            sc.add(Key("latency", f"{q}_ms", stage=stage), row[f"{q}_ms"], "ms", "lower", int(row["frames"]))
    tot = timings[timings["stage"] == "total"].set_index("frame")["ms"].reindex(frames["frame"]).to_numpy()
    cal = timings[timings["stage"] == "calibration"].groupby("frame")["ms"].sum().reindex(frames["frame"]).to_numpy()
    for stat in ("mean", "p50"):
        name, ratio = Key("latency_ratio", stat, stage="total"), rate.calibrated_latency(tot, cal, stat)
        if np.isfinite(ratio):
            sc.add(name, ratio, "x calibration", "lower", int(np.isfinite(cal).sum()))
        else:
            sc.na(name, "x calibration", "lower")  # a run timed without the calibration
    sc.add("rate.achieved_hz", rate.achieved_hz(tot), "Hz", "higher", len(tot))
    for phase, (miss, n) in rate.deadline_misses(tot, frames["mode"].to_numpy()).items():
        if n:
            sc.add(Key("rate", "deadline_miss_fraction", phase=phase), miss / n, "fraction", "lower", n)
        else:
            sc.na(Key("rate", "deadline_miss_fraction", phase=phase), "fraction", "lower")
