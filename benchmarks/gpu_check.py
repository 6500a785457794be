"""The CUDA backend against the LLVM one, in one command, on a machine with an NVIDIA GPU.

1. Speed: ms per stereo pair (steady state, median over frames after the first two) at 1024x768,
   16 and 64 spp, ``cuda_ad_rgb`` and ``llvm_ad_rgb`` in the same run.
2. Agreement: one short-range sequence (``short_capture``, 1024x768, 64 spp) rendered by both;
   the truth tables must be identical (they come from the scenario, never the renderer) and the
   visual-target dots found in both images must agree: centroid differences (px) per dot, the
   largest printed, goal <= 0.05 px. Exits 1 when they do not, 2 when no CUDA device is usable.

    .venv/bin/python benchmarks/gpu_check.py [--frames 8] [--cache DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness import render_job
from renderers import sensor as sm
from renderers.sequence_io import SequenceReader

BACKENDS = ("cuda_ad_rgb", "llvm_ad_rgb")


def cuda_problem() -> str:
    """'' when Mitsuba's CUDA variant loads and renders; otherwise why not."""
    try:
        import mitsuba as mi

        if "cuda_ad_rgb" not in mi.variants():
            return "this Mitsuba build has no cuda_ad_rgb variant"
        mi.set_variant("cuda_ad_rgb")
        mi.render(mi.load_dict(mi.cornell_box()), spp=1)
        return ""
    except Exception as e:  # no driver, no device, no libcuda: say which
        return f"{type(e).__name__}: {e}"


def ms_per_pair(backend: str, spp: int, frames: int) -> float:
    from renderers.mitsuba.renderer import MitsubaStereoRenderer

    sc = render_job.prepare(
        "medium_approach", {"frames": frames, "rig": {"width_px": 1024, "height_px": 768}, "render": {"spp": spp}}
    )
    r = MitsubaStereoRenderer(sc, backend)
    times = []
    for i in range(frames):
        t0 = time.perf_counter()
        r.set_frame(i)
        for k, eye in enumerate(("left", "right")):
            r.render(eye, sm.render_seed(sc.spec.seed, i, k))
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times[2:]))


def dot_centroids(seq: SequenceReader, model, i: int) -> dict[int, np.ndarray]:
    """Dot id -> sub-pixel centroid (u, v) in the left image of frame i (full-image search)."""
    from algorithms.targets import DotTracker, DotTrackerConfig, _LogImage, _refine

    tr = DotTracker(DotTrackerConfig(), model, seq.rig.left)
    f = seq.frame(i)
    ids, uv, _ = tr._detect_full(_LogImage(f.left, f.bit_depth, tr.cfg.log_knee_dn))
    if len(ids) == 0:
        return {}
    _, r_px = tr.project_dots(seq.poses()[i])
    uv = _refine(f.left, uv, r_px[ids])
    return {int(k): p for k, p in zip(ids, uv, strict=True)}


def agreement(frames: int, cache: Path) -> tuple[bool, float, int]:
    over = {"frames": frames, "rig": {"width_px": 1024, "height_px": 768}, "render": {"spp": 64}}
    sc = render_job.prepare("short_capture", over)
    seqs = {b: SequenceReader(render_job.render(sc, cache / b, variant=b, progress=False).path) for b in BACKENDS}
    same_truth = seqs[BACKENDS[0]].truth_df.equals(seqs[BACKENDS[1]].truth_df)
    worst, n = 0.0, 0
    for i in range(frames):
        a, b = (dot_centroids(seqs[k], sc.model, i) for k in BACKENDS)
        for k in set(a) & set(b):
            worst = max(worst, float(np.linalg.norm(a[k] - b[k])))
            n += 1
    return same_truth, worst, n


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "proxbench-gpu-check")
    args = ap.parse_args()
    why = cuda_problem()
    if why:
        print(f"cuda_ad_rgb is not usable here ({why}); run this on a machine with an NVIDIA GPU and driver")
        return 2
    print(f"# ms per stereo pair at 1024x768, median over {args.frames - 2} frames")
    for spp in (16, 64):
        t = {b: ms_per_pair(b, spp, args.frames) for b in BACKENDS}
        cuda, llvm = t["cuda_ad_rgb"], t["llvm_ad_rgb"]
        print(f"{spp:>3} spp: cuda {cuda:.1f} ms, llvm {llvm:.1f} ms ({llvm / cuda:.1f}x)")
    same_truth, worst, n = agreement(args.frames, args.cache)
    ok = same_truth and n > 0 and worst <= 0.05
    print(
        f"truth tables identical: {same_truth}; {n} dot centroids compared, "
        f"largest difference {worst:.4f} px (goal <= 0.05)"
    )
    print("agreement: " + ("pass" if ok else "FAIL"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
