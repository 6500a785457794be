"""Sparse stereo accuracy on rendered frames: per variant and range band, the points per pair and
how far they lie from the model's surface at the truth pose (% of range), over the untuned views
(``scenarios/suites/medium_views.yaml``) or any suite.

A point "within 1 %" lies within 1 % of the range of the model's surface at the true pose (the
pose requirement's own scale, issue 9); ``p50`` is the median distance. Only the stereo runs (in
frame order, so that its threshold control and disparity window behave as in the pipeline); the
truth is read here, in the benchmark, never by the stereo.

    .venv/bin/python benchmarks/stereo_accuracy.py [--suite medium_views] [--every 4]
        [--variant default --variant my.yaml ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.acquisition_frames import _scene
from harness import render_job
from harness.core import se3
from harness.results_cli import load_suite
from metrics.pose import MEDIUM_BANDS_M, assign_band, band_label

WITHIN_PCT = 1.0


def point_distances_pct(grid, points_cam_m: np.ndarray, T_cam_target: np.ndarray, range_m: float) -> np.ndarray:
    """Distance (N,) of each camera-frame point (N, 3) to the model's surface at the pose, in % of
    ``range_m`` (exact closest points on the model's triangles, ``ClosestPointGrid.exact``)."""
    p_t = se3.transform_points(se3.invert(T_cam_target), points_cam_m)
    q = grid.exact(p_t)[0]
    return 100.0 * np.linalg.norm(q - p_t, axis=1) / range_m


def scene_rows(entry: dict, variant: str, cache: Path, every: int) -> list[dict]:
    """One row per judged frame in a medium band: its band, points, fraction within 1 %, median distance."""
    _, seq, medium = _scene(entry, variant, cache)
    rows = []
    for i in range(len(seq)):
        cloud = medium.stereo.compute(seq.frame(i))  # every frame, for the threshold control's sake
        truth = seq.truth(i)
        band = assign_band([truth.range_m], MEDIUM_BANDS_M)[0]
        if i % every or not band:
            continue
        if not cloud.ok:
            rows.append({"band": band, "n": 0, "within": np.nan, "p50": np.nan})
            continue
        d = point_distances_pct(medium.tracker.grid, cloud.points_cam_m, truth.T_left_target, truth.range_m)
        rows.append({"band": band, "n": len(d), "within": float(np.mean(d <= WITHIN_PCT)), "p50": float(np.median(d))})
    return rows


def band_cells(rows: list[dict]) -> list[str]:
    """Per medium band: 'points / within 1 % / median %' (medians over the band's frames)."""
    out = []
    for hi, lo in MEDIUM_BANDS_M:
        b = [r for r in rows if r["band"] == band_label(lo, hi)]
        if not b:
            out.append("-")
            continue
        seen = [r for r in b if r["n"]]
        w = np.median([r["within"] for r in seen]) if seen else np.nan
        p = np.median([r["p50"] for r in seen]) if seen else np.nan
        out.append(f"{np.median([r['n'] for r in b]):4.0f} / {w:4.2f} / {p:5.3f}")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="medium_views")
    ap.add_argument("--variant", action="append", default=None, help="variant name or file (repeatable)")
    ap.add_argument("--every", type=int, default=4, help="judge every k-th frame")
    ap.add_argument("--only", default=None, help="comma-separated entry names")
    ap.add_argument("--cache", type=Path, default=None)
    args = ap.parse_args()
    cache = args.cache or render_job.default_cache_root()
    entries = load_suite(args.suite)["entries"]
    if args.only:
        entries = {k: v for k, v in entries.items() if k in args.only.split(",")}
    bands = [band_label(lo, hi) for hi, lo in MEDIUM_BANDS_M]
    print(f"# points per pair / fraction within {WITHIN_PCT:g} % of range of the model at the truth / median %")
    print(f"{'scene':<28} {'variant':<12} " + " ".join(f"{b:>20}" for b in bands))
    summary: dict[str, list[float]] = {}
    for key, entry in entries.items():
        for v in args.variant or ["default"]:
            rows = scene_rows(entry, v, cache, args.every)
            summary.setdefault(v, []).extend(r["within"] for r in rows if r["n"])
            print(f"{key:<28} {Path(v).stem:<12} " + " ".join(f"{c:>20}" for c in band_cells(rows)), flush=True)
    for v, w in summary.items():
        med, p10 = np.median(w), np.percentile(w, 10)
        print(f"all {Path(v).stem:<12} frames {len(w)}  within {WITHIN_PCT:g} %: median {med:.2f}, p10 {p10:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
