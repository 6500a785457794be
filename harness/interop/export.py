"""``proxbench export SOURCE --format bop|speedplus|tum|csv|rosbag2 --out DIR``: a sequence (truth and images)
or a run (its sequence, plus the run's estimates in the format's results file)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from harness.core.errors import UsageError
from harness.core.seqlayout import SequenceReader
from harness.interop import bop, speedplus, tum
from harness.interop.estimates_io import CSV_POSE, FRAMES_INFO

EXPORT_FORMATS = ("bop", "speedplus", "tum", "csv", "rosbag2")


def export(source: Path, fmt: str, out: Path) -> list[str]:
    """Write ``source`` (a sequence or a run folder) as ``fmt`` under ``out``; returns what was written."""
    from harness.core.rundir import RUN_JSON, read_run_info

    if fmt not in EXPORT_FORMATS:
        raise UsageError(f"export: unknown format '{fmt}' (known: {', '.join(EXPORT_FORMATS)})")
    source, out = Path(source), Path(out)
    run = None
    if (source / RUN_JSON).is_file():
        run = source
        source = Path(read_run_info(run)["sequence"])
    seq = SequenceReader(source)
    out.mkdir(parents=True, exist_ok=True)
    return {"bop": _bop, "speedplus": _speedplus, "tum": _tum, "csv": _csv, "rosbag2": _rosbag2}[fmt](seq, run, out)


def run_poses(run: Path) -> tuple[np.ndarray, np.ndarray, object]:
    """(frames with a pose, their T_cam_target (N, 4, 4), the whole estimates table) of a run."""
    from harness.runner import estimate_poses, load_estimates

    est = load_estimates(run)
    ok = (est["status"] == "ok").to_numpy()
    return est["frame"].to_numpy()[ok], estimate_poses(est)[ok], est


def _tum(seq: SequenceReader, run, out: Path) -> list[str]:
    t_s = seq.frames_df["t_s"].to_numpy(float)
    wrote = []
    for eye in ("left", "right"):
        head = [f"proxbench truth: T_{eye}_target (target frame in the {eye} camera's OpenCV frame, m)"]
        wrote.append(str(tum.write_tum(out / f"truth_{eye}.tum", t_s, seq.poses(eye), head)))
    if run is None:
        return wrote
    frames, T, _ = run_poses(run)
    missing = sorted(set(range(len(seq))) - set(frames.tolist()))
    head = [
        f"proxbench estimate of run {Path(run).name}: T_left_target (m), frames with a pose only",
        f"frames without a pose (absent here): {tum.frame_ranges(missing)}",
        "evo's RPE pairs lines that are adjacent here, across those gaps: use segments/ (README.txt)",
    ]
    wrote.append(str(tum.write_tum(out / "estimate.tum", t_s[frames], T, head)))
    wrote.append(_frames_info(run, out))
    n = tum.write_segments(out, frames, t_s[frames], T, seq.poses()[frames])
    (out / "README.txt").write_text(_TUM_README.format(n=n))
    return [*wrote, f"{out / 'segments'} ({n} segments)"]


def _bop(seq: SequenceReader, run, out: Path) -> list[str]:
    bop.export_bop(seq, out)
    wrote = [str(out / "models"), str(bop.split_dir(out, "left")), str(bop.split_dir(out, "right"))]
    if run is not None:
        frames, T, est = run_poses(run)
        ok = est[est["status"] == "ok"]
        conf = ok["confidence"].to_numpy(float)
        total = _latency_ms(run)
        time_s = ok["frame"].map(total).to_numpy(float) / 1e3 if total else None
        wrote.append(str(bop.write_results_csv(out / "proxbench_estimates-test.csv", frames, T, conf, time_s)))
        wrote.append(_frames_info(run, out))
    return wrote


def _speedplus(seq: SequenceReader, run, out: Path) -> list[str]:
    speedplus.export_speedplus(seq, out)
    wrote = [str(out / "camera.json"), str(out / "test.json"), str(out / "images")]
    if run is not None:
        frames, T, _ = run_poses(run)
        wrote.append(str(speedplus.write_submission(out / "submission.csv", frames, T)))
        wrote.append(_frames_info(run, out))
    return wrote


def _rosbag2(seq: SequenceReader, run, out: Path) -> list[str]:
    from harness.interop.rosbag import export_rosbag2

    return [str(export_rosbag2(seq, out))]


def _frames_info(run, out: Path) -> str:
    """``proxbench_frames.csv`` beside a run's TUM / BOP / Kelvins file: what the format cannot carry."""
    return _csv(None, run, out, FRAMES_INFO)[0]


def _csv(seq: SequenceReader | None, run, out: Path, name: str = "estimates.csv") -> list[str]:
    if run is None:
        raise UsageError("export --format csv writes a run's estimates: give a run folder")
    from harness.core import se3
    from harness.core.fileio import read_parquet
    from harness.core.rundir import TIMINGS
    from harness.runner import estimate_poses, load_estimates

    est = load_estimates(run)
    T = estimate_poses(est)
    tim = read_parquet(Path(run) / TIMINGS)
    total = _latency_ms(run)
    tim = tim[tim["stage"] != "total"]
    stages = {int(f): dict(zip(g["stage"], g["ms"].astype(float), strict=True)) for f, g in tim.groupby("frame")}
    path = out / name
    cols = [*CSV_POSE, "status", "reason", "confidence", "latency_ms", "mode", "stage_ms"]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for k, r in enumerate(est.itertuples(index=False)):
            ok = r.status == "ok"
            q = se3.rotmat_to_quat(T[k][:3, :3]) if ok else [""] * 4
            t = T[k][:3, 3] if ok else [""] * 3
            lat = total.get(int(r.frame), float("nan"))
            st = json.dumps(stages.get(int(r.frame), {}))
            w.writerow([r.frame, *(_g(v) for v in (*q, *t)), r.status, r.reason, _g(r.confidence), _g(lat), r.mode, st])
    return [str(path)]


def _latency_ms(run) -> dict[int, float]:
    """frame -> the pipeline's wall-clock ms for it (``timings.parquet``, stage ``total``)."""
    from harness.core.fileio import read_parquet
    from harness.core.rundir import TIMINGS

    tim = read_parquet(Path(run) / TIMINGS)
    tot = tim[tim["stage"] == "total"]
    return dict(zip(tot["frame"].astype(int), tot["ms"].astype(float), strict=True))


def _g(v) -> str:
    return v if isinstance(v, str) else f"{float(v):.17g}"


_TUM_README = """proxbench TUM export (timestamp tx ty tz qx qy qz qw; pose = T_cam_target, metres).

APE, as proxbench scores it (no alignment):
  evo_ape tum truth_left.tum estimate.tum
RPE: evo pairs poses adjacent in a file, so estimate.tum would pair frames across the gaps its
header lists. segments/ holds each unbroken run of frames with a pose ({n} here) as a pair of files:
  evo_rpe tum segments/truth_000.tum segments/est_000.tum --delta 1 --delta_unit f
proxbench's RPE RMSE = sqrt(sum_k n_k rmse_k^2 / sum_k n_k), n_k the pairs of segment k.
"""
