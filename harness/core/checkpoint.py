"""Checkpoints of a running pipeline: its mutable state, without the large structures it was built
with (the model, its closest-point grid, the acquisition templates).

Those structures are built deterministically from (variant, rig, model) and carry a key
(``mark_static``). ``dumps`` writes a reference in their place; ``loads`` takes them from a freshly
built pipeline of the same variant, so that a checkpoint is a few MB instead of a hundred, and
resuming from it gives the same state as never having stopped (a test checks this).
"""

from __future__ import annotations

import io
import pickle
from typing import Any

STATIC_ATTR = "_static_key"


def mark_static(obj: Any, key: str) -> Any:
    """Tag an immutable, rebuildable object so that checkpoints refer to it by ``key``."""
    object.__setattr__(obj, STATIC_ATTR, key)
    return obj


def _key(obj: Any) -> str | None:
    d = getattr(obj, "__dict__", None)
    return d.get(STATIC_ATTR) if isinstance(d, dict) else None


class _Pickler(pickle.Pickler):
    def __init__(self, f, found: dict[str, Any] | None = None):
        super().__init__(f, protocol=5)
        self.found = found

    def persistent_id(self, obj: Any) -> str | None:
        k = _key(obj)
        if k is not None and self.found is not None:
            self.found.setdefault(k, obj)
        return k


class _Unpickler(pickle.Unpickler):
    def __init__(self, f, statics: dict[str, Any]):
        super().__init__(f)
        self.statics = statics

    def persistent_load(self, pid: str) -> Any:
        if pid not in self.statics:
            raise pickle.UnpicklingError(f"the checkpoint needs '{pid}', which the rebuilt pipeline does not have")
        return self.statics[pid]


def dumps(obj: Any) -> bytes:
    buf = io.BytesIO()
    _Pickler(buf).dump(obj)
    return buf.getvalue()


def statics_of(obj: Any) -> dict[str, Any]:
    """The marked structures reachable from ``obj`` (a freshly built pipeline), by key."""
    found: dict[str, Any] = {}
    _Pickler(io.BytesIO(), found).dump(obj)
    return found


def loads(data: bytes, fresh: Any) -> Any:
    """The checkpointed object, its static structures taken from ``fresh``."""
    return _Unpickler(io.BytesIO(data), statics_of(fresh)).load()
