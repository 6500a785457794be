"""The machine's own counters for the benchmarks: how much CPU time the hypervisor gave elsewhere.

A timing taken while the host runs another guest on this one's cores is not a figure: on the 2-core
AMD EPYC of 2026-12-21 four `make demo` runs in a row took 25.4, 20.0, 18.3 and 19.0 s, with 25, 7,
3 and 4 % of the CPU time stolen (``/proc/stat``'s steal counter)."""

from __future__ import annotations

from pathlib import Path


def cpu_ticks() -> list[int] | None:
    """The machine's CPU time counters (``/proc/stat``'s first line), None off Linux."""
    try:
        return [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None


def steal_fraction(a: list[int] | None, b: list[int] | None) -> float:
    """Share of the CPU time between two readings that the hypervisor gave to other guests
    (steal, the 8th counter): a pass with steal is timed on a machine shared with something else."""
    if a is None or b is None or len(a) < 8:
        return float("nan")
    d = [y - x for x, y in zip(a, b, strict=False)]
    return d[7] / max(sum(d[:8]), 1)
