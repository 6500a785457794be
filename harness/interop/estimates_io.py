"""External estimates: one table (frame, T_cam_target, status, confidence, latency) from any format.

``read_estimates(path, fmt, frames_t_s)`` reads proxbench CSV, TUM, BOP19 CSV or a Kelvins (SPEED+)
submission and checks it against the sequence's frames: a frame that does not exist, a duplicate,
a bad quaternion or a translation that looks like millimetres given as metres is a ``UsageError``
naming the line. Frames the file does not mention are ``no_estimate`` when the run is written.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.core import se3
from harness.core.errors import UsageError
from harness.core.estimates import Status
from harness.interop.tum import quat_wxyz_checked, read_tum

FORMATS = ("csv", "tum", "bop", "kelvins")
CSV_POSE = ("frame", "qw", "qx", "qy", "qz", "tx_m", "ty_m", "tz_m")
CSV_OPTIONAL = ("status", "reason", "confidence", "latency_ms", "mode", "stage_ms")  # stage_ms: JSON {stage: ms}
STATUSES = {s.value for s in Status}
TIME_MATCH_S = 1e-6  # a TUM timestamp names the frame whose t_s is this close
MAX_RANGE_M = 1000.0  # beyond this a translation is taken for millimetres given as metres


@dataclass
class ExternalEstimates:
    """Per listed frame: ``T_cam_target`` (N, 4, 4) metres, or NaN with a non-ok status."""

    frames: np.ndarray
    T_cam_target: np.ndarray
    status: list[str] = field(default_factory=list)
    reason: list[str] = field(default_factory=list)
    confidence: np.ndarray | None = None
    latency_ms: np.ndarray | None = None
    modes: dict[int, str] | None = None  # frame -> the supervisor's mode, where the file gives it
    stage_ms: list[dict[str, float]] | None = None  # per listed frame: its stages' times, where given
    source: str = ""

    def __post_init__(self) -> None:
        n = len(self.frames)
        self.status = self.status or ["ok"] * n
        self.reason = self.reason or [""] * n


def read_estimates(path: Path, fmt: str, frames_t_s: np.ndarray, im_ids=None) -> ExternalEstimates:
    """Estimates in ``fmt`` (one of FORMATS) for a sequence whose frame i is at ``frames_t_s[i]``;
    ``im_ids[i]``: the BOP image id of frame i (a sequence imported from BOP; default: i)."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"estimates: {path} is not a file")
    readers = {"csv": _read_csv, "tum": _read_tum, "bop": _read_bop, "kelvins": _read_kelvins}
    if fmt not in readers:
        raise UsageError(f"estimates: unknown format '{fmt}' (known: {', '.join(FORMATS)})")
    est = readers[fmt](path, np.asarray(frames_t_s, float))
    if fmt == "bop" and im_ids is not None:
        est.frames = _frames_of_im_ids(est.frames, im_ids, path)
    _check(est, len(frames_t_s), path)
    est.source = f"{fmt}:{path.name}"
    return est


def _check(est: ExternalEstimates, n_frames: int, path: Path) -> None:
    f = np.asarray(est.frames)
    bad = f[(f < 0) | (f >= n_frames)]
    if len(bad):
        raise UsageError(f"{path}: frame {int(bad[0])} does not exist (the sequence has frames 0-{n_frames - 1})")
    uniq, counts = np.unique(f, return_counts=True)
    if (counts > 1).any():
        raise UsageError(f"{path}: frame {int(uniq[counts > 1][0])} is given more than once")
    t = est.T_cam_target[:, :3, 3]
    far = np.isfinite(t).all(axis=1) & (np.linalg.norm(t, axis=1) > MAX_RANGE_M)
    if far.any():
        k = int(np.flatnonzero(far)[0])
        raise UsageError(
            f"{path}: frame {int(f[k])} is {np.linalg.norm(t[k]):.0f} m away: translations are in metres "
            "(millimetres are only for the BOP format)"
        )


def _frames_of_im_ids(ids: np.ndarray, im_ids, path: Path) -> np.ndarray:
    frame_of = {int(i): k for k, i in enumerate(im_ids)}
    missing = [int(i) for i in ids if int(i) not in frame_of]
    if missing:
        raise UsageError(f"{path}: image id {missing[0]} is not in the scene (ids {im_ids[0]}..{im_ids[-1]})")
    return np.array([frame_of[int(i)] for i in ids], int)


def _pose(q_wxyz, t_m, where: str) -> np.ndarray:
    return se3.make_T(quat_wxyz_checked(q_wxyz, where), np.asarray(t_m, float))


def _read_csv(path: Path, _t_s: np.ndarray) -> ExternalEstimates:
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    missing = [c for c in CSV_POSE if c not in (reader.fieldnames or [])]
    if missing:
        raise UsageError(f"{path}: missing columns {missing} (needs {', '.join(CSV_POSE)})")
    frames, Ts, status, reason, conf, lat, mode, stages = [], [], [], [], [], [], {}, []
    for n, r in enumerate(rows, 2):
        st = (r.get("status") or "ok").strip()
        frames.append(_int(r["frame"], f"{path}:{n}"))
        if st == "ok":
            q = [_num(r[k], f"{path}:{n}") for k in ("qw", "qx", "qy", "qz")]
            Ts.append(_pose(q, [_num(r[k], f"{path}:{n}") for k in ("tx_m", "ty_m", "tz_m")], f"{path}:{n}"))
        else:
            Ts.append(np.full((4, 4), np.nan))
        status.append(st)
        reason.append(r.get("reason") or "")
        conf.append(_num(r.get("confidence") or "nan", f"{path}:{n}"))
        lat.append(_num(r.get("latency_ms") or "nan", f"{path}:{n}"))
        if r.get("mode"):
            mode[frames[-1]] = r["mode"]
        stages.append(_stages(r.get("stage_ms") or "{}", f"{path}:{n}"))
    if st_bad := sorted(set(status) - STATUSES):
        raise UsageError(f"{path}: unknown status {st_bad} (known: {', '.join(sorted(STATUSES))})")
    out = ExternalEstimates(np.array(frames, int), np.array(Ts).reshape(-1, 4, 4), status, reason)
    out.confidence, out.latency_ms = np.array(conf), np.array(lat)
    out.modes = mode or None
    out.stage_ms = stages if any(stages) else None
    return out


def _stages(text: str, where: str) -> dict[str, float]:
    try:
        d = json.loads(text)
        return {str(k): float(v) for k, v in d.items()}
    except (ValueError, TypeError, AttributeError):
        raise UsageError(f"{where}: stage_ms is not a JSON object of stage: ms") from None


def _read_tum(path: Path, t_s: np.ndarray) -> ExternalEstimates:
    ts, Ts = read_tum(path)
    frames = []
    for t in ts:
        k = int(np.argmin(np.abs(t_s - t))) if len(t_s) else -1
        if k < 0 or abs(t_s[k] - t) > TIME_MATCH_S:
            raise UsageError(f"{path}: no frame at t = {t!r} s (frames are at {t_s[0]:g}..{t_s[-1]:g} s)")
        frames.append(k)
    return ExternalEstimates(np.array(frames, int), Ts)


def _read_bop(path: Path, _t_s: np.ndarray) -> ExternalEstimates:
    """BOP19 results: ``scene_id,im_id,obj_id,score,R,t,time``; R row-major, t in mm, time in s
    (-1: unknown). The best-scoring estimate per image is taken."""
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    need = ("scene_id", "im_id", "obj_id", "score", "R", "t", "time")
    if any(c not in (reader.fieldnames or []) for c in need):
        raise UsageError(f"{path}: a BOP19 results file has the columns {','.join(need)}")
    best: dict[int, tuple] = {}
    for n, r in enumerate(rows, 2):
        where = f"{path}:{n}"
        R = np.array([_num(v, where) for v in r["R"].split()]).reshape(3, 3) if len(r["R"].split()) == 9 else None
        if R is None or not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
            raise UsageError(f"{where}: R is not 9 numbers of a rotation matrix (row-major)")
        t = np.array([_num(v, where) for v in r["t"].split()]) / 1000.0
        if len(t) != 3:
            raise UsageError(f"{where}: t is not 3 numbers (mm)")
        im, score, time_s = _int(r["im_id"], where), _num(r["score"], where), _num(r["time"], where)
        if im not in best or score > best[im][0]:
            best[im] = (score, se3.make_T(R, t), time_s)
    frames = np.array(sorted(best), int)
    Ts = np.array([best[k][1] for k in frames]).reshape(-1, 4, 4)
    lat = np.array([best[k][2] * 1e3 if best[k][2] >= 0 else np.nan for k in frames])
    return ExternalEstimates(frames, Ts, confidence=np.array([best[k][0] for k in frames]), latency_ms=lat)


def kelvins_filename(frame: int) -> str:
    """The image name the SPEED+ export gives frame ``frame`` (and a Kelvins file refers to)."""
    return f"img{int(frame):06d}.png"


def _read_kelvins(path: Path, _t_s: np.ndarray) -> ExternalEstimates:
    """A Kelvins (SPEED / SPEED+) submission: ``filename, q0..q3 (scalar first), x, y, z (m)`` per
    line, with or without a header line."""
    frames, Ts = [], []
    with path.open(newline="") as fh:
        for n, row in enumerate(csv.reader(fh), 1):
            if not row or row[0].strip().lower() == "filename":
                continue
            where = f"{path}:{n}"
            if len(row) != 8:
                raise UsageError(f"{where}: a Kelvins line is filename, q0, q1, q2, q3, x, y, z")
            name = row[0].strip()
            stem = Path(name).stem
            if not (stem.startswith("img") and stem[3:].isdigit()):
                raise UsageError(f"{where}: '{name}' is not an exported image name ({kelvins_filename(0)}, ...)")
            frames.append(int(stem[3:]))
            Ts.append(_pose([_num(v, where) for v in row[1:5]], [_num(v, where) for v in row[5:8]], where))
    return ExternalEstimates(np.array(frames, int), np.array(Ts).reshape(-1, 4, 4))


def _num(s: str, where: str) -> float:
    try:
        return float(s)
    except (TypeError, ValueError):
        raise UsageError(f"{where}: '{s}' is not a number") from None


def _int(s: str, where: str) -> int:
    v = _num(s, where)
    if v != int(v):
        raise UsageError(f"{where}: '{s}' is not a whole frame number")
    return int(v)


FRAMES_INFO = "proxbench_frames.csv"  # written by ``export`` beside a run's TUM / BOP / Kelvins file


def with_frames_info(est: ExternalEstimates, info: ExternalEstimates, path: Path) -> ExternalEstimates:
    """The poses of ``est`` with what its format cannot carry taken from ``info`` (a proxbench CSV,
    ``FRAMES_INFO``): each frame's status, reason, mode, confidence, latency and stage times. A frame
    with a pose must be ``ok`` there and a frame without one must not be."""
    pose_of = {int(f): k for k, f in enumerate(est.frames)}
    for k, f in enumerate(info.frames):
        has_pose = int(f) in pose_of
        if has_pose != (info.status[k] == "ok"):
            what = "has a pose" if has_pose else "has no pose"
            raise UsageError(f"{path}: frame {int(f)} {what} in the estimates file but is '{info.status[k]}' here")
    missing = sorted(set(pose_of) - {int(f) for f in info.frames})
    if missing:
        raise UsageError(f"{path}: frame {missing[0]} of the estimates file is not listed here")
    T = np.array(
        [est.T_cam_target[pose_of[int(f)]] if int(f) in pose_of else np.full((4, 4), np.nan) for f in info.frames]
    )
    out = ExternalEstimates(
        info.frames, T.reshape(-1, 4, 4), info.status, info.reason, info.confidence, info.latency_ms
    )
    out.modes, out.stage_ms, out.source = info.modes, info.stage_ms, est.source
    return out
