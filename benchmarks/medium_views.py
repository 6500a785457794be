"""Medium range on the library's untuned views (``scenarios/suites/medium_views.yaml``): per scene the
availability after the first acquisition, flipped frames, acquisition attempts and their time, and
per medium band the median rotation error, median translation error in % of range and the
requirement fraction (1 % of range and 3 deg, missing poses counted).

    .venv/bin/python benchmarks/medium_views.py [--suite medium_views] [--variant default] [--runs runs/views]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness import render_job
from harness.results_cli import load_suite, run_suite
from metrics.pose import MEDIUM_BANDS_M, band_label


def summarise(root: Path) -> dict:
    f = pd.read_parquet(root / "frames_scored.parquet")
    m = json.loads((root / "scorecard.json").read_text())["measurements"]
    t = pd.read_parquet(root / "timings.parquet")
    ok = f["status"].to_numpy() == "ok"
    first = int(np.argmax(ok)) if ok.any() else len(ok)
    acq = t[t["stage"].str.startswith("medium.acquisition.")].groupby("frame")["ms"].sum()
    row = {
        "avail_after_first": float(ok[first:].mean()) if first < len(ok) else float("nan"),
        "first_pose_m": float(f["range_m"].iloc[first]) if first < len(ok) else float("nan"),
        "flipped": m["flipped_frames"]["value"],
        "acq_attempts": len(acq),
        "acq_median_s": float(acq.median() / 1e3) if len(acq) else float("nan"),
    }
    for hi, lo in MEDIUM_BANDS_M:
        b = band_label(lo, hi)
        get = lambda k, b=b: m.get(f"{k}[{b}]", {}).get("value")  # noqa: E731
        row[b] = (get("r_err_deg.p50"), get("t_err_pct.p50"), get("requirement.fraction"))
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="medium_views")
    ap.add_argument("--variant", default=None, help="run every entry with this variant instead")
    ap.add_argument("--runs", type=Path, default=Path("runs/views"))
    ap.add_argument("--cache", type=Path, default=None)
    args = ap.parse_args()
    suite = load_suite(args.suite)
    if args.variant:
        for e in suite["entries"].values():
            e["variant"] = args.variant
    roots = run_suite(suite, args.runs, args.cache or render_job.default_cache_root())
    fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
    bands = [band_label(lo, hi) for hi, lo in MEDIUM_BANDS_M]
    print(
        f"\n{'scene':<28} {'avail':>5} {'1st m':>5} {'flip':>4} {'acq n':>5} {'acq s':>5}  "
        + "  ".join(f"{b + ' rot/t%/req':>22}" for b in bands)
    )
    for key, paths in roots.items():
        r = summarise(paths[0])
        cells = "  ".join(f"{' / '.join(fmt(v) for v in r[b]):>22}" for b in bands)
        print(
            f"{key:<28} {r['avail_after_first']:>5.2f} {r['first_pose_m']:>5.1f} {r['flipped']:>4.0f} "
            f"{r['acq_attempts']:>5d} {r['acq_median_s']:>5.2f}  {cells}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
