"""The run folder's one owner: its file names, its ``run.json``, its file records and its checks.

<run>/run.json             status, frames_done / frames_total, provenance, and ``files``: the
                           size and sha256 of every other file proxbench wrote here
<run>/config.yaml          the resolved config (scenario, variant, sequence)
<run>/estimates.parquet    one row per frame processed (loop 1)
<run>/timings.parquet      per-frame stage times
<run>/modes.parquet        supervisor mode and status per frame
<run>/checkpoint.pkl       the pipeline's state after the last checkpointed frame (for --resume)
<run>/model.npz            the target's wireframe for reports
<run>/frames_scored.parquet, pose_bands.csv, scorecard.json   loop 2 (re-written by rescore)

Files in the folder that ``files`` does not list are a user's: proxbench never deletes them, and a
folder holding any is never replaced.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from harness.core.errors import UsageError
from harness.core.fileio import DamagedFileError, atomic_write_json, check_hashes, check_sizes, foreign_files

RUN_SCHEMA_VERSION = 2
RUN_KIND = "run"
RUN_JSON = "run.json"
CONFIG = "config.yaml"
ESTIMATES = "estimates.parquet"
TIMINGS = "timings.parquet"
MODES = "modes.parquet"
CHECKPOINT = "checkpoint.pkl"
MODEL = "model.npz"
FRAMES_SCORED = "frames_scored.parquet"
POSE_BANDS = "pose_bands.csv"
SCORECARD = "scorecard.json"
FINISHED = "finished"
LEGACY_FILES = (RUN_JSON, CONFIG, ESTIMATES, TIMINGS, MODES, MODEL, FRAMES_SCORED, POSE_BANDS, SCORECARD)


@dataclass(frozen=True)
class RunPaths:
    root: Path

    def __truediv__(self, name: str) -> Path:
        return self.root / name

    @property
    def estimates(self) -> Path:
        return self.root / ESTIMATES

    @property
    def timings(self) -> Path:
        return self.root / TIMINGS

    @property
    def modes(self) -> Path:
        return self.root / MODES

    @property
    def run_json(self) -> Path:
        return self.root / RUN_JSON

    @property
    def scorecard(self) -> Path:
        return self.root / SCORECARD


def read_run_info(root: Path) -> dict[str, Any]:
    """``run.json`` of a run folder; DamagedFileError when it is unreadable, UsageError when the
    folder is not a proxbench run."""
    p = Path(root) / RUN_JSON
    if not p.is_file():
        raise UsageError(f"{root} is not a proxbench run (no {RUN_JSON})")
    try:
        info = json.loads(p.read_text())
    except (ValueError, UnicodeDecodeError):
        raise DamagedFileError(p, "not valid JSON") from None
    if not isinstance(info, dict):
        raise DamagedFileError(p, "not a JSON object")
    if info.get("schema_version") != RUN_SCHEMA_VERSION:
        raise UsageError(f"{root}: run schema {info.get('schema_version')}, this version reads {RUN_SCHEMA_VERSION}")
    return info


def write_run_info(root: Path, info: dict[str, Any]) -> None:
    """Record every file now in the run (except run.json) and write run.json atomically."""
    from harness.core.fileio import record_files

    info = dict(info, kind=RUN_KIND, schema_version=RUN_SCHEMA_VERSION)
    old = info.get("files") or {}
    files = record_files(root, exclude=(RUN_JSON,))
    # a user's file dropped into the run is not ours to record
    known = {ESTIMATES, TIMINGS, MODES, CHECKPOINT, MODEL, FRAMES_SCORED, POSE_BANDS, SCORECARD, CONFIG}
    info["files"] = {k: v for k, v in files.items() if k in known or k in old}
    atomic_write_json(Path(root) / RUN_JSON, info)


def verify_run(root: Path, full: bool = False) -> dict[str, Any]:
    """Check a run's files against ``run.json`` (sizes; sha256 too when ``full``). Returns the info."""
    info = read_run_info(root)
    files = info.get("files") or {}
    (check_hashes if full else check_sizes)(Path(root), files)
    return info


def is_partial(info: dict[str, Any]) -> bool:
    return info.get("status") != FINISHED or info.get("frames_done") != info.get("frames_total")


def status_text(info: dict[str, Any]) -> str:
    """``finished``, or e.g. ``running, 20 of 60 frames`` for a partial run."""
    s = str(info.get("status"))
    if is_partial(info):
        s += f", {info.get('frames_done')} of {info.get('frames_total')} frames"
    return s


def check_replaceable(root: Path) -> None:
    """Raise UsageError unless ``root`` is absent or a proxbench run holding only its own files."""
    root = Path(root)
    if not root.exists():
        return
    if not root.is_dir():
        raise UsageError(f"{root} exists and is not a folder; choose another --runs folder")
    try:
        info = json.loads((root / RUN_JSON).read_text())
        ours = isinstance(info, dict) and info.get("kind") == RUN_KIND
        legacy = isinstance(info, dict) and info.get("schema_version") == 1 and "sequence" in info
    except (OSError, ValueError, UnicodeDecodeError):
        ours = legacy = False
    if not (ours or legacy):
        raise UsageError(f"{root} exists and is not a proxbench run; proxbench will not replace it (another --runs?)")
    own = LEGACY_FILES if legacy else (RUN_JSON,)  # schema 1 listed no files: its fixed names are its own
    extra = foreign_files(root, info.get("files") or {}, own=own)
    if extra:
        names = ", ".join(extra[:5]) + (" ..." if len(extra) > 5 else "")
        raise UsageError(f"{root} holds files proxbench did not write ({names}); move them or use another --runs")


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one atomic step (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    rc = fn(at_fdcwd, os.fsencode(str(a)), at_fdcwd, os.fsencode(str(b)), rename_exchange)
    return rc == 0


def replace_dir(new: Path, final: Path) -> None:
    """Put the finished folder ``new`` at ``final`` (whose old content was checked replaceable).

    The two are swapped in one atomic step, so that a kill at any moment leaves ``final`` holding
    either the old folder or the new one, whole; the old content (now at ``new``) is removed after.
    Where the file system cannot swap, the old folder is moved aside first and restored by
    ``recover_dir`` if the process dies in between."""
    new, final = Path(new), Path(final)
    if not final.exists():
        os.replace(new, final)
        return
    if _exchange(new, final):
        shutil.rmtree(new)
        return
    aside = final.with_name(f".{final.name}.aside")
    os.replace(final, aside)
    os.replace(new, final)
    shutil.rmtree(aside)


def recover_dir(final: Path) -> None:
    """Undo a swap that died half way (see ``replace_dir``): the old folder goes back in place."""
    final = Path(final)
    aside = final.with_name(f".{final.name}.aside")
    if aside.exists():
        if final.exists():
            shutil.rmtree(aside)
        else:
            os.replace(aside, final)
