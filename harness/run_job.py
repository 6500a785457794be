"""``proxbench run``: render (cached), run the pipeline on the images, write, score, report."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from pydantic import ValidationError

from harness import render_job
from harness.core.errors import MachineError, UsageError
from harness.core.fileio import YamlError, check_safe_name
from scenarios.library import SpecError, format_errors


def default_runs_root() -> Path:
    return Path(os.environ.get("PROXBENCH_RUNS", "runs"))


def load_variant_or_fail(name: str):
    """The variant, its components' names and configs checked (SpecError, one line per problem)."""
    from algorithms.config import check_components, load_variant
    from harness.core.registry import UnknownNameError

    try:
        variant = load_variant(name)
        check_components(variant)
        return variant
    except (FileNotFoundError, YamlError, UnknownNameError) as e:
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
    import yaml

    from algorithms.config import VariantSpec
    from harness.calibration import CalibrationWorkload
    from harness.core.rundir import CONFIG, read_run_info, status_text
    from harness.runner import run_sequence, score_run, write_model
    from renderers.sequence_io import SequenceReader

    root = Path(args.resume)
    info = read_run_info(root)
    cfg = yaml.safe_load((root / CONFIG).read_text())
    seq = SequenceReader(Path(info["sequence"]))
    try:
        variant = VariantSpec.model_validate(cfg["variant"])
    except (ValidationError, KeyError, TypeError):
        raise UsageError(f"{root / CONFIG}: not a run config this version can resume") from None
    spec = render_job.validate_spec(seq.manifest["spec"])
    model = render_job.build_model(spec)
    cache = args.cache or render_job.default_cache_root()
    pipeline = build_pipeline(variant, model, seq.rig, cache)
    cal = info.get("calibration")
    calibration = CalibrationWorkload(seed=cal["seed"], repeats=cal["repeats"]) if cal else None
    print(f"resume:   {root} ({status_text(info)})")
    frames = info.get("frame_list")
    t0 = time.perf_counter()
    run_sequence(seq.root, lambda _seq: pipeline, root, cfg, not args.no_progress, frames, calibration, resume=True)
    write_model(root, model)
    frames_df, table = score_run(root)
    print(f"run:      {root.resolve()}  (pipeline {time.perf_counter() - t0:.1f} s, {len(frames_df)} frames)")
    print(format_summary(frames_df, table))
    return 0


def run_and_report(args: argparse.Namespace) -> int:
    from harness.runner import run_sequence, score_run, write_model

    if args.resume is not None:
        if args.scenario is not None:
            raise SpecError(["run: give a scenario or --resume RUN, not both"])
        return resume_and_report(args)
    if args.scenario is None:
        raise SpecError(["run: a scenario (library name or YAML path) is required, or --resume RUN"])
    if args.frames is not None and args.frames < 1:
        raise SpecError([f"frames: must be at least 1 (got {args.frames})"])
    variant = load_variant_or_fail(args.variant)
    sc = render_job.prepare(args.scenario, render_job.cli_overrides(args.frames, args.spp, args.resolution))
    cache = args.cache or render_job.default_cache_root()
    run_id = args.run_id or f"{sc.spec.name}-{variant.name}-{time.strftime('%Y%m%dT%H%M%S')}"
    try:
        check_safe_name(run_id, "run-id")
    except ValueError as e:
        raise SpecError([str(e)]) from None
    if args.dry_run:
        print(render_job.plan_line(sc, cache), file=sys.stderr)
        print(
            f"run: {variant.name} into {(args.runs or default_runs_root()) / run_id} (dry run: nothing written)",
            file=sys.stderr,
        )
        return 0
    root = writable_dir(args.runs or default_runs_root(), "runs") / run_id
    if root.exists():
        raise UsageError(f"run: {root} exists; choose another --run-id (or --resume {root})")
    pipeline = build_pipeline(variant, sc.model, sc.rig, cache)
    print(f"run:      {root.resolve()}  (written as the pipeline goes)", file=sys.stderr)
    res = render_job.render(sc, cache, None, progress=not args.no_progress)
    how = "re-used from the cache" if res.reused else "rendered"
    print(f"sequence: {res.path.resolve()}  ({res.n_frames} frames, {how})")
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
