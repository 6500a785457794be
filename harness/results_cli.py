"""``proxbench query | compare | gate | report``: the results side of the command line (its parsers are in
``harness/cli.py``, the one parser module)."""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from harness.core.errors import UsageError
from harness.core.fileio import SAFE_NAME, SAFE_NAME_MAX, atomic_write_bytes, check_safe_name
from scenarios.library import SpecError, format_errors, read_yaml

SUITES_DIR = Path(__file__).resolve().parents[1] / "scenarios" / "suites"


def machine_id() -> str:
    """This machine: host name and CPU (rates are only compared on the same one)."""
    cpu = ""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
        cpu = next(ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("model name"))
    except (OSError, StopIteration):
        cpu = platform.processor()
    return f"{platform.node()} | {cpu}"


def cmd_query(args) -> int:
    from results.sweep_query import SWEEP_JSON, query_sweeps

    sweeps = [Path(p) for p in args.runs if (Path(p) / SWEEP_JSON).is_file()]
    if sweeps:
        if len(sweeps) != len(args.runs):
            raise UsageError("query: give either sweep folders or runs, not both")
        query_sweeps(args.sql, sweeps).show(max_rows=100_000, max_width=100_000)
        return 0
    from results.store import find_runs, query

    runs = find_runs(args.runs)
    if not runs:
        raise FileNotFoundError(f"no scored runs under {' '.join(map(str, args.runs))}")
    df = query(args.sql, runs)
    print(df.to_string(index=False))
    return 0


def cmd_compare(args) -> int:
    from results.compare import compare
    from results.store import load_scorecard

    t = compare(load_scorecard(args.a), load_scorecard(args.b))
    if t.attrs.get("not_comparable_reason"):
        print(f"not comparable: {t.attrs['not_comparable_reason']}")
    shown = t if args.all else t[t["verdict"] != "within noise"]
    print(shown.to_string(index=False) if len(shown) else "every metric within noise")
    print("verdicts: " + ", ".join(f"{k}={v}" for k, v in t["verdict"].value_counts().items()))
    return 0


class Bound(BaseModel):
    """An absolute floor: held by every seed's run (``of: every``) or by the median over seeds."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    min: float | None = None
    max: float | None = None
    of: Literal["every", "median"] = "every"


class SuiteEntry(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    scenario: str
    variant: str = "default"
    overrides: dict[str, Any] = Field(default_factory=dict)
    seeds: int | None = Field(
        None,
        ge=1,
        le=64,
        description="runs per entry, each on a drawn scenario seed (none: one run, the scenario's own)",
    )
    baseline_seeds: int | None = Field(
        None,
        ge=1,
        le=64,
        description="runs in the baseline (--update-baseline), at least `seeds`; the first `seeds` of them "
        "are the ones CI's seed set 0 runs, so CI compares run by run, and fresh seed sets are ranked "
        "against all of them",
    )
    floors: dict[str, Bound] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _enough(self):
        if self.baseline_seeds is not None and self.baseline_seeds < (self.seeds or 1):
            raise ValueError(f"baseline_seeds ({self.baseline_seeds}) must be at least seeds ({self.seeds})")
        return self


class SuiteSpec(BaseModel):
    """A gate suite: named entries (each a folder under the runs root), scenario x variant each."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    name: str = Field(pattern=SAFE_NAME, max_length=SAFE_NAME_MAX)
    entries: dict[str, SuiteEntry] = Field(min_length=1)

    @field_validator("entries")
    @classmethod
    def _keys(cls, v: dict) -> dict:
        for key in v:
            check_safe_name(key, "entry key")
        return v


def load_suite(name: str) -> dict:
    """The suite as a plain dict, validated (unknown keys, entry keys that are not folder names)."""
    p = Path(name) if Path(name).suffix or "/" in name else SUITES_DIR / f"{name}.yaml"
    if not p.is_file():
        known = ", ".join(sorted(q.stem for q in SUITES_DIR.glob("*.yaml")))
        raise SpecError([f"suite: unknown suite '{name}' (known: {known})"])
    data = read_yaml(p, "suite")
    try:
        suite = SuiteSpec.model_validate(data)
    except ValidationError as e:
        raise SpecError([f"suite.{line}" for line in format_errors(e)]) from None
    return suite.model_dump(mode="json", exclude_none=True)


def entry_seeds(key: str, n: int, seed_set: int = 0) -> list[int]:
    """The scenario seeds of an entry's ``n`` runs in seed set ``seed_set`` (0: the baseline's), from
    ``numpy.random.SeedSequence``; other sets give fresh seeds for measuring the false-alarm rate."""
    import zlib

    import numpy as np

    ss = np.random.SeedSequence([seed_set, zlib.crc32(key.encode())])
    return [int(s) for s in ss.generate_state(n, np.uint64) % 2**62]


def run_folder(runs_root: Path, key: str, i: int) -> Path:
    return runs_root / f"{key}-s{i}"


def suite_runs(suite: dict, seed_set: int = 0, baseline: bool = False) -> list[tuple[str, int, int | None, dict]]:
    """(entry key, seed index, seed, entry) of every run of the suite. An entry without ``seeds``
    runs once on its scenario's own seed (``None``) in seed set 0, on a drawn one in other sets.
    ``baseline``: ``baseline_seeds`` runs per entry where the entry gives them (the first ``seeds``
    of them are seed set 0's)."""
    out = []
    for key, e in suite["entries"].items():
        n = (e.get("baseline_seeds") if baseline else None) or e.get("seeds")
        seeds = [None] if n is None and seed_set == 0 else entry_seeds(key, n or 1, seed_set)
        out += [(key, i, seed, e) for i, seed in enumerate(seeds)]
    return out


def run_suite(
    suite: dict, runs_root: Path, cache: Path, seed_set: int = 0, baseline: bool = False
) -> dict[str, list[Path]]:
    """Render (cached) and run every entry on each of its seeds. Each run goes into a hidden staging
    folder that replaces ``runs_root/<key>-s<i>`` only once it is complete; an existing folder there
    is replaced only when it is a proxbench run holding nothing but its own files (checked for all
    runs first)."""
    import shutil

    from harness.core.rundir import check_replaceable, replace_dir
    from harness.experiment import prepare_entry, run_entry

    plan = suite_runs(suite, seed_set, baseline)
    for key, i, _, _ in plan:
        check_replaceable(run_folder(runs_root, key, i))
    out: dict[str, list[Path]] = {}
    n_runs = {key: sum(k == key for k, *_ in plan) for key in suite["entries"]}
    for key, i, seed, e in plan:
        t0 = time.perf_counter()
        over = dict(e.get("overrides", {})) | ({} if seed is None else {"seed": seed})
        entry = prepare_entry(e["scenario"], over, e.get("variant", "default"), cache)
        final = run_folder(runs_root, key, i)
        staging = final.with_name(f".{final.name}.staging")
        if staging.exists():
            shutil.rmtree(staging)  # a killed gate's staging folder: hidden, ours by name
        extra = {"suite_entry": key, "suite_seed_index": i}
        r = run_entry(entry, staging, cache, progress=False, calibration=True, config_extra=extra)
        check_replaceable(final)
        replace_dir(staging, final)
        out.setdefault(key, []).append(final)
        n = r.sequence.n_frames if r.sequence else len(r.frames)
        print(
            f"  {key} [{i + 1}/{n_runs[key]}]: {e['scenario']} / {entry.variant.name}, "
            f"seed {entry.scenario.spec.seed}, "
            f"{n} frames, {time.perf_counter() - t0:.0f} s",
            file=sys.stderr,
        )
    return out


def entry_definition(e: dict) -> dict:
    """What an entry's seeds are drawn for (scenario, overrides), the system under test (variant) and
    the number of seeds."""
    return {k: e.get(k) for k in ("scenario", "variant", "overrides", "seeds")}


def cmd_gate(args) -> int:
    from harness import render_job
    from harness.core.rundir import check_replaceable, recover_dir
    from harness.run_job import default_runs_root
    from results.gate import EntryRuns, evaluate, fmt_value, latency_lines, load_baseline, make_baseline
    from results.store import load_scorecard

    suite = load_suite(args.suite)
    if not args.update_baseline:
        load_baseline(args.baseline)  # a missing or damaged baseline fails before anything runs
    runs_root = args.runs or default_runs_root() / f"gate-{suite['name']}"
    plan = suite_runs(suite, args.seed_set, args.update_baseline)
    for key, i, _, _ in plan:
        recover_dir(run_folder(runs_root, key, i))
        check_replaceable(run_folder(runs_root, key, i))  # nothing of a user's is replaced: checked first
    cache = args.cache or render_job.default_cache_root()
    print(
        f"gate: suite {suite['name']} ({len(suite['entries'])} entries, {len(plan)} runs, seed set {args.seed_set})"
        f" -> {runs_root}",
        file=sys.stderr,
    )
    folders = run_suite(suite, runs_root, cache, args.seed_set, args.update_baseline)
    seeds = {key: [s for k, _, s, _ in plan if k == key] for key in folders}
    cards = {
        k: EntryRuns([load_scorecard(p) for p in ps], seeds[k], entry_definition(suite["entries"][k]))
        for k, ps in folders.items()
    }
    if args.update_baseline:
        text = json.dumps(make_baseline(cards, machine_id(), suite["name"]), indent=1) + "\n"
        atomic_write_bytes(args.baseline, text.encode())
        print(f"baseline written: {args.baseline}")
        return 0
    baseline = load_baseline(args.baseline)
    floors = {k: e["floors"] for k, e in suite["entries"].items() if e.get("floors")}
    table, code = evaluate(cards, baseline, machine_id(), floors)
    bad = table[table["verdict"].isin(["worse", "newly failing"])]
    nc = table[table["verdict"] == "not comparable"]
    for key in table.attrs.get("missing", []):
        print(f"REGRESSION {key}: no run for this baseline entry")
    for key in table.attrs.get("nothing_compared", []):
        why = table.attrs.get("reasons", {}).get(key) or "other inputs or metric version?"
        print(f"REGRESSION {key}: no metric could be compared with the baseline ({why})")
    for _, r in bad.iterrows():
        a, b = fmt_value(r["a"]), fmt_value(r["b"])
        ci = f"; 95 % interval of the change {fmt_value(r['ci_low'])} .. {fmt_value(r['ci_high'])}"
        print(f"REGRESSION {r['entry']}: {r['metric']} {r['verdict']} (median {a} -> {b} {r['unit']}{ci})")
    for _, r in table[table["verdict"] == "below floor"].iterrows():
        print(f"FLOOR {r['entry']}: {r['metric']} = {fmt_value(r['b'])} {r['unit']} breaks the floor ({r['floor']})")
    for line in latency_lines(cards, baseline, table):
        print(line)
    counts = ", ".join(f"{k}={v}" for k, v in table["verdict"].value_counts().items())
    print(f"gate: {'FAIL' if code else 'pass'} ({counts}; {len(nc)} not comparable)")
    return code


def cmd_report(args) -> int:
    from results.report import report_paths, write_report
    from results.store import find_runs
    from results.sweep import SWEEP_JSON

    if len(args.runs) == 1 and (Path(args.runs[0]) / SWEEP_JSON).is_file():
        from results.sweep_report import write_sweep_report

        html, md = write_sweep_report(Path(args.runs[0]), args.out)
        print(f"report: {html.resolve()}\nsummary: {md.resolve()}")
        return 0
    html, md = report_paths(args.out)
    runs = find_runs(args.runs)
    if not runs:
        raise FileNotFoundError(f"no scored runs in {' '.join(args.runs)}")
    print(f"writing {html} and {md} ({len(runs)} runs)", file=sys.stderr)
    html, md = write_report(runs, args.out)
    print(f"report: {html.resolve()}\nsummary: {md.resolve()}")
    return 0
