"""``proxbench run``: render (cached), run the pipeline on the images, write, score, report."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from pydantic import ValidationError

from harness import render_job
from scenarios.library import SpecError, format_errors


def default_runs_root() -> Path:
    return Path(os.environ.get("PROXBENCH_RUNS", "runs"))


def load_variant_or_fail(name: str):
    from algorithms.config import load_variant

    try:
        return load_variant(name)
    except FileNotFoundError as e:
        raise SpecError([f"variant: {e}"]) from None
    except ValidationError as e:
        raise SpecError([f"variant.{line}" for line in format_errors(e)]) from None


def build_pipeline(variant, model, rig, cache_root: Path):
    """The pipeline for this rig and model, built before any rendering so that a bad component name
    or key fails first (SpecError, exit 2); its off-line structures come from the model cache."""
    from algorithms.pipeline import Pipeline
    from harness.core.registry import UnknownNameError

    try:
        return Pipeline(variant, rig, model, cache_dir=Path(cache_root) / "models")
    except UnknownNameError as e:
        raise SpecError([f"variant: {e}"]) from None
    except ValidationError as e:
        raise SpecError([f"variant.{line}" for line in format_errors(e)]) from None


def run_and_report(args: argparse.Namespace) -> int:
    from harness.runner import run_sequence, score_run, write_model

    if args.frames is not None and args.frames < 1:
        raise SpecError([f"frames: must be at least 1 (got {args.frames})"])
    variant = load_variant_or_fail(args.variant)
    sc = render_job.prepare(args.scenario, render_job.cli_overrides(args.frames, args.spp, args.resolution))
    cache = args.cache or render_job.default_cache_root()
    pipeline = build_pipeline(variant, sc.model, sc.rig, cache)
    res = render_job.render(sc, cache, None, progress=not args.no_progress)
    how = "re-used from the cache" if res.reused else "rendered"
    print(f"sequence: {res.path.resolve()}  ({res.n_frames} frames, {how})")
    run_id = args.run_id or f"{sc.spec.name}-{variant.name}-{time.strftime('%Y%m%dT%H%M%S')}"
    root = (args.runs or default_runs_root()) / run_id
    config = {"scenario": sc.spec.name, "variant": variant.model_dump(mode="json"), "sequence": str(res.path)}
    t0 = time.perf_counter()
    paths = run_sequence(res.path, lambda _seq: pipeline, root, config, not args.no_progress)
    dt = time.perf_counter() - t0
    write_model(paths.root, sc.model)
    frames, table = score_run(paths.root)
    print(f"run:      {paths.root.resolve()}  (pipeline {dt:.1f} s, {len(frames)} frames)")
    print(format_summary(frames, table))
    return 0


def format_summary(frames, table) -> str:
    lines = ["", "error by range band (frames with an estimate; median / p95):"]
    head = f"{'band':<10} {'frames':>6} {'est.':>5}  {'t err [cm]':>14}  {'t err [% range]':>16}  {'rot err [deg]':>14}"
    lines.append(head)
    for _, r in table[table["frames"] > 0].iterrows():
        lines.append(
            f"{r['band']:<10} {r['frames']:>6} {r['estimates']:>5}  "
            f"{100 * r['t_err_m_median']:>6.2f} / {100 * r['t_err_m_p95']:<6.2f}  "
            f"{r['t_err_pct_median']:>7.3f} / {r['t_err_pct_p95']:<7.3f}  "
            f"{r['r_err_deg_median']:>6.2f} / {r['r_err_deg_p95']:<6.2f}"
        )
    counts = frames["status"].value_counts().to_dict()
    lines.append("status counts: " + ", ".join(f"{k}={v}" for k, v in sorted(counts.items())))
    modes = _timeline(frames)
    lines.append("mode timeline: " + modes)
    return "\n".join(lines)


def _timeline(frames) -> str:
    out, prev, start = [], None, 0
    for i, m in zip(frames["frame"], frames["mode"], strict=True):
        if m != prev:
            if prev is not None:
                out.append(f"{prev}[{start}-{i - 1}]")
            prev, start = m, i
    if prev is not None:
        out.append(f"{prev}[{start}-{frames['frame'].iloc[-1]}]")
    return " ".join(out)
