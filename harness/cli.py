"""The ``proxbench`` command line."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="proxbench", description=__doc__, epilog="--debug (anywhere): show the traceback of a failure"
    )
    sub = p.add_subparsers(dest="command", required=True)

    sc = sub.add_parser("scenarios", help="list or show the named scenarios")
    scs = sc.add_subparsers(dest="action", required=True)
    scs.add_parser("list", help="list the scenario library")
    show = scs.add_parser("show", help="print a scenario's resolved spec as YAML")
    show.add_argument("name")

    r = sub.add_parser("render", help="render a scenario into a (cached) stereo sequence")
    r.add_argument("scenario", help="library name or path to a YAML spec")
    r.add_argument("--frames", type=int, help="number of frames, spread over the whole duration")
    r.add_argument("--spp", type=int, help="samples per pixel")
    r.add_argument("--resolution", help="WIDTHxHEIGHT, e.g. 640x480")
    r.add_argument("--out", type=Path, help="write the sequence here instead of the cache")
    r.add_argument("--cache", type=Path, help="cache root (default $PROXBENCH_CACHE or ./cache)")
    r.add_argument("--backend", default="llvm_ad_rgb", help="Mitsuba variant (scalar_rgb: slow fallback)")
    r.add_argument("--variant", dest="backend_old", help=argparse.SUPPRESS)  # the old name of --backend
    r.add_argument("--threads", type=int, help="Dr.Jit worker threads, 1 or more (default: all cores)")
    r.add_argument("--force", action="store_true", help="replace a sequence of another spec in --out (on success)")
    r.add_argument("--dry-run", action="store_true", help="validate and print what would be written; write nothing")
    r.add_argument("--depth", action="store_true", help="also write exact depth per pixel")
    r.add_argument("--mask", action="store_true", help="also write material masks")
    r.add_argument("--no-progress", action="store_true")

    run = sub.add_parser("run", help="render (cached), run the pipeline, write estimates, print the error table")
    run.add_argument("scenario", nargs="?", help="library name or path to a YAML spec (not with --resume)")
    run.add_argument("--variant", default="default", help="pipeline variant (algorithms/variants/NAME.yaml or a path)")
    run.add_argument("--frames", type=int, help="number of frames, spread over the whole duration")
    run.add_argument("--spp", type=int, help="samples per pixel")
    run.add_argument("--resolution", help="WIDTHxHEIGHT, e.g. 640x480")
    run.add_argument("--cache", type=Path, help="cache root (default $PROXBENCH_CACHE or ./cache)")
    run.add_argument("--runs", type=Path, default=None, help="runs root (default $PROXBENCH_RUNS or ./runs)")
    run.add_argument("--run-id", help="name of the run directory (default: scenario-variant-time)")
    run.add_argument("--resume", type=Path, metavar="RUN", help="continue a killed run from its last checkpoint")
    run.add_argument("--dry-run", action="store_true", help="validate the scenario and variant; write nothing")
    run.add_argument("--no-progress", action="store_true")
    run.add_argument(
        "--no-stream",
        action="store_true",
        help="render the whole sequence before the pipeline starts (default: a sequence that is not "
        "cached yet is run frame by frame as it renders)",
    )
    run.add_argument(
        "--estimator",
        metavar="CMD",
        help="run this command as the estimator instead of the pipeline (JSON lines: harness/interop/protocol.py)",
    )
    run.add_argument("--estimator-timeout-s", type=float, default=30.0, help="per-frame reply timeout")

    rs = sub.add_parser("rescore", help="score a run again from its files (no render, no pipeline)")
    rs.add_argument("runs", nargs="+", type=Path, help="run directories")
    _sweep_parsers(sub)
    v = sub.add_parser("verify", help="check every file of a sequence or a run against its manifest (sha256)")
    v.add_argument("paths", nargs="+", type=Path, help="sequence or run directories")
    q = sub.add_parser("query", help="SQL over the runs' frames and scorecards (DuckDB)")
    q.add_argument("sql")
    q.add_argument(
        "--runs",
        nargs="+",
        default=["runs"],
        help="run directories or globs (default: runs/), or sweep folders (tables samples, frames)",
    )
    c = sub.add_parser("compare", help="per-metric verdicts of run B against run A")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    c.add_argument("--all", action="store_true", help="also list metrics within noise")
    g = sub.add_parser("gate", help="run a suite and compare it with a committed baseline (exit 1 on regression)")
    g.add_argument("--suite", default="ci")
    g.add_argument("--baseline", type=Path, default=Path("results/baselines/ci.json"))
    g.add_argument("--update-baseline", action="store_true", help="rewrite the baseline from this run")
    g.add_argument(
        "--seed-set", type=int, default=0, help="0: the baseline's seeds; K > 0: fresh seeds (false-alarm reruns)"
    )
    g.add_argument("--runs", type=Path, default=None, help="where the suite's runs go (default: runs/gate-SUITE)")
    g.add_argument("--cache", type=Path, help="cache root (default $PROXBENCH_CACHE or ./cache)")
    r = sub.add_parser("report", help="one self-contained HTML page (and Markdown) for runs, or for one sweep folder")
    r.add_argument("runs", nargs="+", help="run directories or globs")
    r.add_argument(
        "-o",
        "--out",
        type=Path,
        default=Path("report.html"),
        help="HTML page (X or X.html), X.md beside it; never replaces a file that is no report",
    )
    _interop_parsers(sub)
    return p


def _interop_parsers(sub) -> None:
    co = sub.add_parser("components", help="the registered components (built-in and plug-in) and their configs")
    co.add_argument("action", choices=["list"])
    co.add_argument("--fields", action="store_true", help="also each config field's default and description")
    e = sub.add_parser("export", help="a sequence or a run in another format (BOP, SPEED+, TUM for evo, CSV, rosbag2)")
    e.add_argument("source", type=Path, help="a sequence folder, or a run folder (its sequence and estimates)")
    e.add_argument("--format", required=True, choices=["bop", "speedplus", "tum", "csv", "rosbag2"])
    e.add_argument("--out", type=Path, required=True)
    ib = sub.add_parser("import-bop", help="a BOP scene (scene_gt.json, scene_camera.json) as a truth-only sequence")
    ib.add_argument("scene", type=Path, help="a scene folder, e.g. DATASET/test/000001")
    ib.add_argument("--out", type=Path, required=True, help="the sequence folder to write")
    ib.add_argument("--obj-id", type=int, default=1)
    ib.add_argument("--fps", type=float, default=1.0, help="t_s = im_id / fps (BOP has no timestamps)")
    ib.add_argument("--image-size", help="WIDTHxHEIGHT when the scene has no images")
    s = sub.add_parser("score", help="score another estimator's poses for a sequence: writes a run folder")
    s.add_argument("sequence", type=Path, help="the sequence folder the estimates are for")
    s.add_argument("--estimates", type=Path, required=True)
    s.add_argument("--format", default="csv", choices=["csv", "tum", "bop", "kelvins"])
    s.add_argument("--runs", type=Path, default=None, help="where the run folder goes (default: runs/)")
    s.add_argument("--run-id", default=None, help="the run folder's name (default: SEQUENCE-external-TIME)")
    s.add_argument(
        "--frames-info",
        type=Path,
        default=None,
        help="a proxbench CSV with each frame's status, mode and stage times for a TUM/BOP/Kelvins file "
        "(default: proxbench_frames.csv beside the estimates, when there is one)",
    )


def _sweep_parsers(sub) -> None:
    sw = sub.add_parser("sweep", help="Monte-Carlo sweeps: plan, run on Dask, summarise, rerun one sample")
    sws = sw.add_subparsers(dest="action", required=True)
    pl = sws.add_parser("plan", help="write and print the sample table (samples.parquet); runs nothing")
    pl.add_argument("spec", type=Path, help="scenarios/sweeps/NAME.yaml or a path")
    pl.add_argument("--out", type=Path, help="sweep folder (default $PROXBENCH_RUNS/sweeps/NAME)")
    sr = sws.add_parser("run", help="plan, then run every unfinished sample on Dask (a LocalCluster by default)")
    sr.add_argument("spec", type=Path, help="scenarios/sweeps/NAME.yaml or a path")
    sr.add_argument("--out", type=Path, help="sweep folder (default $PROXBENCH_RUNS/sweeps/NAME)")
    sr.add_argument("--scheduler", default="local", help="'local' (a LocalCluster here) or tcp://host:8786")
    sr.add_argument("--workers", type=int, help="LocalCluster worker processes, one task each (default: cores)")
    sr.add_argument("--threads", type=int, default=1, help="Dr.Jit threads per task (default 1; see README)")
    sr.add_argument("--cache", type=Path, help="cache root shared by the workers (default $PROXBENCH_CACHE or ./cache)")
    ss = sws.add_parser("summary", help="per scenario/variant/band: medians, p95, intervals, pass and failure rates")
    ss.add_argument("sweep", type=Path, help="sweep folder (or its spec: scenarios/sweeps/NAME.yaml)")
    ss.add_argument("--csv", type=Path, help="also write the summary and sensitivity tables as CSV here (a prefix)")
    rr = sws.add_parser("rerun", help="replay one sample from its saved seeds and check it is bit-identical")
    rr.add_argument("sweep", type=Path, help="sweep folder (or its spec)")
    rr.add_argument("sample_id")
    rr.add_argument("--cache", type=Path, help="cache root (default $PROXBENCH_CACHE or ./cache)")


def _printable(line: str) -> str:
    """One terminal line: control characters (a key holding a newline, say) shown escaped."""
    return "".join(c if c.isprintable() else ascii(c)[1:-1] for c in str(line))


def _fail(lines: list[str], code: int) -> int:
    for line in lines:
        print(f"error: {_printable(line)}", file=sys.stderr)
    return code


def cmd_scenarios(args: argparse.Namespace) -> int:
    import yaml

    from scenarios.library import library_names, load_spec

    if args.action == "list":
        rows = []
        for name in library_names():
            s = load_spec(name)
            rows.append((name, s.target.mockup, s.trajectory.kind, str(s.n_frames), s.description))
        w = [max(len(r[k]) for r in rows) for k in range(4)]
        print(f"{'name':<{w[0]}}  {'mockup':<{w[1]}}  {'trajectory':<{max(w[2], 10)}}  frames  description")
        for r in rows:
            print(f"{r[0]:<{w[0]}}  {r[1]:<{w[1]}}  {r[2]:<{max(w[2], 10)}}  {r[3]:>6}  {r[4]}")
        return 0
    spec = load_spec(args.name)
    print(yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False), end="")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from harness import render_job
    from scenarios.library import SpecError

    if args.frames is not None and args.frames < 1:
        raise SpecError([f"frames: must be at least 1 (got {args.frames})"])
    if args.backend_old is not None:
        print("warning: render --variant is now --backend (the Mitsuba variant)", file=sys.stderr)
        args.backend = args.backend_old
    render_job.check_backend(args.backend, args.threads)
    sc = render_job.prepare(
        args.scenario, render_job.cli_overrides(args.frames, args.spp, args.resolution, args.depth, args.mask)
    )
    cache = args.cache or render_job.default_cache_root()
    print(render_job.plan_line(sc, args.out or cache), file=sys.stderr)
    if args.dry_run:
        return 0
    t0 = time.perf_counter()
    res = render_job.render(sc, cache, args.out, args.backend, args.threads, not args.no_progress, args.force)
    dt = time.perf_counter() - t0
    how = "re-used from the cache" if res.reused else f"rendered in {dt:.1f} s"
    print(f"sequence: {res.path.resolve()}  ({res.n_frames} frames, {how})")
    print(f"preview:  {(res.path / 'preview.png').resolve()}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from harness import run_job

    return run_job.run_and_report(args)


def cmd_rescore(args: argparse.Namespace) -> int:
    from harness.core.rundir import is_partial, read_run_info, status_text
    from harness.run_job import format_summary
    from harness.runner import score_run

    for run in args.runs:
        info = read_run_info(run)
        t0 = time.perf_counter()
        frames, table = score_run(run)
        print(f"{run}: re-scored {len(frames)} frames in {time.perf_counter() - t0:.2f} s ({status_text(info)})")
        if is_partial(info):
            print(
                f"warning: {run} is a PARTIAL run ({status_text(info)}): `proxbench run --resume {run}` "
                "finishes it; compare will not rank it against a complete run",
                file=sys.stderr,
            )
        print(format_summary(frames, table))
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    """Exit 0 when every file of every path matches its manifest, 1 when one does not."""
    from harness.core.fileio import DamagedFileError
    from harness.core.rundir import RUN_JSON, status_text, verify_run
    from renderers.sequence import verify_sequence

    bad = 0
    for path in args.paths:
        try:
            if (path / RUN_JSON).is_file():
                info = verify_run(path, full=True)
                print(f"ok: {path} (run, {len(info.get('files', {}))} files, {status_text(info)})")
            else:
                m = verify_sequence(path, full=True)
                print(f"ok: {path} (sequence, {len(m.get('files', {}))} files)")
        except DamagedFileError as e:
            bad += 1
            print(f"DAMAGED: {e.path}: {e.why}")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    args = _parser().parse_args(argv)
    try:
        return _dispatch(args)
    except BaseException as e:
        if debug or isinstance(e, SystemExit):
            raise
        from harness.errors import classify

        code, lines = classify(e)
        return _fail(lines, code)


def _lazy_verb(module: str, name: str):
    """A verb implemented in another module (``harness/results_cli.py``, ``harness/sweep_cli.py``),
    imported when it is called."""

    def call(args: argparse.Namespace) -> int:
        import importlib

        return getattr(importlib.import_module(module), f"cmd_{name}")(args)

    return call


VERBS = {
    "scenarios": cmd_scenarios,
    "render": cmd_render,
    "run": cmd_run,
    "rescore": cmd_rescore,
    "verify": cmd_verify,
    "sweep": _lazy_verb("harness.sweep_cli", "sweep"),
    **{name: _lazy_verb("harness.interop.cli", name) for name in ("export", "score", "components")},
    "import-bop": _lazy_verb("harness.interop.cli", "import_bop"),
    **{name: _lazy_verb("harness.results_cli", name) for name in ("query", "compare", "gate", "report")},
}


def _dispatch(args: argparse.Namespace) -> int:
    return VERBS[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
