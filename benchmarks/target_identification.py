"""Visual-target dots on rendered frames: identification by full-image search, and the tracker.

Over every cached sequence of ``short_capture`` and ``full_approach`` under ``--cache`` (for
example the gate's renders: ``proxbench gate --seed-set K --cache DIR``), on the frames within
2.5 m whose 8 dots all project inside the left image:

- **identification**: ``DotTracker``'s full-image search with no prior; a frame is *right* when
  every dot it names lies within 2 px of that dot's true projection, *wrong* when one does not,
  *none* under 4 dots;
- **tracking**: the tracker stepped through each sequence (windows from its own prediction, the
  right camera on); a pose is *wrong* beyond 10 deg or 10 % of the range.

Printed: the counts, and the per-frame step time (median, p95).

    .venv/bin/python benchmarks/target_identification.py --cache DIR [--sequences 60]
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from algorithms.targets import DotTracker, DotTrackerConfig, _LogImage
from harness import render_job
from harness.core import se3
from renderers.sequence_io import SequenceReader

SCENES = ("short_capture", "full_approach")


def sequences(cache: Path, n: int) -> list[tuple[str, Path]]:
    out = []
    for m in sorted((cache / "sequences").glob("*/manifest.json")):
        name = json.loads(m.read_text())["spec"]["name"]
        if name in SCENES:
            out.append((name, m.parent))
    return out[:n]


def tracker(name: str, seq: SequenceReader, cache: dict) -> DotTracker:
    key = (name, seq.rig.left.width_px)
    if key not in cache:
        over = {"rig": {"width_px": seq.rig.left.width_px, "height_px": seq.rig.left.height_px}}
        cache[key] = render_job.prepare(name, over).model
    return DotTracker(DotTrackerConfig(), cache[key], seq.rig.left, rig=seq.rig)


def in_view(tr: DotTracker, T: np.ndarray) -> bool:
    uv, _ = tr.project_dots(T)
    w, h = tr.intr.width_px, tr.intr.height_px
    return bool(np.all((uv[:, 0] > 5) & (uv[:, 0] < w - 5) & (uv[:, 1] > 5) & (uv[:, 1] < h - 5)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", type=Path, required=True)
    ap.add_argument("--sequences", type=int, default=60)
    args = ap.parse_args()
    ident, track, times, models = collections.Counter(), collections.Counter(), [], {}
    seqs = sequences(args.cache, args.sequences)
    for name, root in seqs:
        seq = SequenceReader(root)
        tr = tracker(name, seq, models)
        Ts = seq.poses()
        for i in range(len(seq)):
            T = Ts[i]
            rng = float(np.linalg.norm(T[:3, 3]))
            if rng > 2.5 or not in_view(tr, T):
                continue
            f = seq.frame(i)
            ids, uv, _ = tr._detect_full(_LogImage(f.left, f.bit_depth, tr.cfg.log_knee_dn))
            truth, _ = tr.project_dots(T)
            if len(ids) < 4:
                ident["none"] += 1
            else:
                ident["right" if np.linalg.norm(uv - truth[ids], axis=1).max() < 2.0 else "wrong"] += 1
            t0 = time.perf_counter()
            r = tr.step(f.left, f.bit_depth, f.t_s, f.right)
            times.append(time.perf_counter() - t0)
            if not r.ok:
                track["none"] += 1
                continue
            dt = np.linalg.norm(r.T_cam_target[:3, 3] - T[:3, 3])
            dr = se3.rotation_angle_deg(r.T_cam_target[:3, :3].T @ T[:3, :3])
            track["wrong" if dr > 10 or dt > 0.1 * rng else "right"] += 1
    print(f"# {len(seqs)} sequences under {args.cache}, frames within 2.5 m with every dot in view")
    print("identification (full-image search): " + ", ".join(f"{k} {ident[k]}" for k in ("right", "wrong", "none")))
    print("tracker poses:                      " + ", ".join(f"{k} {track[k]}" for k in ("right", "wrong", "none")))
    if times:
        print(f"tracker step: median {1e3 * np.median(times):.1f} ms, p95 {1e3 * np.percentile(times, 95):.1f} ms")


if __name__ == "__main__":
    main()
