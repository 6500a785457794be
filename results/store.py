"""The results store: run directories (ARCHITECTURE section 6) read into DataFrames, a Parquet
dataset across runs, and a DuckDB catalog over it for SQL."""

from __future__ import annotations

import glob
from pathlib import Path

import pandas as pd

from harness.core.fileio import DamagedFileError, read_parquet
from harness.core.rundir import SCORECARD, is_partial, status_text, verify_run
from metrics.scorecard import Scorecard
from results.sweep_query import check_select, run_locked


def find_runs(patterns: list[str | Path]) -> list[Path]:
    """Run directories (those with a scorecard.json) named by paths or globs, or found under them."""
    out: list[Path] = []
    for pat in patterns:
        for p in sorted(glob.glob(str(pat))) or [str(pat)]:
            p = Path(p)
            if (p / "scorecard.json").is_file():
                out.append(p)
            elif p.is_dir():
                out += sorted(q.parent for q in p.glob("*/scorecard.json"))
    seen, uniq = set(), []
    for p in out:
        if p.resolve() not in seen:
            seen.add(p.resolve())
            uniq.append(p)
    return uniq


def run_meta(run: Path) -> dict:
    """Scenario, variant and provenance of a run (config.yaml and run.json)."""
    import yaml

    info = verify_run(run)  # every file the run lists, at its recorded size
    try:
        cfg = yaml.safe_load((run / "config.yaml").read_text()) or {}
    except (OSError, yaml.YAMLError):
        raise DamagedFileError(run / "config.yaml", "missing or not YAML") from None
    return {
        "run_id": run.name,
        "scenario": cfg.get("scenario"),
        "variant": (cfg.get("variant") or {}).get("name"),
        "git_commit": info.get("git_commit"),
        "run_status": status_text(info),
        "partial": is_partial(info),
        "frames_done": info.get("frames_done"),
        "sequence_hash": info.get("sequence_hash"),
    }


def load_scorecard(run: Path) -> Scorecard:
    """The run's scorecard, after its files are checked against run.json (sizes)."""
    verify_run(Path(run))
    p = Path(run) / SCORECARD
    try:
        return Scorecard.from_json(p.read_text())
    except FileNotFoundError:
        raise DamagedFileError(p, "missing: the run was never scored (`proxbench rescore`)") from None
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        raise DamagedFileError(p, "not a scorecard") from None


def load_scorecards(runs: list[Path]) -> pd.DataFrame:
    """One row per run and measurement: run_id, scenario, variant, metric (the display name), its
    qualifiers as columns (quantity, statistic, band, stage, phase), value, unit, better, status, n."""
    rows = []
    for run in runs:
        meta, card = run_meta(run), load_scorecard(run)
        for name, m in card.measurements.items():
            rows.append(
                meta
                | {
                    "metric": name,
                    "quantity": m.quantity,
                    "statistic": m.statistic,
                    "band": m.band,
                    "stage": m.stage,
                    "phase": m.phase,
                    "value": m.value,
                    "unit": m.unit,
                    "better": m.better,
                    "status": m.status,
                    "n": m.n,
                    "metric_version": card.metric_version,
                }
            )
    return pd.DataFrame(rows)


def load_runs(runs: list[Path] | list[str]) -> pd.DataFrame:
    """Per-frame rows of many runs in one DataFrame (frames_scored.parquet + run metadata)."""
    runs = find_runs(runs) if runs and not isinstance(runs[0], Path) else runs
    parts = []
    for run in runs:
        meta = run_meta(run)
        f = read_parquet(run / "frames_scored.parquet")
        parts.append(f.assign(**{k: meta[k] for k in ("run_id", "scenario", "variant")}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def write_dataset(runs: list[Path], out_dir: Path) -> tuple[Path, Path]:
    """frames.parquet and scorecards.parquet across the runs (the store's Parquet dataset)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    fp, sp = out_dir / "frames.parquet", out_dir / "scorecards.parquet"
    load_runs(runs).to_parquet(fp, index=False)
    load_scorecards(runs).to_parquet(sp, index=False)
    return fp, sp


def query(sql: str, runs: list[Path]) -> pd.DataFrame:
    """Run one SELECT over the views ``frames`` and ``scorecards`` of these runs (DuckDB, in memory)."""
    return query_tables(sql, {"frames": load_runs(runs), "scorecards": load_scorecards(runs)})


def query_tables(sql: str, tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """Run one SELECT over the named tables (DuckDB, in memory), read-only
    (``results.sweep_query.check_select`` and ``run_locked``)."""
    import duckdb

    check_select(sql)
    con = duckdb.connect(":memory:")
    for name, df in tables.items():
        con.register(name, df)
    return run_locked(con, sql, ", ".join(tables)).df()
