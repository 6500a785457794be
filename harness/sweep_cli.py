"""``proxbench sweep plan | run | summary | rerun``: the sweep side of the command line (its parsers
are in ``harness/cli.py``, the one parser module)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.core.errors import UsageError


def cmd_sweep(args: argparse.Namespace) -> int:
    return {"plan": cmd_plan, "run": cmd_plan, "summary": cmd_summary, "rerun": cmd_rerun}[args.action](args)


def _folder(arg: Path) -> Path:
    """A sweep folder, given as the folder or as its spec (then the spec's default folder)."""
    from harness.run_job import default_runs_root
    from results.sweep import SWEEP_JSON, sweep_folder
    from scenarios.sweep import load_sweep

    if arg.is_dir() or (arg / SWEEP_JSON).exists() or not arg.suffix:
        return sweep_folder(arg)
    return sweep_folder(default_runs_root() / "sweeps" / load_sweep(arg).name)


def cmd_plan(args: argparse.Namespace) -> int:
    """``sweep plan``: the sample table of a sweep spec, validated sample by sample, nothing run
    (``sweep run`` then runs it)."""
    from harness import render_job
    from harness.core.fileio import atomic_write_json, atomic_write_parquet
    from harness.run_job import default_runs_root
    from results.sweep import SAMPLES, SWEEP_JSON
    from scenarios.sweep import SWEEP_PLAN_VERSION, load_sweep, plan

    spec = load_sweep(args.spec)
    out = args.out or default_runs_root() / "sweeps" / spec.name
    if out.exists() and any(out.iterdir()) and not (out / SWEEP_JSON).is_file():
        raise UsageError(f"sweep: {out} exists and is not a proxbench sweep folder; choose another --out")
    table = plan(spec, lambda scenario, over: render_job.prepare(scenario, over))
    atomic_write_parquet(out / SAMPLES, table)
    meta = {"kind": "sweep", "plan_version": SWEEP_PLAN_VERSION, "spec": spec.model_dump(mode="json")}
    atomic_write_json(out / SWEEP_JSON, meta)
    counts = table["status"].value_counts().to_dict()
    print(table.drop(columns=["reason", "overrides"]).head(20).to_string(index=False))
    if len(table) > 20:
        print(f"... {len(table) - 20} more")
    for _, r in table[table["status"] == "invalid"].head(5).iterrows():
        print(f"invalid {r['sample_id']}: {r['reason']}")
    text = ", ".join(f"{k}={v}" for k, v in sorted(counts.items()))
    print(f"sweep {spec.name}: {len(table)} samples ({text}) -> {out / SAMPLES}")
    return _run(args, spec, table, out) if args.action == "run" else 0


def _run(args: argparse.Namespace, spec, table, out: Path) -> int:
    from harness import render_job
    from harness.core.fileio import atomic_write_parquet
    from harness.sweep_run import frames_table, run_sweep
    from results.sweep import FRAMES, RESULTS

    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise UsageError(f"workers: must be between 1 and 1024 (got {args.workers})")
    if not 1 <= args.threads <= 256:
        raise UsageError(f"threads: must be between 1 and 256 (got {args.threads})")
    cache = (args.cache or render_job.default_cache_root()).resolve()
    res = run_sweep(table, out.resolve(), cache, args.scheduler, args.workers, args.threads)
    atomic_write_parquet(out / RESULTS, res)
    atomic_write_parquet(out / FRAMES, frames_table(res))
    counts = ", ".join(f"{k}={v}" for k, v in sorted(res["result"].value_counts().to_dict().items()))
    print(f"sweep {spec.name}: {counts} -> {out / RESULTS}, {out / FRAMES}")
    print(f"next: proxbench sweep summary {out}; proxbench report {out} -o {out / 'sweep.html'}")
    return 1 if res["result"].isin(["crashed", "missing"]).any() else 0


def cmd_summary(args: argparse.Namespace) -> int:
    """Per scenario/variant/band: medians, p95, bootstrap intervals, pass rates (Wilson), failure
    rates; then the sensitivity of the key metrics to the dispersed parameters."""
    from results.sweep import (
        dispersed_columns,
        format_sensitivity,
        format_summary,
        load_results,
        sensitivity,
        sobol_table,
        summary,
    )

    folder = _folder(args.sweep)
    res, meta = load_results(folder)
    counts = ", ".join(f"{k}={v}" for k, v in sorted(res["result"].value_counts().to_dict().items()))
    print(f"sweep {meta['spec']['name']}: {len(res)} samples ({counts})")
    table = summary(res)
    sens = sensitivity(res, dispersed_columns(meta))
    sobol = sobol_table(res, meta)
    print(format_summary(table))
    print(format_sensitivity(sens))
    if len(sobol):
        print("\nSobol indices (Saltelli design):")
        print(sobol.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if args.csv:
        for name, t in (("summary", table), ("sensitivity", sens), ("sobol", sobol)):
            if len(t):
                path = Path(f"{args.csv}{name}.csv")
                t.to_csv(path, index=False)
                print(f"wrote {path}", file=sys.stderr)
    return 0


def cmd_rerun(args: argparse.Namespace) -> int:
    """Replay one sample from its saved seeds into ``SWEEP/reruns/samples/<sample_id>`` and compare its
    estimates with the sweep's: exit 0 when bit-identical, 1 when not."""
    from harness import render_job
    from harness.core.fileio import read_parquet
    from harness.sweep_run import run_sample, sample_done
    from results.sweep import SAMPLES

    folder = _folder(args.sweep)
    plan = read_parquet(folder / SAMPLES)
    row = plan[plan["sample_id"] == args.sample_id]
    if row.empty:
        near = ", ".join(plan["sample_id"].head(5))
        raise UsageError(f"sweep rerun: no sample {args.sample_id} in {folder / SAMPLES} (e.g. {near})")
    row = row.iloc[0].to_dict()
    if row["status"] != "valid":
        raise UsageError(f"sweep rerun: sample {args.sample_id} is invalid ({row['reason']})")
    original = folder / "samples" / args.sample_id
    if not sample_done(original):
        raise UsageError(f"sweep rerun: {original} is not a finished sample to compare with (run the sweep first)")
    cache = (args.cache or render_job.default_cache_root()).resolve()
    rerun = Path(run_sample(row, str(folder / "reruns"), str(cache)))  # reruns/samples/<sample_id>
    return _report_identity(original, rerun)


def _report_identity(original: Path, rerun: Path) -> int:
    from harness.core.fileio import read_parquet, table_hash

    cols = ["frame", "t_s", "status", "mode", "source", "confidence", "reason", "T_cam_target"]
    a, b = (read_parquet(p / "estimates.parquet") for p in (original, rerun))
    ha, hb = table_hash(a[cols]), table_hash(b[cols])
    same = ha == hb
    print(f"rerun: {rerun}")
    verdict = "bit-identical" if same else "DIFFERENT"
    print(f"estimates (poses, statuses, confidences; not timings): {ha[:16]} vs {hb[:16]} -> {verdict}")
    return 0 if same else 1
