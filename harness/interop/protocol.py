"""The external-estimator protocol: ``proxbench run SCENARIO --estimator "CMD ..."``.

proxbench starts CMD (a shell command line) once per run and talks to it over pipes, one JSON object
per line, one line each way per frame (paths, never pixels):

proxbench -> estimator (stdin)::

    {"frame": 0, "t_s": 0.0, "left": "/seq/left/000000.png", "right": "/seq/right/000000.png",
     "bit_depth": 12, "exposure_ms": 2.0,
     "protocol": "proxbench-estimator/1", "rig": "/seq/rig.json", "model": "/seq/model.npz",
     "target": {"mockup": "radarsat", "params": {}}}        <- the last four keys: first line only

Images are 16-bit PNGs whose top ``bit_depth`` bits are the DN; ``rig.json`` holds OpenCV
intrinsics and ``T_left_right``; ``model.npz`` the target's mesh (metres, target frame).

estimator -> proxbench (stdout)::

    {"frame": 0, "status": "ok", "T_cam_target": [16 numbers, row-major, metres],
     "confidence": 0.9, "reason": "", "mode": "sr_track", "stage_ms": {"detect": 3.1}}

``status`` is ok, no_estimate, lost or rejected; only ``frame`` and ``status`` are required
(``T_cam_target`` with ok). Latency per frame is measured by proxbench from the line sent to the
line received. A frame without a reply within ``timeout_s`` is recorded as no_estimate ("no reply
within ... s") and the run goes on; a late reply to an earlier frame is skipped. An unreadable
reply is recorded as rejected with the reason. An estimator that exits ends the run as crashed,
with its exit code. The estimator's stderr is passed through.
"""

from __future__ import annotations

import json
import queue
import shlex
import subprocess
import threading
import time
from pathlib import Path

import numpy as np

from harness.core.estimates import PoseEstimate, Status
from harness.core.seqlayout import MODEL_FILE, RIG, image_relpath

PROTOCOL = "proxbench-estimator/1"
EXTERNAL_MODE = "external"


class EstimatorExitedError(RuntimeError):
    """The external estimator stopped before the run ended."""


class ExternalProcessPipeline:
    """A pipeline (``step(frame) -> PoseEstimate``) that is another process."""

    def __init__(self, command: str, timeout_s: float = 30.0):
        self.command, self.timeout_s = command, float(timeout_s)
        self.sequence_root: Path | None = None
        self.target: dict = {}
        self._proc: subprocess.Popen | None = None
        self._lines: queue.Queue = queue.Queue()

    def bind(self, sequence_root: Path, target: dict) -> None:
        """The sequence whose image paths are sent, and the target's mockup (for the first line)."""
        self.sequence_root, self.target = Path(sequence_root).resolve(), dict(target)

    def __getstate__(self) -> dict:  # a checkpoint records the command, never the process
        return {"command": self.command, "timeout_s": self.timeout_s}

    def _start(self) -> None:
        self._proc = subprocess.Popen(
            shlex.split(self.command), stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1
        )
        threading.Thread(target=self._read, args=(self._proc.stdout,), daemon=True).start()

    def _read(self, stream) -> None:
        for line in stream:
            self._lines.put(line)
        self._lines.put(None)  # end of stream: the process exited

    def request(self, frame) -> dict:
        root = self.sequence_root
        msg = {
            "frame": int(frame.index),
            "t_s": float(frame.t_s),
            "left": str(root / image_relpath("left", frame.index)),
            "right": str(root / image_relpath("right", frame.index)),
            "bit_depth": int(frame.bit_depth),
            "exposure_ms": float(frame.exposure_ms),
        }
        if self._proc is None:
            msg |= {
                "protocol": PROTOCOL,
                "rig": str(root / RIG),
                "model": str(root / MODEL_FILE),
                "target": self.target,
            }
        return msg

    def step(self, frame) -> PoseEstimate:
        if self.sequence_root is None:
            raise RuntimeError("ExternalProcessPipeline.bind(sequence) first")
        msg = self.request(frame)
        if self._proc is None:
            self._start()
        try:
            self._proc.stdin.write(json.dumps(msg) + "\n")
            self._proc.stdin.flush()
        except BrokenPipeError:
            raise EstimatorExitedError(self._exit_text()) from None
        return self._reply(frame, time.perf_counter() + self.timeout_s)

    def _reply(self, frame, deadline: float) -> PoseEstimate:
        while True:
            try:
                line = self._lines.get(timeout=max(0.0, deadline - time.perf_counter()))
            except queue.Empty:
                return _estimate(frame, Status.NO_ESTIMATE, f"external: no reply within {self.timeout_s:g} s")
            if line is None:
                raise EstimatorExitedError(self._exit_text())
            try:
                r = json.loads(line)
                if int(r["frame"]) < frame.index:
                    continue  # a late reply to a frame that timed out
                return parse_reply(r, frame)
            except (ValueError, KeyError, TypeError) as e:
                return _estimate(frame, Status.REJECTED, f"external: unreadable reply ({e}): {line.strip()[:80]}")

    def _exit_text(self) -> str:
        code = self._proc.wait(timeout=5) if self._proc is not None else None
        return f"the external estimator '{self.command}' exited (code {code}) before the run ended"

    def close(self) -> None:
        if self._proc is None:
            return
        try:
            self._proc.stdin.close()
            self._proc.wait(timeout=5)
        except (subprocess.TimeoutExpired, BrokenPipeError, OSError):
            self._proc.kill()
        self._proc = None


def parse_reply(r: dict, frame) -> PoseEstimate:
    """A reply line (parsed) as the frame's PoseEstimate; ValueError / KeyError on a bad one."""
    if int(r["frame"]) != frame.index:
        raise ValueError(f"reply for frame {r['frame']}, expected {frame.index}")
    status = Status(r["status"])
    T = None
    if status is Status.OK:
        T = np.asarray(r["T_cam_target"], float).reshape(4, 4)
        R = T[:3, :3]
        if not (np.isfinite(T).all() and np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
            raise ValueError("T_cam_target is not a rigid transform")
    return PoseEstimate(
        frame.index,
        frame.t_s,
        status,
        str(r.get("mode") or EXTERNAL_MODE),
        T,
        float(r.get("confidence") or 0.0),
        str(r.get("reason") or ""),
        "external",
        {f"external.{k}": float(v) for k, v in (r.get("stage_ms") or {}).items()},
    )


def _estimate(frame, status: Status, reason: str) -> PoseEstimate:
    return PoseEstimate(frame.index, frame.t_s, status, EXTERNAL_MODE, reason=reason, source="external")
