"""TUM trajectory files (Sturm et al. 2012; read by evo): ``timestamp tx ty tz qx qy qz qw``.

A pose is ``T_cam_target`` (target frame into the left camera's OpenCV frame, metres): to evo the
camera is the world and the target the body, so evo's APE of an estimate file against a truth file
is proxbench's APE. Numbers are written with 17 significant digits (a float64 round trip).
Frames without a pose are absent from an estimate file, and its header lists them: evo's RPE
pairs poses that are adjacent *in the file*, across such gaps, where proxbench pairs only
consecutive frames. ``write_segments`` writes each unbroken run of frames as its own file pair, so
that evo's RPE per segment pools to proxbench's (see its docstring).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.core import se3
from harness.core.errors import UsageError

UNIT_QUAT_TOL = 1e-3  # |q| must be within this of 1: anything else is not a rotation (or wrong units)


def pose_line(t_s: float, T: np.ndarray) -> str:
    q = se3.rotmat_to_quat(T[:3, :3])  # w, x, y, z
    vals = [t_s, *T[:3, 3], q[1], q[2], q[3], q[0]]
    return " ".join(f"{v:.17g}" for v in vals)


def write_tum(path: Path, t_s: np.ndarray, T_cam_target: np.ndarray, header: list[str] = ()) -> Path:
    """Write poses (N, 4, 4) at times ``t_s`` (N,) seconds; ``header`` lines become ``#`` comments."""
    path = Path(path)
    lines = [f"# {h}" for h in header] + [pose_line(float(t), T) for t, T in zip(t_s, T_cam_target, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def read_tum(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t_s (N,), T_cam_target (N, 4, 4)) of a TUM file; UsageError naming the line on bad input."""
    path = Path(path)
    ts, Ts = [], []
    for n, raw in enumerate(path.read_text().splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        try:
            vals = [float(v) for v in line.replace(",", " ").split()]
        except ValueError:
            raise UsageError(f"{path}:{n}: not numbers: '{line[:60]}'") from None
        if len(vals) != 8 or not np.all(np.isfinite(vals)):
            raise UsageError(f"{path}:{n}: a TUM line has 8 finite numbers (timestamp tx ty tz qx qy qz qw)")
        ts.append(vals[0])
        Ts.append(se3.make_T(quat_wxyz_checked(vals[7:8] + vals[4:7], f"{path}:{n}"), vals[1:4]))
    return np.array(ts), np.array(Ts).reshape(-1, 4, 4)


def quat_wxyz_checked(q_wxyz, where: str) -> np.ndarray:
    """The rotation matrix of a unit quaternion (w, x, y, z); UsageError when |q| is not 1."""
    q = np.asarray(q_wxyz, float)
    norm = float(np.linalg.norm(q))
    if not abs(norm - 1.0) <= UNIT_QUAT_TOL:
        raise UsageError(f"{where}: quaternion {q.tolist()} has norm {norm:.6g}, not 1 (scalar order or units?)")
    return se3.quat_to_rotmat(q)


def segments(frames: np.ndarray) -> list[np.ndarray]:
    """Indices into ``frames`` (sorted frame numbers) of each unbroken run of consecutive frames."""
    frames = np.asarray(frames)
    if len(frames) == 0:
        return []
    cuts = np.flatnonzero(np.diff(frames) != 1) + 1
    return np.split(np.arange(len(frames)), cuts)


def frame_ranges(frames) -> str:
    """'3-7, 12' for frames [3, 4, 5, 6, 7, 12]; 'none' for none."""
    frames = np.asarray(sorted(frames))
    if len(frames) == 0:
        return "none"
    parts = []
    for seg in segments(frames):
        a, b = int(frames[seg[0]]), int(frames[seg[-1]])
        parts.append(str(a) if a == b else f"{a}-{b}")
    return ", ".join(parts)


def write_segments(out: Path, frames: np.ndarray, t_s: np.ndarray, T_est: np.ndarray, T_true: np.ndarray) -> int:
    """``segments/est_NNN.tum`` and ``segments/truth_NNN.tum`` per unbroken run of >= 2 frames with a
    pose. ``evo_rpe tum truth_NNN.tum est_NNN.tum --delta 1 --delta_unit f`` then pairs exactly the
    consecutive frames proxbench pairs; the RPE RMSE over the whole run is
    sqrt(sum_k n_k rmse_k^2 / sum_k n_k), with n_k = frames_k - 1 pairs in segment k. Returns the
    number of segments written."""
    out = Path(out) / "segments"
    out.mkdir(parents=True, exist_ok=True)
    k = 0
    for seg in segments(frames):
        if len(seg) < 2:
            continue
        span = f"frames {int(frames[seg[0]])}-{int(frames[seg[-1]])}, {len(seg) - 1} consecutive pairs"
        write_tum(out / f"est_{k:03d}.tum", t_s[seg], T_est[seg], [f"estimate, {span}"])
        write_tum(out / f"truth_{k:03d}.tum", t_s[seg], T_true[seg], [f"truth, {span}"])
        k += 1
    return k
