"""The results store: run directories (ARCHITECTURE section 6) read into DataFrames, a Parquet
dataset across runs, and a DuckDB catalog over it for SQL."""

from __future__ import annotations

import glob
import json
from pathlib import Path

import pandas as pd

from metrics.scorecard import Scorecard

RUN_SCHEMA_VERSION = 1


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

    cfg = yaml.safe_load((run / "config.yaml").read_text()) or {}
    info = json.loads((run / "run.json").read_text())
    if info.get("schema_version") != RUN_SCHEMA_VERSION:
        raise ValueError(f"{run}: run schema {info.get('schema_version')}, this reader knows {RUN_SCHEMA_VERSION}")
    return {"run_id": run.name, "scenario": cfg.get("scenario"), "variant": (cfg.get("variant") or {}).get("name"),
            "git_commit": info.get("git_commit"), "status": info.get("status"),
            "sequence_hash": info.get("sequence_hash")}  # fmt: skip


def load_scorecard(run: Path) -> Scorecard:
    return Scorecard.from_json((Path(run) / "scorecard.json").read_text())


def load_scorecards(runs: list[Path]) -> pd.DataFrame:
    """One row per run and measurement: run_id, scenario, variant, metric, value, unit, better, status, n."""
    rows = []
    for run in runs:
        meta, card = run_meta(run), load_scorecard(run)
        for name, m in card.measurements.items():
            rows.append(meta | {"metric": name, "value": m.value, "unit": m.unit, "better": m.better,
                                "status": m.status, "n": m.n, "metric_version": card.metric_version})  # fmt: skip
    return pd.DataFrame(rows)


def load_runs(runs: list[Path] | list[str]) -> pd.DataFrame:
    """Per-frame rows of many runs in one DataFrame (frames_scored.parquet + run metadata)."""
    runs = find_runs(runs) if runs and not isinstance(runs[0], Path) else runs
    parts = []
    for run in runs:
        f = pd.read_parquet(run / "frames_scored.parquet")
        meta = run_meta(run)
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
    """Run SQL over the views ``frames`` and ``scorecards`` of these runs (DuckDB, in memory)."""
    import duckdb

    con = duckdb.connect()
    con.register("frames", load_runs(runs))
    con.register("scorecards", load_scorecards(runs))
    return con.execute(sql).df()
