"""Render speed and memory on this machine.

Prints, per resolution and spp: the first frame (scene load excluded, compilation included), the
steady-state renderer step (parameter updates + both eyes), the bare ``mi.render`` calls for the
same two images, their ratio (target <= 1.15), the full per-frame cost with the sensor model and
the writes, kernel compilations after the first frame, and resident memory at frames 50 and 300.

    .venv/bin/python benchmarks/render.py [--quick] [--backend cuda_ad_rgb]
    .venv/bin/python benchmarks/render.py --effects   # what each flight-camera effect adds a frame
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness import render_job
from renderers import sensor as sm
from renderers.mitsuba.renderer import MitsubaStereoRenderer
from renderers.sequence import save_radiance
from renderers.sequence_io import write_png16


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def compilations(dr) -> int:
    """JIT kernels compiled (not found in the in-memory kernel cache) since the last call."""
    return sum(1 for k in dr.kernel_history() if "hash" in k and not k["cache_hit"])


def bench(width: int, height: int, spp: int, frames: int, scenario: str, backend: str = "llvm_ad_rgb") -> dict:
    sc = render_job.prepare(
        scenario, {"frames": 300, "rig": {"width_px": width, "height_px": height}, "render": {"spp": spp}}
    )
    r = MitsubaStereoRenderer(sc, backend)
    mi, dr = r.mi, r.dr
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    t0 = time.perf_counter()
    r.set_frame(0)
    for k, eye in enumerate(("left", "right")):
        r.render(eye, sm.render_seed(0, 0, k))
    first = time.perf_counter() - t0
    dr.kernel_history()  # clear
    step, bare, full = [], [], []
    out = Path(tempfile.mkdtemp())
    for i in range(1, frames + 1):
        t0 = time.perf_counter()
        r.set_frame(i)
        rad = [r.render(eye, sm.render_seed(0, i, k)) for k, eye in enumerate(("left", "right"))]
        step.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        exp = sm.auto_exposure_ms(rad[0], sc.spec.sensor)
        for k, eye in enumerate(("left", "right")):
            save_radiance(out / f"{eye}{i}.npy", rad[k])
            write_png16(out / f"{eye}{i}.png", sm.expose(rad[k], exp, sc.spec.sensor, sm.sensor_rng(0, i, k)), 12)
        full.append(step[-1] + time.perf_counter() - t0)
        t0 = time.perf_counter()  # bare: the same two images, nothing else
        for k in range(2):
            img = mi.render(
                r.scene, sensor=r._sensor_index[("left", "right")[k]], spp=spp, seed=sm.render_seed(0, i, k)
            )
            np.asarray(img)
        bare.append(time.perf_counter() - t0)
    comp = compilations(dr)
    med = lambda x: 1000 * float(np.median(x))  # noqa: E731
    return {
        "res": f"{width}x{height}",
        "spp": spp,
        "first_ms": 1000 * first,
        "step_ms": med(step),
        "bare_ms": med(bare),
        "ratio": med(step) / med(bare),
        "full_ms": med(full),
        "compiles": comp,
    }


def memory(frames: int = 300) -> tuple[float, float, int]:
    sc = render_job.prepare(
        "medium_approach", {"frames": frames, "rig": {"width_px": 640, "height_px": 480}, "render": {"spp": 4}}
    )
    r = MitsubaStereoRenderer(sc)
    dr = r.dr
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    at, compiled = {}, 0
    for i in range(frames):
        r.set_frame(i)
        for k, eye in enumerate(("left", "right")):
            rad = r.render(eye, sm.render_seed(0, i, k))
            sm.expose(rad, 1.0, sc.spec.sensor, sm.sensor_rng(0, i, k))
        n = compilations(dr)  # also empties the history, which would otherwise grow
        compiled += n if i > 0 else 0
        if i + 1 in (50, frames):
            at[i + 1] = rss_mb()
    return at[50], at[frames], compiled


SENSOR_EFFECTS = {
    "PRNU 1 %": {"prnu_pct": 1.0},
    "DSNU 2 e-": {"dsnu_e": 2.0},
    "dark current + hot pixels": {"dark_current_e_per_s": 20.0, "hot_pixel_fraction": 1e-4},
    "PSF sigma 1 px": {"psf_sigma_px": 1.0},
    "stray-light halo": {"stray_light_fraction": 0.002},
    "smear 0.2 ms": {"smear_transfer_ms": 0.2},
    "blooming": {"blooming": True},
    "histogram metering, lag 1": {"auto_metering": "histogram", "auto_region": "centre", "auto_lag_frames": 1},
}


def _step_ms(scenario: str, overrides: dict, frames: int) -> tuple[float, list[np.ndarray]]:
    sc = render_job.prepare(scenario, overrides)
    r = MitsubaStereoRenderer(sc)
    r.set_frame(0)
    r.render("left", 1)
    times, rads = [], []
    for i in range(1, frames + 1):
        t0 = time.perf_counter()
        r.set_frame(i)
        rads.append([r.render(eye, sm.render_seed(0, i, k)) for k, eye in enumerate(("left", "right"))])
        times.append(time.perf_counter() - t0)
    return 1000 * float(np.median(times)), rads


def _sensor_ms(rads: list, sensor: dict) -> float:
    from scenarios.spec import SensorSpec

    spec = SensorSpec(**sensor)
    meter = sm.ExposureMeter(spec)
    best = []
    for _ in range(5):
        t0 = time.perf_counter()
        for i, pair in enumerate(rads):
            exp = meter.exposure_for(i, pair[0])
            dn = [sm.expose(pair[k], exp, spec, sm.sensor_rng(0, i, k), eye=k) for k in range(2)]
            meter.observe(i, exp, dn[0])
        best.append((time.perf_counter() - t0) / len(rads))
    return 1000 * min(best)


def effects(width: int, height: int, spp: int, frames: int) -> None:
    """ms a stereo pair each effect adds: the renderer's (backdrop) on ``earth_rbar_above``, the
    sensor's on its radiance, each against the same work with every effect off."""
    res = {"frames": 300, "rig": {"width_px": width, "height_px": height}, "render": {"spp": spp}}
    off = {**res, "lighting": {"earth_view": None, "sun_disc": False}, "sensor": {}}
    base, rads = _step_ms("earth_rbar_above", off, frames)
    print(f"effects at {width}x{height}, {spp} spp, earth_rbar_above; ms per stereo pair, medians over {frames} frames")
    print(f"{'effect':>28} {'ms':>8} {'added ms':>9} {'x':>6}")
    print(f"{'renderer step, all off':>28} {base:8.0f} {0:9.0f} {1:6.2f}")
    for name, lighting in (("Earth in view", {}), ("Earth + solar disc", {"sun_disc": True})):
        over = {**res, "sensor": {}} | ({"lighting": lighting} if lighting else {})
        ms, _ = _step_ms("earth_rbar_above", over, frames)
        print(f"{name:>28} {ms:8.0f} {ms - base:9.0f} {ms / base:6.2f}")
    ref = _sensor_ms(rads, {})
    print(f"{'sensor, all off':>28} {ref:8.1f} {0:9.1f} {1:6.2f}")
    for name, fields in SENSOR_EFFECTS.items():
        ms = _sensor_ms(rads, fields)
        print(f"{name:>28} {ms:8.1f} {ms - ref:9.1f} {ms / ref:6.2f}")


def cuda_status() -> str:
    """Whether ``cuda_ad_rgb`` renders here (``gpu_check.cuda_problem``, in a process of its own so that
    this one keeps its variant)."""
    import subprocess

    code = "import sys; sys.path.insert(0, sys.argv[1]); from gpu_check import cuda_problem; print(cuda_problem())"
    out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent)], capture_output=True, text=True)
    why = out.stdout.strip().splitlines()[-1] if out.stdout.strip() else (out.stderr.strip()[-200:] or "no answer")
    if out.returncode == 0 and not out.stdout.strip():
        return "cuda_ad_rgb: usable here (benchmarks/render.py --backend cuda_ad_rgb; benchmarks/gpu_check.py)"
    return f"cuda_ad_rgb: not usable here ({why})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer frames, no memory run")
    ap.add_argument("--memory-only", action="store_true")
    ap.add_argument("--scenario", default="medium_approach")
    ap.add_argument("--effects", action="store_true", help="the cost of each flight-camera effect (1024x768, 4 spp)")
    ap.add_argument("--backend", default="llvm_ad_rgb", help="Mitsuba variant of the table (cuda_ad_rgb on a GPU)")
    args = ap.parse_args()
    print(cuda_status())
    if args.effects:
        effects(1024, 768, 4, 3 if args.quick else 6)
        return
    n = 3 if args.quick else 8
    print(f"scenario {args.scenario}, {args.backend}; steady state = median over {n} frames; times per stereo pair")
    print(
        f"{'resolution':>10} {'spp':>4} {'first ms':>9} {'step ms':>8} {'bare ms':>8} {'ratio':>6} "
        f"{'with I/O ms':>11} {'compiles':>8}"
    )
    for w, h in ((640, 480), (1024, 768)) if not args.memory_only else ():
        for spp in (4, 16):
            b = bench(w, h, spp, n, args.scenario, args.backend)
            print(
                f"{b['res']:>10} {b['spp']:>4} {b['first_ms']:9.0f} {b['step_ms']:8.0f} {b['bare_ms']:8.0f} "
                f"{b['ratio']:6.3f} {b['full_ms']:11.0f} {b['compiles']:8d}"
            )
    if not args.quick:
        m50, m300, comp = memory()
        print(
            f"memory (640x480, 4 spp): RSS {m50:.0f} MB at frame 50, {m300:.0f} MB at frame 300 "
            f"({100 * (m300 / m50 - 1):+.1f} %), {comp} kernel compilations after frame 1"
        )


if __name__ == "__main__":
    main()
