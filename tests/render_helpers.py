"""Helpers for the render tests: small specs, rendering into a temporary cache, dot centroids."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness import render_job
from harness.core import se3
from renderers.sequence_io import SequenceReader


def render(scenario: str, overrides: dict, cache: Path, out: Path | None = None) -> SequenceReader:
    sc = render_job.prepare(scenario, overrides)
    res = render_job.render(sc, cache, out_dir=out, progress=False)
    return SequenceReader(res.path)


def dot_centroid(img: np.ndarray, uv: np.ndarray, r_px: float) -> np.ndarray:
    """Background-subtracted intensity centroid in a disc of radius r_px + 2 around uv."""
    H, W = img.shape
    R = r_px + 2.0
    u0, v0 = uv
    x0, x1 = int(np.floor(u0 - R - 3)), int(np.ceil(u0 + R + 3)) + 1
    y0, y1 = int(np.floor(v0 - R - 3)), int(np.ceil(v0 + R + 3)) + 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
    sub = img[y0:y1, x0:x1].astype(float)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    rr = np.hypot(xx - u0, yy - v0)
    bg = np.median(sub[(rr > R) & (rr < R + 3)])
    w = np.where(rr <= R, sub - bg, 0.0)
    return np.array([(w * xx).sum() / w.sum(), (w * yy).sum() / w.sum()])


def projected_dots(reader: SequenceReader, i: int, eye: str, model) -> tuple[np.ndarray, np.ndarray]:
    """Dot centres projected with cv2.projectPoints (rig.json + truth.parquet), and their radii."""
    import cv2

    t = reader.truth(i)
    T = t.T_left_target if eye == "left" else t.T_right_target
    intr = reader.rig.left if eye == "left" else reader.rig.right
    dots = model.visual_target.dots_target_m
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    uv, _ = cv2.projectPoints(dots, rvec, T[:3, 3], intr.K, np.asarray(intr.dist))
    z = se3.transform_points(T, dots)[:, 2]
    return uv[:, 0], model.visual_target.dot_radii_m * intr.fx_px / z


def kill_pipeline_at(monkeypatch, frame_index: int) -> None:
    """Every run's pipeline raises KeyboardInterrupt on frame ``frame_index`` (a kill right after
    the checkpoint of the frame before it, with ``runner.CHECKPOINT_S`` set to 0); undone by
    ``monkeypatch.undo`` or by setting ``Pipeline.step`` back."""
    from algorithms.pipeline import Pipeline

    real_step = Pipeline.step

    def dying_step(self, frame, *next_frame):
        if frame.index == frame_index:
            raise KeyboardInterrupt  # stands in for a kill after the previous frame's checkpoint
        return real_step(self, frame, *next_frame)

    monkeypatch.setattr(Pipeline, "step", dying_step)


def tiny_run_args(scenario: str, frames: int, cache: Path, runs: Path, *extra: str) -> list[str]:
    """``proxbench run`` arguments for a small, quick render: 320x240 at 2 spp, no progress bar."""
    return [
        "run", scenario, "--frames", str(frames), "--resolution", "320x240", "--spp", "2",
        "--cache", str(cache), "--runs", str(runs), "--no-progress", *extra,
    ]  # fmt: skip
