"""``proxbench run``: render (cached), run the pipeline on the images, write, score, report."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from harness import render_job
from harness.core.errors import MachineError, UsageError
from harness.core.fileio import check_safe_name
from harness.experiment import load_variant_or_fail
from scenarios.library import SpecError


def default_runs_root() -> Path:
    return Path(os.environ.get("PROXBENCH_RUNS", "runs"))


def writable_dir(folder: Path, what: str) -> Path:
    """Create ``folder`` if needed and check it can be written, before any long work."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise UsageError(f"{what}: {folder} exists and is not a folder") from None
    except PermissionError:
        raise MachineError(f"{what}: cannot create {folder} (permission denied)") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise MachineError(f"{what}: {folder} is not writable")
    return folder


def resume_and_report(args: argparse.Namespace) -> int:
    """``proxbench run --resume RUN``: rebuild the pipeline from the run's config and continue."""
    from harness.core.rundir import read_run_info, status_text
    from harness.experiment import resume_entry

    print(f"resume:   {args.resume} ({status_text(read_run_info(args.resume))})")
    r = resume_entry(args.resume, args.cache or render_job.default_cache_root(), progress=not args.no_progress)
    print(f"run:      {r.run.root.resolve()}  (pipeline {r.pipeline_s:.1f} s, {len(r.frames)} frames)")
    print(format_summary(r.frames, r.bands))
    return 0


def run_and_report(args: argparse.Namespace) -> int:
    from harness.experiment import prepare_entry, prepare_external, run_entry

    if args.resume is not None:
        if args.scenario is not None:
            raise SpecError(["run: give a scenario or --resume RUN, not both"])
        return resume_and_report(args)
    if args.scenario is None:
        raise SpecError(["run: a scenario (library name or YAML path) is required, or --resume RUN"])
    if args.frames is not None and args.frames < 1:
        raise SpecError([f"frames: must be at least 1 (got {args.frames})"])
    variant_name = "external" if args.estimator else load_variant_or_fail(args.variant).name
    overrides = render_job.cli_overrides(args.frames, args.spp, args.resolution)
    cache = args.cache or render_job.default_cache_root()
    sc = render_job.prepare(args.scenario, overrides, cache, store=False)  # nothing written before the checks
    run_id = args.run_id or f"{sc.spec.name}-{variant_name}-{time.strftime('%Y%m%dT%H%M%S')}"
    try:
        check_safe_name(run_id, "run-id")
    except ValueError as e:
        raise SpecError([str(e)]) from None
    if args.dry_run:
        print(render_job.plan_line(sc, cache), file=sys.stderr)
        where = (args.runs or default_runs_root()) / run_id
        print(f"run: {variant_name} into {where} (dry run: nothing written)", file=sys.stderr)
        return 0
    root = writable_dir(args.runs or default_runs_root(), "runs") / run_id
    if root.exists():
        raise UsageError(f"run: {root} exists; choose another --run-id (or --resume {root})")
    render_job.store_model(sc, cache)
    if args.estimator:
        entry = prepare_external(args.scenario, overrides, args.estimator, args.estimator_timeout_s, sc)
    else:
        entry = prepare_entry(args.scenario, overrides, args.variant, cache, sc)
    print(f"run:      {root.resolve()}  (written as the pipeline goes)", file=sys.stderr)

    def said(res) -> None:
        how = "re-used from the cache" if res.reused else "rendered"
        print(f"sequence: {res.path.resolve()}  ({res.n_frames} frames, {how})")

    r = run_entry(entry, root, cache, progress=not args.no_progress, on_sequence=said, stream=not args.no_stream)
    print(f"run:      {r.run.root.resolve()}  (pipeline {r.pipeline_s:.1f} s, {len(r.frames)} frames)")
    print(format_summary(r.frames, r.bands))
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
