"""Pose acquisition: success rate (within 1 % of range and 3 deg) and time at 4000 points, full and single
views of the radarsat mockup (5 mm noise, 5 % outliers), for pca_voxel and (when Open3D is
installed) the FPFH + RANSAC alternative. Targets: median <= 1 s at 4000 points, and
inside the pipeline <= 0.4 s at 2000 points (issue 9). ``--variant`` takes pca_voxel's settings
from a variant file (the pipeline's own: ``default``), so the stages timed are the ones the
pipeline runs per attempt, without the image terms, which need an image (``verify`` and
``half_turns`` in a run's timings: 200 of the 652 ms of `make demo`'s attempt). Inside the
pipeline the same stages took about twice this benchmark's figure (issue 9's note).

    .venv/bin/python benchmarks/acquisition.py [--poses 100] [--points 2000] [--variant default]
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from algorithms.base import ACQUISITION
from algorithms.components import build
from harness.core.camera import CameraIntrinsics
from renderers.assets import build_target_model
from scenarios.clouds import random_pose, sample_cloud
from tests.test_acquisition import success


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=100)
    ap.add_argument("--points", type=int, default=4000)
    ap.add_argument("--variant", default=None, help="take pca_voxel's config from this variant")
    args = ap.parse_args()
    over = {}
    if args.variant:
        from algorithms.config import load_variant

        v = load_variant(args.variant)
        over = dict(v.acquisition.config) if v.acquisition.name == "pca_voxel" else {}
        print(f"# pca_voxel settings of variant {v.name}: {over}")
    model = build_target_model("radarsat")
    names = ["pca_voxel"] + (["fpfh_ransac"] if importlib.util.find_spec("open3d") else [])
    print(f"# {args.poses} random poses at ~12 m per view, {args.points} points, 5 mm noise, 5 % outliers")
    print(f"{'method':<12} {'view':<7} {'success':>8} {'median s':>9} {'p95 s':>7}  status counts")
    for name in names:
        intr = CameraIntrinsics.from_hfov(1024, 768, 40.0)  # verification's, unused without an image
        acq = build(ACQUISITION, name, over if name == "pca_voxel" else None, model=model, intrinsics=intr)
        for view in ("full", "single"):
            rng = np.random.default_rng(99)
            ok, dt, statuses = [], [], {}
            for _ in range(args.poses):
                T = random_pose(rng, 12.0)
                p = sample_cloud(model, T, args.points, rng, view=view)
                t0 = time.perf_counter()
                r = acq.acquire(p)
                dt.append(time.perf_counter() - t0)
                ok.append(r.ok and success(r.T_cam_target, T))
                statuses[r.status.value] = statuses.get(r.status.value, 0) + 1
            rate, med, p95 = 100 * np.mean(ok), np.median(dt), np.percentile(dt, 95)
            print(f"{name:<12} {view:<7} {rate:>7.1f}% {med:>9.3f} {p95:>7.3f}  {statuses}")


if __name__ == "__main__":
    main()
