"""The production render path against the renderer alone: wall time per frame, CPU per stage, memory.

Per resolution (640x480 and 1024x768, 4 spp, ``medium_approach``), best of ``--repeats`` passes,
the three measurements interleaved pass by pass (step, serial, threaded, step, ...):

- **renderer step**: parameter updates and both eyes' ``mi.render``, nothing else (the floor);
- **serial path**: ``render_sequence`` with the sensor and PNG writes inline (``writer_depth=0``),
  whose manifest gives the CPU seconds of each stage (render = process CPU in the render calls,
  Dr.Jit's threads included; radiance write, sensor and encode+write = the thread that ran them);
- **threaded path**: the same with the sensor / PNG worker thread (the default), end-to-end wall
  time per frame as the median interval between frames handed to the worker.

The passes' ratio of best times swings with this machine's pace, which drifts by tens of percent
from one second to the next (the three passes of one run gave 1.09, 1.52 and 0.92). So the same
ratio is also taken frame by frame (**paired**): adjacent frames of one render alternate between the
renderer step alone (the worker idle) and the step with the worker writing the previous frame
beside it, timed up to the moment that frame's writes are done (a worker slower than the renderer
counts in full), over ``2 x --frames`` frames; the figure is the median of the pairs' ratios, per
pass.

Then the memory of a 300-frame 640x480 render through the threaded path: RSS at frames 50 and 300.
Goals (issue 15): work outside the render <= 20 % of its CPU at 1024x768/4 spp; threaded wall time
per frame <= 1.2x the renderer step at both resolutions; RSS at frame 300 within 10 % of frame 50.

    .venv/bin/python benchmarks/render_pipeline.py [--frames 12] [--repeats 3] [--memory-frames 300]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.machine import cpu_ticks, steal_fraction
from benchmarks.render import rss_mb
from harness import render_job
from renderers import sensor as sm

SKIP = 2  # frames left out of per-frame medians (scene load, first kernels)


def scenario(w: int, h: int, spp: int, frames: int, seed: int = 0):
    over = {"frames": frames, "rig": {"width_px": w, "height_px": h}, "render": {"spp": spp}, "seed": seed}
    return render_job.prepare("medium_approach", over)


def renderer_step_ms(sc) -> float:
    """Median wall ms of one frame's parameter update and both eyes' renders."""
    from renderers.mitsuba.renderer import MitsubaStereoRenderer

    r = MitsubaStereoRenderer(sc)
    times = []
    for i in range(sc.n_frames):
        t0 = time.perf_counter()
        r.set_frame(i)
        for k, eye in enumerate(("left", "right")):
            r.render(eye, sm.render_seed(sc.spec.seed, i, k))
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times[SKIP:]))


def production(sc, depth: int, on_frame=None) -> tuple[float, dict]:
    """(median wall ms between frames, manifest) of a fresh render through ``render_sequence``."""
    from renderers.mitsuba.renderer import RENDERER_VERSION, MitsubaStereoRenderer
    from renderers.sequence import RenderHooks, render_sequence

    cache = Path(tempfile.mkdtemp(prefix="proxbench-bench-"))
    stamps = []

    def hook(i: int) -> None:
        stamps.append(time.perf_counter())
        if on_frame is not None:
            on_frame(i)

    try:
        path, _ = render_sequence(
            sc,
            cache,
            lambda: MitsubaStereoRenderer(sc),
            RENDERER_VERSION,
            "llvm_ad_rgb",
            progress=False,
            writer_depth=depth,
            hooks=RenderHooks(on_frame=hook),
        )
        stamps.append(time.perf_counter())  # the last frame's writes are done once render_sequence returns
        manifest = json.loads((path / "manifest.json").read_text())
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    return 1e3 * float(np.median(np.diff(stamps[SKIP:]))), manifest


def paired_ratios(sc) -> list[float]:
    """Per pair of adjacent frames: (the step with the worker writing the frame before it, until
    those writes are done) / (the step with the worker idle); the first ``SKIP`` pairs left out."""
    from renderers.frame_writer import FrameWriter
    from renderers.mitsuba.renderer import MitsubaStereoRenderer

    work = Path(tempfile.mkdtemp(prefix="proxbench-bench-"))
    for sub in ("left", "right", "radiance/left", "radiance/right"):
        (work / sub).mkdir(parents=True)
    r, spec, seeds = MitsubaStereoRenderer(sc), sc.spec, {}

    def row_of(i: int) -> dict:
        return {"frame": i, "t_s": float(sc.t_s[i])} | {f"render_seed_{e}": seeds[i, e] for e in ("left", "right")}

    def written(w: FrameWriter, n: int) -> None:
        while len(w.rows) < n:
            time.sleep(1e-4)

    alone, beside = [], []
    try:
        with FrameWriter(work, spec.sensor, spec.seed, row_of, depth=2) as w:
            for i in range(sc.n_frames - sc.n_frames % 2):
                if i % 2 == 0:
                    written(w, i)  # the worker idle: this frame is the renderer step alone
                t0 = time.perf_counter()
                r.set_frame(i)
                rad = {}
                for k, eye in enumerate(("left", "right")):
                    seeds[i, eye] = sm.render_seed(spec.seed, i, k)
                    rad[eye] = r.render(eye, seeds[i, eye])
                if i % 2 == 1:
                    written(w, i)  # frame i - 1's writes, which ran beside this render, are done
                (alone if i % 2 == 0 else beside).append(time.perf_counter() - t0)
                w.submit(i, rad, {e: work / "radiance" / e / f"{i:06d}.npy" for e in rad})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return [b / a for a, b in zip(alone, beside, strict=True)][SKIP:]


def per_frame_cpu_ms(manifest: dict, n: int) -> dict[str, float]:
    return {k: 1e3 * v / n for k, v in manifest["stage_cpu_s"].items()}


def bench(w: int, h: int, spp: int, frames: int, repeats: int) -> dict:
    sc, sc_pairs = scenario(w, h, spp, frames), scenario(w, h, spp, 2 * frames)
    steps, serial, threaded, steal, paired = [], [], [], [], []
    for _ in range(repeats):  # interleaved, so a drift of the machine's pace hits all three alike
        s0 = cpu_ticks()
        steps.append(renderer_step_ms(sc))
        serial.append(production(sc, 0))
        threaded.append(production(sc, 2))
        paired.append(float(np.median(paired_ratios(sc_pairs))))
        steal.append(steal_fraction(s0, cpu_ticks()))
    cpu = min((per_frame_cpu_ms(m, frames) for _, m in serial), key=lambda c: sum(c.values()))
    return {
        "res": f"{w}x{h}",
        "spp": spp,
        "step_ms": min(steps),
        "serial_ms": min(t for t, _ in serial),
        "threaded_ms": min(t for t, _ in threaded),
        "pass_ratios": [t / s for (t, _), s in zip(threaded, steps, strict=True)],
        "steal": steal,
        "paired": paired,
        "cpu": cpu,
    }


def memory(frames: int) -> tuple[float, float]:
    at = {}

    def sample(i: int) -> None:
        if i + 1 in (50, frames):
            at[i + 1] = rss_mb()

    production(scenario(640, 480, 4, frames), 2, sample)
    return at[50], at[frames]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--memory-frames", type=int, default=300, help="0: no memory run")
    args = ap.parse_args()
    print(f"# medium_approach, {args.frames} frames per pass, best of {args.repeats}; ms per stereo pair")
    print(
        f"{'res':>9} {'spp':>3} {'step':>6} {'serial':>7} {'threaded':>8} {'thr/step':>8} | CPU ms/frame: "
        "render radiance sensor encode+write | outside/render"
    )
    for w, h in ((640, 480), (1024, 768)):
        b = bench(w, h, 4, args.frames, args.repeats)
        c = b["cpu"]
        outside = c["radiance_write"] + c["sensor"] + c["encode_write"]
        print(
            f"{b['res']:>9} {b['spp']:>3} {b['step_ms']:6.0f} {b['serial_ms']:7.0f} {b['threaded_ms']:8.0f} "
            f"{b['threaded_ms'] / b['step_ms']:8.2f} | {c['render']:6.0f} {c['radiance_write']:9.1f} "
            f"{c['sensor']:6.1f} {c['encode_write']:12.1f} | {100 * outside / c['render']:5.1f} %"
        )
        passes = " ".join(f"{r:.2f} ({100 * st:.0f} %)" for r, st in zip(b["pass_ratios"], b["steal"], strict=True))
        print(f"{'':>9} threaded/step of each interleaved pass (CPU stolen by the host): {passes}")
        pairs = " ".join(f"{r:.3f}" for r in b["paired"])
        med = np.median(b["paired"])
        print(f"{'':>9} paired, frame by frame (median of the pairs' ratios per pass): {pairs}; median {med:.3f}")
    if args.memory_frames:
        m50, m_end = memory(args.memory_frames)
        print(
            f"memory (640x480, 4 spp, threaded): RSS {m50:.0f} MB at frame 50, {m_end:.0f} MB at frame "
            f"{args.memory_frames} ({100 * (m_end / m50 - 1):+.1f} %)"
        )


if __name__ == "__main__":
    main()
