"""``proxbench sweep run``: the samples of a sweep plan on Dask distributed.

Each task is one sample: prepare (validate), render through the shared content-addressed cache,
run, score, then swap its run folder ``OUT/samples/<sample_id>`` in atomically; it returns the
path. A rerun skips every sample whose folder is a finished run that verifies; damaged or partial
ones run again. An exception is retried (Dask ``retries``) and then recorded as ``crashed`` with
its error; an algorithm failure (lost track, no estimate) is a result, never retried.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path

import pandas as pd

RETRIES = 2


def sample_done(root: Path) -> bool:
    """A finished run whose files all verify (sha256)."""
    from harness.core.fileio import DamagedFileError
    from harness.core.rundir import verify_run

    if not (root / "run.json").is_file() or not (root / "scorecard.json").is_file():
        return False
    try:
        return verify_run(root, full=True).get("status") == "finished"
    except (DamagedFileError, ValueError):
        return False


def run_sample(row: dict, out: str, cache: str, threads: int | None = 1) -> str:
    """One sample into ``out/samples/<sample_id>`` (a Dask task; runs in a worker process)."""
    from harness.core.rundir import replace_dir
    from harness.experiment import prepare_entry, run_entry

    final = Path(out) / "samples" / row["sample_id"]
    staging = final.with_name(f".{final.name}.staging-{os.getpid()}")
    if staging.exists():
        shutil.rmtree(staging)
    entry = prepare_entry(row["scenario"], json.loads(row["overrides"]), row["variant"], Path(cache))
    extra = {"sweep_sample": row["sample_id"]}
    run_entry(entry, staging, Path(cache), progress=False, threads=threads, config_extra=extra)
    replace_dir(staging, final)
    return str(final)


def task_key(row: dict, code: str) -> str:
    """The Dask key of a sample: a hash of its resolved scenario, variant and seed (the sample id)
    and of the code version, so another code version never reuses a result held by a scheduler."""
    from harness.core.provenance import content_hash

    return f"sample-{row['sample_id']}-{content_hash({'sample': row['sample_id'], 'code': code})[:12]}"


def start_client(scheduler: str, workers: int | None):
    """A Dask client: a LocalCluster of processes on loopback (``local``), or an existing scheduler."""
    from dask.distributed import Client, LocalCluster

    if scheduler != "local":
        return Client(scheduler), None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,  # one task at a time per worker process; its Dr.Jit threads: run_sweep's threads
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
    )
    return Client(cluster), cluster


def clear_staging(samples: Path) -> None:
    """Remove the hidden staging folders of tasks that died (a killed worker's); ours by name."""
    for p in samples.glob(".*.staging-*"):
        shutil.rmtree(p, ignore_errors=True)


def run_sweep(
    table: pd.DataFrame,
    out: Path,
    cache: Path,
    scheduler: str = "local",
    workers: int | None = None,
    threads: int = 1,
) -> pd.DataFrame:
    """Run every valid, unfinished sample (``threads`` Dr.Jit threads each); returns the results
    table (one row per sample)."""
    samples = out / "samples"
    samples.mkdir(parents=True, exist_ok=True)
    clear_staging(samples)
    todo = [r for r in table.to_dict("records") if r["status"] == "valid" and not sample_done(samples / r["sample_id"])]
    log(f"sweep: {len(table)} samples, {len(todo)} to run, {len(table) - len(todo)} done or invalid")
    outcome: dict[str, tuple[str, str]] = {}
    if todo:
        client, cluster = start_client(scheduler, workers)
        log(f"sweep: Dask dashboard {client.dashboard_link}")
        try:
            outcome = _submit_all(client, todo, out, cache, threads)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    clear_staging(samples)
    return results_table(table, samples, outcome)


def _submit_all(client, todo: list[dict], out: Path, cache: Path, threads: int) -> dict[str, tuple[str, str]]:
    from dask.distributed import as_completed

    from harness.core.provenance import git_commit

    code = git_commit() or "unknown"
    t0 = time.perf_counter()
    futures = {
        client.submit(
            run_sample, r, str(out), str(cache), threads, key=task_key(r, code), retries=RETRIES, pure=False
        ): r["sample_id"]
        for r in todo
    }
    outcome = {}
    for k, fut in enumerate(as_completed(futures), 1):
        sid = futures[fut]
        if fut.status == "finished":
            outcome[sid] = ("finished", "")
        else:
            outcome[sid] = ("crashed", " ".join(str(fut.exception()).split())[:300])
        log(f"  [{k}/{len(todo)}] {sid}: {outcome[sid][0]} ({time.perf_counter() - t0:.0f} s)")
    return outcome


def log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def results_table(table: pd.DataFrame, samples: Path, outcome: dict) -> pd.DataFrame:
    """The plan with each sample's status, run folder and every scorecard measurement as a column
    (its status as ``status.<name>``)."""
    from results.store import load_scorecard
    from results.sweep import STATUS_PREFIX

    rows = []
    for r in table.to_dict("records"):
        sid = r["sample_id"]
        root = samples / sid
        status, error = outcome.get(sid, ("invalid", r["reason"]) if r["status"] == "invalid" else ("", ""))
        if r["status"] == "valid" and sample_done(root):
            status = "finished"
            ms = load_scorecard(root).measurements
            r |= {m: v.value for m, v in ms.items()} | {STATUS_PREFIX + m: v.status for m, v in ms.items()}
        elif r["status"] == "valid" and not status:
            status = "missing"
        rows.append(r | {"result": status, "error": error, "run": str(root) if status == "finished" else ""})
    return pd.DataFrame(rows)


def frames_table(results: pd.DataFrame) -> pd.DataFrame:
    """The per-frame rows (frames_scored.parquet) of every finished sample, with its sample_id."""
    from harness.core.fileio import read_parquet

    parts = [
        read_parquet(Path(r["run"]) / "frames_scored.parquet").assign(sample_id=r["sample_id"])
        for r in results[results["result"] == "finished"].to_dict("records")
    ]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["sample_id"])
