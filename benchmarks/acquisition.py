"""Pose acquisition: success rate (< 10 cm and < 5 deg) and time at 4000 points, full and single
views of the radarsat mockup (5 mm noise, 5 % outliers), for pca_voxel and (when Open3D is
installed) the FPFH + RANSAC alternative. Target: median <= 1 s at 4000 points.

    .venv/bin/python benchmarks/acquisition.py [--poses 100]
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from algorithms.base import ACQUISITION, build
from renderers.assets import build_target_model
from scenarios.clouds import random_pose, sample_cloud
from tests.test_acquisition import success


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=100)
    ap.add_argument("--points", type=int, default=4000)
    args = ap.parse_args()
    model = build_target_model("radarsat")
    names = ["pca_voxel"] + (["fpfh_ransac"] if importlib.util.find_spec("open3d") else [])
    print(f"# {args.poses} random poses at ~12 m per view, {args.points} points, 5 mm noise, 5 % outliers")
    print(f"{'method':<12} {'view':<7} {'success':>8} {'median s':>9} {'p95 s':>7}  status counts")
    for name in names:
        acq = build(ACQUISITION, name, model=model)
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
