"""SQL over sweep folders with DuckDB alone: the tables ``samples`` (each sweep's results.parquet)
and ``frames`` (its frames.parquet), with a ``sweep`` column naming the sweep. Nothing here imports
pandas, so the command answers in a fraction of a second.

Read-only: anything but a single SELECT is refused, and once the tables are loaded DuckDB's external
access is switched off and locked, so ``COPY``, ``ATTACH``, ``read_csv`` and friends cannot touch a
file."""

from __future__ import annotations

import json
from pathlib import Path

from harness.core.errors import UsageError
from harness.core.fileio import DamagedFileError

SWEEP_JSON, RESULTS, FRAMES = "sweep.json", "results.parquet", "frames.parquet"


class QueryError(UsageError):
    """SQL that the store refuses or DuckDB cannot run."""


def check_select(sql: str) -> None:
    """QueryError unless ``sql`` is exactly one SELECT statement."""
    import duckdb

    try:
        statements = duckdb.extract_statements(sql)
    except duckdb.Error as e:
        raise QueryError(f"query: {' '.join(str(e).split())}") from None
    kinds = [st.type.name for st in statements]
    if kinds != ["SELECT"]:
        got = ", ".join(kinds) or "nothing"
        raise QueryError(f"query: one SELECT statement only, read-only over the runs (got {got})")


def run_locked(con, sql: str, views: str):
    """Lock the connection's external access, then run the SELECT."""
    import duckdb

    con.execute("SET enable_external_access = false")
    con.execute("SET lock_configuration = true")
    try:
        return con.sql(sql)
    except duckdb.PermissionException:
        raise QueryError(f"query: reads only the views {views} (no files, no other databases)") from None
    except duckdb.Error as e:
        raise QueryError(f"query: {' '.join(str(e).split())[:300]}") from None


def _union(parts: list[tuple[str, Path]]) -> str:
    sel = [f"SELECT *, '{name}' AS sweep FROM read_parquet('{path}')" for name, path in parts]
    return " UNION ALL BY NAME ".join(sel)


def query_sweeps(sql: str, folders: list[Path]):
    """The relation of one SELECT over the sweeps' ``samples`` and ``frames``."""
    import duckdb

    check_select(sql)
    samples, frames = [], []
    for f in folders:
        f = Path(f)
        if not (f / RESULTS).is_file():
            raise UsageError(f"sweep: {f} has no {RESULTS} yet (`proxbench sweep run` writes it, also when resumed)")
        try:
            name = json.loads((f / SWEEP_JSON).read_text())["spec"]["name"]
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            raise DamagedFileError(f / SWEEP_JSON, "not a sweep description") from None
        samples.append((name.replace("'", "''"), (f / RESULTS).resolve()))
        if (f / FRAMES).is_file():
            frames.append((name.replace("'", "''"), (f / FRAMES).resolve()))
    con = duckdb.connect(":memory:")
    try:
        con.execute(f"CREATE TABLE samples AS {_union(samples)}")
        if frames:
            con.execute(f"CREATE TABLE frames AS {_union(frames)}")
        else:
            con.execute("CREATE TABLE frames (sample_id VARCHAR, sweep VARCHAR)")
    except duckdb.Error as e:
        raise DamagedFileError(folders[0], f"unreadable sweep tables ({' '.join(str(e).split())[:200]})") from None
    return run_locked(con, sql, "samples, frames")
