"""The ``export`` and ``score`` verbs."""

from __future__ import annotations

import argparse
import sys
import time

from harness.core.errors import UsageError
from harness.core.fileio import check_safe_name


def cmd_export(args: argparse.Namespace) -> int:
    from harness.interop.export import export

    for line in export(args.source, args.format, args.out):
        print(f"wrote: {line}")
    return 0


def cmd_score(args: argparse.Namespace) -> int:
    from harness.interop.estimates_io import FRAMES_INFO
    from harness.interop.external_run import score_external
    from harness.run_job import default_runs_root, format_summary, writable_dir
    from harness.runner import read_parquet

    run_id = args.run_id or f"{args.sequence.name}-external-{time.strftime('%Y%m%dT%H%M%S')}"
    try:
        check_safe_name(run_id, "run-id")
    except ValueError as e:
        raise UsageError(str(e)) from None
    root = writable_dir(args.runs or default_runs_root(), "runs") / run_id
    if root.exists():
        raise UsageError(f"score: {root} exists; choose another --run-id")
    info = args.frames_info
    if info is None and args.format != "csv" and (args.estimates.parent / FRAMES_INFO).is_file():
        info = args.estimates.parent / FRAMES_INFO
        print(f"score: status kinds, modes and stage times from {info} (beside the estimates)", file=sys.stderr)
    paths = score_external(args.sequence, args.estimates, args.format, root, info)
    frames = read_parquet(paths / "frames_scored.parquet")
    import pandas as pd

    bands = pd.read_csv(paths / "pose_bands.csv")
    print(f"run:      {paths.root.resolve()}  ({len(frames)} frames, {int(frames['has_estimate'].sum())} with a pose)")
    print(format_summary(frames, bands))
    print(f"scorecard: {paths.scorecard}", file=sys.stderr)
    return 0


def cmd_components(args: argparse.Namespace) -> int:
    from algorithms.components import describe
    from algorithms.plugins import FAILED, LOADED

    for row in describe():
        print(f"{row['section']:<12} {row['name']:<22} {row['module']}")
        if args.fields:
            for k, (default, desc) in row["fields"].items():
                print(f"{'':<14}{k} = {default!r}" + (f"  # {desc}" if desc else ""))
    for name, module in LOADED.items():
        print(f"plug-in {name}: {module}")
    for name, err in FAILED.items():
        print(f"plug-in {name}: FAILED to load ({err})")
    return 0


def cmd_import_bop(args: argparse.Namespace) -> int:
    from harness.interop.bop_import import import_bop_scene

    size = None
    if args.image_size:
        try:
            size = tuple(int(v) for v in args.image_size.lower().split("x"))
        except ValueError:
            raise UsageError(f"--image-size: WIDTHxHEIGHT (got '{args.image_size}')") from None
    out = import_bop_scene(args.scene, args.out, args.obj_id, args.fps, size)
    print(f"sequence: {out.resolve()} (truth only: score estimates with proxbench score {out} --estimates FILE)")
    return 0
