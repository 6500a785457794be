"""Loop 1 (produce) and loop 2 (score): the one place where truth and estimates meet.

``run_sequence`` feeds a rendered sequence's frames (images only) to the pipeline and writes the
estimates, modes and per-stage timings to a run directory, checkpointing as it goes so that a crash
loses nothing already computed. ``score_run`` reads those files and the sequence's truth.
"""

from __future__ import annotations

import pickle
import time
import traceback
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from harness.calibration import WORKLOAD_VERSION, CalibrationWorkload, gc_between_frames
from harness.core import checkpoint
from harness.core.errors import UsageError
from harness.core.estimates import PoseEstimate, Status
from harness.core.fileio import (
    TRUTH_DIGEST,
    DamagedFileError,
    atomic_write_bytes,
    file_sha256,
    read_parquet,
    table_hash,
    truth_digest,
)
from harness.core.fileio import atomic_write_parquet as write_parquet
from harness.core.progress import progress_bar
from harness.core.provenance import environment, git_commit, package_versions
from harness.core.rundir import (
    CHECKPOINT,
    CONFIG,
    FINISHED,
    FRAMES_SCORED,
    MODEL,
    POSE_BANDS,
    SCORECARD,
    TIMINGS,
    RunPaths,
    read_run_info,
    verify_run,
    write_run_info,
)
from harness.core.seqlayout import SequenceReader
from harness.core.threads import blas_threads, lower_this_thread, opencv_threads

CHECKPOINT_S = 3.0  # at most this much pipeline work is lost to a crash or a kill
CALIBRATION_STAGE = "calibration"
GC_STAGE = "gc"  # Python's garbage collection, run between frames (harness.calibration.BetweenFrames)


# the runner's clocks, kept in the estimate's extras while the run goes; written to timings.parquet
# only, so that estimates.parquet is a function of the inputs (the same bytes on any machine, load
# or threading: its hash compares a streamed, read-ahead or serial run)
TIMING_EXTRAS = ("total_ms", "gc_ms", "calibration_ms", "ahead_ms")
AHEAD_STAGE = "ahead"  # the frame's work done on the pipeline's worker before its step (in its total)


def estimate_rows(ests: list[PoseEstimate]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(estimates, timings) tables; T_cam_target is stored row-major as 16 floats (NaN when none).
    Wall-clock figures (the stages, the total, the collection, the calibration chunk) go to the
    timings table only."""
    rows, times = [], []
    for e in ests:
        T = np.full(16, np.nan) if e.T_cam_target is None else np.asarray(e.T_cam_target, float).ravel()
        row = {
            "frame": e.index,
            "t_s": e.t_s,
            "status": e.status.value,
            "mode": str(e.mode),
            "source": e.source,
            "confidence": e.confidence,
            "reason": e.reason,
            "T_cam_target": T.tolist(),
        }
        row |= {f"x_{k}": float(v) for k, v in e.extras.items() if k not in TIMING_EXTRAS}
        rows.append(row)
        times += [{"frame": e.index, "stage": k, "ms": float(v)} for k, v in e.stage_ms.items()]
        times.append({"frame": e.index, "stage": "total", "ms": float(e.extras.get("total_ms", np.nan))})
        if "calibration_ms" in e.extras:  # the calibration chunk timed right after this frame (not pipeline work)
            times.append({"frame": e.index, "stage": CALIBRATION_STAGE, "ms": float(e.extras["calibration_ms"])})
        if "gc_ms" in e.extras:
            times.append({"frame": e.index, "stage": GC_STAGE, "ms": float(e.extras["gc_ms"])})
        if "ahead_ms" in e.extras:
            times.append({"frame": e.index, "stage": AHEAD_STAGE, "ms": float(e.extras["ahead_ms"])})
    timings = pd.DataFrame(times, columns=["frame", "stage", "ms"])
    return pd.DataFrame(rows), timings


READ_AHEAD = 2  # frames decoded ahead of the pipeline (bounded: memory stays flat)


def run_sequence(
    sequence_root: Path,
    pipeline,
    run_root: Path,
    config: dict,
    progress: bool = True,
    frames: list[int] | None = None,
    calibration: CalibrationWorkload | None = None,
    resume: bool = False,
    read_ahead_frames: int = READ_AHEAD,
    live=None,
    verified: bool = False,
) -> RunPaths:
    """Run the pipeline over the sequence into ``run_root`` (which must not exist yet, unless
    ``resume``: then the run continues from its last checkpoint, and its results are those of a run
    that was never stopped).

    With ``calibration``, one chunk of that fixed workload is timed right after every frame and
    stored as the ``calibration`` stage of ``timings.parquet``, so that latency can be judged as a
    ratio that survives a slower or loaded machine (``metrics.rate.calibrated_latency``).
    Without it, ``read_ahead_frames`` frames are read ahead on a thread (0: each in turn).
    ``live`` (``harness.stream.LiveSequence``): the sequence is still rendering into
    ``sequence_root``, and each frame is run as soon as it is written (the run folder says
    ``streamed``: its latencies were taken beside the render). ``verified``: the caller has just
    hashed every file of the sequence, so frames are read without hashing them again."""
    # the runner's: the pipeline gets frames from it, nothing else
    seq = live if live is not None else SequenceReader(sequence_root, verified=verified)
    paths = RunPaths(Path(run_root))
    idx = list(range(len(seq))) if frames is None else list(frames)
    if resume:
        info = read_run_info(paths.root)
        ests, pipeline = _load_checkpoint(paths, pipeline, info, idx)
    else:
        info, ests = start_run_folder(paths, seq, sequence_root, config, idx, calibration), []
    bar = progress_bar(len(idx), progress, "pipeline")
    bar.update(len(ests))
    try:
        with blas_threads(), opencv_threads():
            _frame_loop(seq, pipeline, idx, paths, ests, bar, calibration, info, read_ahead_frames)
        info["status"] = FINISHED
    except BaseException as exc:
        info["status"] = "interrupted" if isinstance(exc, KeyboardInterrupt) else "crashed"
        info["error"] = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        info["traceback"] = traceback.format_exc()
        raise
    finally:
        bar.close()
        info["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        _checkpoint(paths, ests, pipeline, info)
    return paths


def start_run_folder(paths: RunPaths, seq: SequenceReader, sequence_root: Path, config: dict, idx, calibration=None):
    """Create the run folder (it must not exist) with its config and a ``running`` run.json."""
    paths.root.mkdir(parents=True, exist_ok=False)
    atomic_write_bytes(paths / CONFIG, yaml.safe_dump(config, sort_keys=False).encode())
    info = {
        "status": "running",
        "frames_total": len(idx),
        "frames_done": 0,
        "frame_list": None if idx == list(range(len(seq))) else idx,
        "sequence": str(Path(sequence_root).resolve()),
        "sequence_hash": seq.manifest.get("sequence_hash"),
        # a streamed run's sequence has no manifest until its render ends (harness.experiment fills it in)
        "inputs": {"manifest.json": _sha_or_none(Path(sequence_root) / "manifest.json")},
        "scenario_seed": seq.manifest.get("seed"),
        "git_commit": git_commit(),
        "packages": package_versions(),
        "environment": environment(),
        "started_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    if hasattr(seq, "stream"):
        info["streamed"] = "the pipeline ran on each frame as it rendered: its latencies were taken beside the render"
        info["scenario_spec"] = seq.manifest["spec"]  # to render it again should the run stop before its render ends
    if calibration is not None:
        info["calibration"] = {
            "workload_version": WORKLOAD_VERSION,
            "seed": calibration.seed,
            "repeats": calibration.repeats,
            "opencv_threads": 1,
        }
    write_run_info(paths.root, info)
    return info


def _sha_or_none(path: Path) -> str | None:
    return file_sha256(path) if path.exists() else None


def _frame_loop(seq, pipeline, idx, paths: RunPaths, ests, bar, calibration, info, depth: int = 0) -> None:
    """Step the pipeline frame by frame (timed), a calibration chunk after each when asked; a
    checkpoint (estimates, timings, the pipeline's state, run.json) every ``CHECKPOINT_S``."""
    if calibration is not None:
        calibration.warm_up()
    last = time.perf_counter()
    todo = idx[len(ests) :]
    # untimed runs read the next frames on a thread while the pipeline steps; the gate's timed runs
    # read each frame in turn, so that nothing runs beside a timed frame
    serial = calibration is not None or depth <= 0
    if hasattr(seq, "stream"):  # a sequence still rendering: each frame as soon as it is written
        frames = seq.stream(todo)
    else:
        frames = (seq.frame(i) for i in todo) if serial else read_ahead(seq, todo, depth)
    # untimed runs also hand the pipeline the frame after this one, so it may begin that frame's work
    ahead = not serial and not hasattr(seq, "stream") and getattr(pipeline, "looks_ahead", False)
    with gc_between_frames() as gc_pause:
        for frame, next_frame in _with_next(frames) if ahead else ((f, None) for f in frames):
            _frame(frame, pipeline, ests, calibration, gc_pause, next_frame)  # images only: never the truth
            bar.update(1)
            if time.perf_counter() - last >= CHECKPOINT_S and len(ests) < len(idx):
                _checkpoint(paths, ests, pipeline, info)
                last = time.perf_counter()


READ_THREADS = 2  # frames decoded side by side (cv2.imdecode releases the GIL)


def read_ahead(seq, indices: list[int], depth: int = READ_AHEAD, threads: int = READ_THREADS):
    """The frames ``seq.frame(i)`` in order, each read (PNG decode, size and hash checks) on a pool
    of ``threads`` worker threads up to ``depth`` frames ahead of the consumer. A read error is
    raised at the frame it concerns; the workers stop when the consumer stops."""
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    todo = iter(indices)
    pool = ThreadPoolExecutor(max(1, min(threads, depth)), "proxbench-read-ahead", initializer=lower_this_thread)
    window: deque = deque(pool.submit(seq.frame, i) for _, i in zip(range(depth), todo, strict=False))
    try:
        while window:
            frame = window.popleft().result()  # a read error is raised here, at its frame
            nxt = next(todo, None)
            if nxt is not None:
                window.append(pool.submit(seq.frame, nxt))
            yield frame
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _with_next(frames):
    """(frame, the frame after it or None) pairs of an iterator."""
    it = iter(frames)
    cur = next(it, None)
    while cur is not None:
        nxt = next(it, None)
        yield cur, nxt
        cur = nxt


def _frame(frame, pipeline, ests: list[PoseEstimate], calibration, gc_pause, next_frame=None) -> None:
    """One timed step (the pipeline's work for the frame done ahead, ``ahead_ms``, counted in its
    total); then, untimed by it, the garbage collection and the calibration chunk."""
    t0 = time.perf_counter()
    est = pipeline.step(frame) if next_frame is None else pipeline.step(frame, next_frame)
    est.extras["total_ms"] = (time.perf_counter() - t0) * 1e3 + est.extras.get("ahead_ms", 0.0)
    est.extras["gc_ms"] = gc_pause.collect()
    if calibration is not None:
        est.extras["calibration_ms"] = calibration.run_ms()
    ests.append(est)


def finish_external(paths: RunPaths, ests: list[PoseEstimate], info: dict) -> None:
    """Write the estimates of another estimator (``harness.interop``) and mark the run finished."""
    info["status"] = FINISHED
    info["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    _record(paths, ests, info)


def _checkpoint(paths: RunPaths, ests: list[PoseEstimate], pipeline, info: dict) -> None:
    """The pipeline's state and the estimates so far first, the tables next, run.json (which
    records every file's size and hash) last: a kill at any point leaves a run that resumes."""
    state = {"frames_done": len(ests), "estimates": ests, "pipeline": checkpoint.dumps(pipeline)}
    atomic_write_bytes(paths / CHECKPOINT, pickle.dumps(state, protocol=5))
    _record(paths, ests, info)


def _record(paths: RunPaths, ests: list[PoseEstimate], info: dict) -> None:
    """The tables, then run.json (which records every file's size and hash) last."""
    _write(paths, ests)
    info["frames_done"] = len(ests)
    write_run_info(paths.root, info)


def _load_checkpoint(paths: RunPaths, fresh, info: dict, idx: list[int]):
    """(estimates so far, pipeline in its checkpointed state) of a run being resumed."""
    if info.get("status") == FINISHED:
        raise UsageError(f"{paths.root} is finished; nothing to resume")
    if info.get("frames_total") != len(idx):
        raise UsageError(f"{paths.root}: the run has {info.get('frames_total')} frames, its sequence {len(idx)}")
    try:
        state = pickle.loads((paths / CHECKPOINT).read_bytes())  # a run folder of your own: pickles run code
        pipeline = checkpoint.loads(state["pipeline"], fresh)
    except FileNotFoundError:
        return [], fresh  # killed before its first checkpoint: start from the first frame
    except (pickle.UnpicklingError, EOFError, KeyError, TypeError, AttributeError) as e:
        raise DamagedFileError(paths / CHECKPOINT, f"cannot be loaded ({e})") from None
    return list(state["estimates"]), pipeline


def _write(paths: RunPaths, ests: list[PoseEstimate]) -> None:
    est, tim = estimate_rows(ests)
    write_parquet(paths.estimates, est)
    write_parquet(paths.timings, tim)
    write_parquet(paths.modes, est[["frame", "t_s", "mode", "status"]] if len(est) else pd.DataFrame())


def load_estimates(run_root: Path) -> pd.DataFrame:
    return read_parquet(Path(run_root) / "estimates.parquet")


def estimate_poses(est: pd.DataFrame) -> np.ndarray:
    """(N, 4, 4) T_cam_target stack from an estimates table (NaN where there is none)."""
    return (
        np.stack([np.asarray(T, float).reshape(4, 4) for T in est["T_cam_target"]]) if len(est) else np.zeros((0, 4, 4))
    )


def score_run(run_root: Path, bands=None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Loop 2: per-frame errors joined with truth, the band table and the Scorecard, all read from
    files (each checked against its record first) and written into the run (frames_scored.parquet,
    pose_bands.csv, scorecard.json). A partial run is scored over its frames and says so."""
    from metrics.pose import ALL_BANDS_M, band_table, frame_errors
    from metrics.score import build_scorecard

    run_root = Path(run_root)
    info = verify_run(run_root, full=True)
    seq = SequenceReader(Path(info["sequence"]))
    est = load_estimates(run_root)
    truth = seq.truth_df.set_index("frame").loc[est["frame"].to_numpy()]
    T_true = np.stack([np.asarray(T, float).reshape(4, 4) for T in truth["T_left_target"]]).reshape(-1, 4, 4)
    T_est = estimate_poses(est)
    frames = est[["frame", "t_s", "status", "mode"]].copy()
    frames["range_m"] = truth["range_m"].to_numpy()
    frames["has_estimate"] = (est["status"] == Status.OK.value).to_numpy()
    errs = frame_errors(T_est, T_true, frames["range_m"].to_numpy())
    frames = pd.concat([frames.reset_index(drop=True), errs], axis=1)
    table = band_table(frames, bands or ALL_BANDS_M)
    timings = read_parquet(run_root / TIMINGS)
    inputs = {
        "estimates.parquet": table_hash(est),
        "timings.parquet": table_hash(timings),
        "truth.parquet": seq.manifest["tables"]["truth.parquet"],
        TRUTH_DIGEST: truth_digest(seq.truth_df),
    }
    card = build_scorecard(run_root.name, frames, T_est, T_true, timings, seq.model()["scoring_points_m"], inputs)
    card.run = {k: info.get(k) for k in ("status", "frames_done", "frames_total")}
    write_parquet(run_root / FRAMES_SCORED, frames)
    atomic_write_bytes(run_root / POSE_BANDS, table.to_csv(index=False).encode())
    atomic_write_bytes(run_root / SCORECARD, card.to_json().encode())
    write_run_info(run_root, info)
    return frames, table


def copy_model(run_root: Path, seq: SequenceReader) -> None:
    """The sequence's model file (wireframe and scoring points, verified) into the run, for reports
    that outlive the cache."""
    atomic_write_bytes(Path(run_root) / MODEL, seq.model_bytes())
    write_run_info(Path(run_root), read_run_info(Path(run_root)))
