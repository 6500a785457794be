"""A pipeline variant replayed on the sequences of finished runs, against those runs' estimates.

For each run folder (``config.yaml`` names its scenario and sequence), the variant runs on the same
images; both sets of estimates are compared with the truth: runs with a flipped frame (rotation
error > 90 deg), flipped frames, availability (frames with a pose) and the median rotation and
translation errors. Runs where the two differ (flips, or availability by more than 0.1) are listed.
A way to measure what a change buys on many runs without rendering anything (``--jobs`` processes).

    .venv/bin/python benchmarks/replay_variant.py VARIANT RUN_DIR... [--jobs 2] [--cache DIR]
"""

from __future__ import annotations

import argparse
import sys
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness.core import se3

ARGS: argparse.Namespace | None = None


def summary(T_est: list, ok: list[bool], T_true: np.ndarray) -> tuple[int, float, float, float]:
    """(flipped frames, availability, median rotation error deg, median translation error m)."""
    r, t = [], []
    for T, o, Tt in zip(T_est, ok, T_true, strict=True):
        if o:
            r.append(se3.rotation_angle_deg(T[:3, :3].T @ Tt[:3, :3]))
            t.append(float(np.linalg.norm(T[:3, 3] - Tt[:3, 3])))
    med = (float(np.median(r)), float(np.median(t))) if r else (np.nan, np.nan)
    return int(np.sum(np.array(r) > 90)), float(np.mean(ok)), *med


def replay(run: str):
    import pandas as pd
    import yaml

    from harness import render_job
    from harness.experiment import build_pipeline, load_variant_and_faults
    from harness.runner import estimate_poses
    from renderers.sequence_io import SequenceReader

    cfg = yaml.safe_load((Path(run) / "config.yaml").read_text())
    seq = SequenceReader(cfg["sequence"])
    over = {"rig": {"width_px": seq.rig.left.width_px, "height_px": seq.rig.left.height_px}}
    sc = render_job.prepare(cfg["scenario"], over)
    truth = seq.poses()
    old = pd.read_parquet(Path(run) / "estimates.parquet")
    before = summary(list(estimate_poses(old)), list(old["status"] == "ok"), truth)
    variant, _ = load_variant_and_faults(ARGS.variant)
    pipeline = build_pipeline(variant, sc.model, seq.rig, ARGS.cache)
    T_new, ok_new = [], []
    for i in range(len(seq)):
        e = pipeline.step(seq.frame(i))
        ok_new.append(e.status.value == "ok")
        T_new.append(e.T_cam_target if e.T_cam_target is not None else np.eye(4))
    return run, before, summary(T_new, ok_new, truth)


def init(args) -> None:
    global ARGS
    ARGS = args


def line(label: str, rows: np.ndarray) -> str:
    return (
        f"{label:<9} runs with a flipped frame {int((rows[:, 0] > 0).sum()):3d}, "
        f"flipped frames {int(rows[:, 0].sum()):4d}, "
        f"mean availability {rows[:, 1].mean():.3f}, median rotation {np.nanmedian(rows[:, 2]):.2f} deg, "
        f"translation {1e3 * np.nanmedian(rows[:, 3]):.1f} mm"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("variant", help="variant name or YAML path")
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=Path("cache"), help="the model cache's root")
    args = ap.parse_args()
    runs = [str(r) for r in args.runs if (r / "config.yaml").is_file()]
    with Pool(args.jobs, initializer=init, initargs=(args,)) as pool:
        res = pool.map(replay, runs, chunksize=1)
    before, after = np.array([r[1] for r in res]), np.array([r[2] for r in res])
    print(f"# {len(res)} runs replayed with {args.variant}")
    print(line("the runs", before))
    print(line("variant", after))
    for run, b, a in res:
        if b[0] != a[0] or abs(b[1] - a[1]) > 0.1:
            print(f"  {run}: flipped {b[0]} -> {a[0]}, availability {b[1]:.3f} -> {a[1]:.3f}")


if __name__ == "__main__":
    main()
