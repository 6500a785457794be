"""The Scorecard of a run: named measurements with unit, better direction and status.

A measurement that could not be made for lack of estimates is ``failed``; one that does not apply
(a band the run never entered, a handover that is not part of the scenario) is ``not_applicable``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np

METRIC_VERSION = 1
# a measurement's status (a value, none for lack of estimates, or a metric that does not apply)
OK, FAILED, NOT_APPLICABLE = "ok", "failed", "not_applicable"


@dataclass(frozen=True)
class Key:
    """What a measurement is: the quantity, and its qualifiers as fields. ``name`` composes the
    display name (``t_err_m.p50[20-10 m]``) from them; nothing parses a name back into fields."""

    quantity: str  # e.g. "t_err_m", "availability", "latency"
    statistic: str = ""  # e.g. "p50", "mean", "rmse"
    band: str = ""  # a range band, e.g. "20-10 m"
    stage: str = ""  # a pipeline stage, e.g. "total", "medium.stereo"
    phase: str = ""  # a supervisor phase, e.g. "medium", "short"

    @property
    def name(self) -> str:
        q = self.band or self.stage or self.phase
        return self.quantity + (f".{self.statistic}" if self.statistic else "") + (f"[{q}]" if q else "")


@dataclass(frozen=True)
class Measurement:
    value: float | None
    unit: str
    better: str  # "lower", "higher" or "none" (informative)
    status: str = OK  # OK | FAILED | NOT_APPLICABLE
    n: int = 0  # samples behind the value
    quantity: str = ""
    statistic: str = ""
    band: str = ""
    stage: str = ""
    phase: str = ""


@dataclass
class Scorecard:
    run_id: str
    metric_version: int = METRIC_VERSION
    inputs: dict = field(default_factory=dict)  # hashes of what was scored
    measurements: dict[str, Measurement] = field(default_factory=dict)
    run: dict = field(default_factory=dict)  # the run's status, frames_done, frames_total when scored

    def add(self, key: Key | str, value, unit: str, better: str, n: int = 0, status: str | None = None) -> None:
        """Record a measurement; ``key`` is a Key, or a plain quantity name without qualifiers."""
        key = key if isinstance(key, Key) else Key(key)
        v = None if value is None or (isinstance(value, float) and not np.isfinite(value)) else float(value)
        st = status or (OK if v is not None else FAILED)
        self.measurements[key.name] = Measurement(v, unit, better, st, int(n), **asdict(key))

    def na(self, key: Key | str, unit: str, better: str) -> None:
        key = key if isinstance(key, Key) else Key(key)
        self.measurements[key.name] = Measurement(None, unit, better, NOT_APPLICABLE, 0, **asdict(key))

    @property
    def complete(self) -> bool:
        """True unless the run was scored before it finished (no record: an older, complete run)."""
        r = self.run
        return not r or (r.get("status") == "finished" and r.get("frames_done") == r.get("frames_total"))

    def completeness(self) -> str:
        r = self.run
        if self.complete:
            return "finished"
        return f"{r.get('status')}, {r.get('frames_done')} of {r.get('frames_total')} frames"

    def value(self, name: str) -> float | None:
        return self.measurements[name].value

    def to_json(self) -> str:
        d = {
            "run_id": self.run_id,
            "metric_version": self.metric_version,
            "inputs": self.inputs,
            "run": self.run,
            "measurements": {k: asdict(m) for k, m in sorted(self.measurements.items())},
        }
        return json.dumps(d, indent=1, sort_keys=False)

    @classmethod
    def from_json(cls, text: str) -> Scorecard:
        d = json.loads(text)
        sc = cls(d["run_id"], d["metric_version"], d.get("inputs", {}), run=d.get("run") or {})
        sc.measurements = {k: Measurement(**m) for k, m in d["measurements"].items()}
        return sc
