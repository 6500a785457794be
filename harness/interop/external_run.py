"""A run folder from someone else's estimates: ``proxbench score SEQ --estimates FILE``.

The folder is the one ``proxbench run`` writes (run.json with provenance and file records,
config.yaml, estimates / timings / modes tables, then the scorecard), so ``report``, ``compare``,
``query`` and ``gate`` treat it like any run. Every frame of the sequence gets a row: a frame the
file does not mention is ``no_estimate`` (reason "not in the estimates file"); the mode is the
file's where it gives one, else ``external``. Latency is recorded as the ``total`` stage where the
file gives it (proxbench CSV ``latency_ms``, BOP19 ``time``), else the timing metrics are NaN; the
proxbench CSV's ``stage_ms`` (JSON) gives the other stages, so its round trip loses nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.core.estimates import PoseEstimate, Status
from harness.core.fileio import file_sha256
from harness.core.rundir import RunPaths
from harness.core.seqlayout import SequenceReader
from harness.interop.estimates_io import ExternalEstimates, read_estimates, with_frames_info
from harness.interop.protocol import EXTERNAL_MODE

NOT_IN_FILE = "not in the estimates file"


def pose_estimates(est: ExternalEstimates, t_s: np.ndarray) -> list[PoseEstimate]:
    """One PoseEstimate per sequence frame (``t_s`` (N,)), from the external table."""
    by_frame = {int(f): k for k, f in enumerate(est.frames)}
    out = []
    for i, t in enumerate(t_s):
        mode = (est.modes or {}).get(i, EXTERNAL_MODE)
        k = by_frame.get(i)
        if k is None:
            out.append(PoseEstimate(i, float(t), Status.NO_ESTIMATE, mode, reason=NOT_IN_FILE, source=est.source))
            continue
        status = Status(est.status[k])
        T = est.T_cam_target[k] if status is Status.OK else None
        conf = float(est.confidence[k]) if est.confidence is not None and np.isfinite(est.confidence[k]) else 0.0
        extras = {}
        if est.latency_ms is not None and np.isfinite(est.latency_ms[k]):
            extras["total_ms"] = float(est.latency_ms[k])
        stages = est.stage_ms[k] if est.stage_ms is not None else {}
        out.append(PoseEstimate(i, float(t), status, mode, T, conf, est.reason[k], est.source, stages, extras=extras))
    return out


def score_external(
    sequence_root: Path, estimates: Path, fmt: str, run_root: Path, frames_info: Path | None = None
) -> RunPaths:
    """Read ``estimates`` (``fmt``), write the run folder at ``run_root`` (must not exist), score it.
    ``frames_info``: a proxbench CSV (``export`` writes ``proxbench_frames.csv`` beside a run's TUM,
    BOP or Kelvins file) that supplies what those formats cannot carry; the poses stay the file's."""
    from harness.runner import copy_model, finish_external, score_run, start_run_folder

    seq = SequenceReader(sequence_root)
    t_s = seq.frames_df["t_s"].to_numpy(float)
    est = read_estimates(estimates, fmt, t_s, (seq.manifest.get("bop") or {}).get("im_ids"))
    config = {
        "estimator": {"kind": "external", "format": fmt, "file": str(Path(estimates).resolve())},
        "sequence": str(Path(sequence_root).resolve()),
    }
    if frames_info is not None and fmt != "csv":
        est = with_frames_info(est, read_estimates(frames_info, "csv", t_s), Path(frames_info))
        config["estimator"]["frames_info"] = str(Path(frames_info).resolve())
    paths = RunPaths(Path(run_root))
    info = start_run_folder(paths, seq, sequence_root, config, list(range(len(seq))))
    info["inputs"]["estimates"] = file_sha256(Path(estimates))
    finish_external(paths, pose_estimates(est, t_s), info)
    copy_model(paths.root, seq)
    score_run(paths.root)
    return paths
