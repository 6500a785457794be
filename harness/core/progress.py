"""Progress on long work: a tqdm bar on stderr (tqdm imported when one is shown)."""

from __future__ import annotations

import sys


class _NoBar:
    def update(self, n: int) -> None: ...
    def close(self) -> None: ...


def progress_bar(total: int, enabled: bool, desc: str):
    """A tqdm bar on stderr, or a silent stand-in."""
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame", file=sys.stderr, dynamic_ncols=True)
