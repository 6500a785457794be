"""Rebuildable arrays cached on disk as ``.npz`` files, built once by whichever process gets there first."""

from __future__ import annotations

import io
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from harness.core.checkpoint import mark_static
from harness.core.fileio import atomic_write_bytes

T = TypeVar("T")


def cached_npz(
    path: Path, load: Callable[[Any], T], build: Callable[[], T], arrays: Callable[[T], dict], static: bool = True
) -> T:
    """``load(np.load(path))`` when the cache file is good, else ``build()``, saved atomically.

    Processes that share the cache (a sweep's workers, two runs) build a missing file once: the
    builder holds a file lock beside it, and the others wait and load what it wrote. ``static``:
    the object is tagged with the file's stem (``checkpoint.mark_static``), so that checkpoints
    refer to it by that key instead of holding a copy."""
    from filelock import FileLock

    if (obj := load_npz(path, load)) is not None:
        return mark_static(obj, path.stem) if static else obj
    path.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(path.with_name(path.name + ".lock"))):
        if (obj := load_npz(path, load)) is None:
            obj = build()
            buf = io.BytesIO()
            np.savez(buf, **arrays(obj))
            atomic_write_bytes(path, buf.getvalue())
    return mark_static(obj, path.stem) if static else obj


def load_npz(path: Path, load: Callable[[Any], T]) -> T | None:
    """``load(np.load(path))``, or None when the file is missing or damaged."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            return load(z)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
        return None  # a damaged cache file (a truncated zip included) is rebuilt, never trusted
