"""The reconfiguration supervisor (paper section 4.6, Figure 5) as a table-driven state machine.

Thresholds MRmax > SRmax > MRmin > SRmin. Medium range runs motion estimation and acquisition
until a confident pose, then tracks; from SRmax the short-range module runs beside it ("overlap")
until both estimates agree and the range passes MRmin; short range alone follows down to SRmin
("contact"). Every threshold has a hysteresis band, so that a range drifting about a threshold does
not chatter, and every transition has its reverse for a departure. The transitions are data: rows
of (state, guard, next state), the first guard that holds wins.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pydantic import Field, model_validator

from algorithms.base import ComponentConfig
from harness.core.estimates import Mode

MR_ACQUIRE, HOLD, MR_TRACK, OVERLAP, SR_TRACK, CONTACT = tuple(Mode)
STATES = tuple(Mode)


class SupervisorConfig(ComponentConfig):
    mr_max_m: float = Field(25.0, gt=0, description="farthest range where stereo gives pose-grade 3D")
    sr_max_m: float = Field(2.5, gt=0, description="short range starts here")
    mr_min_m: float = Field(1.6, gt=0, description="nearest range for medium range")
    sr_min_m: float = Field(0.25, gt=0, description="contact")
    hysteresis: float = Field(0.08, ge=0, lt=1, description="relative band above each threshold for the way back")
    agree_m: float = Field(0.05, gt=0, description="medium and short estimates agree within this ...")
    agree_fraction: float = Field(0.03, ge=0, description="... or this fraction of the range, whichever is larger")
    agree_deg: float = Field(3.0, gt=0)
    agree_frames: int = Field(2, ge=1, description="consecutive agreeing frames before the handover")
    dwell_frames: int = Field(2, ge=1, description="a transition fires after its guard held this many frames in a row")
    overlap_short_sd_deg: float = Field(
        0.0,
        ge=0,
        description="in the overlap the short-range pose is output before medium range's only where its rotation "
        "standard deviation (TargetResult.rot_sd_deg) is at most this (0: whenever there is one)",
    )
    acquire_hints_within_m: float = Field(
        0.0,
        ge=0,
        description="while medium range acquires (no track yet) and the last stereo points' median depth is under "
        "this, the visual target is looked for too and its pose handed to the acquisition as a hypothesis: close "
        "in, a large target overfills the view and its silhouette and creases no longer tell the poses apart, the "
        "dots still do (0: never)",
    )
    short_confirm_inliers: float = Field(
        0.0,
        ge=0,
        le=1,
        description="a short-range pose in a frame where medium range runs but has none stands only where this "
        "share of its stereo points fit it (MediumRange.points_fit; 0: always)",
    )

    @model_validator(mode="after")
    def _ordered(self):
        if not (self.mr_max_m > self.sr_max_m > self.mr_min_m > self.sr_min_m):
            raise ValueError("thresholds must satisfy mr_max_m > sr_max_m > mr_min_m > sr_min_m")
        return self


@dataclass(frozen=True)
class Signals:
    """What the supervisor sees after a frame (estimates only, never the truth)."""

    range_m: float | None  # range to the interface from this frame's output, else a model-free one, else None
    mr_tracking: bool  # the medium-range chain tracks with a pose
    mr_lost: bool  # the medium-range chain gave up its track
    motion_unsafe: bool  # model-free motion above the configured limits
    sr_ok: bool  # the short-range module has a pose
    agreed_frames: int  # consecutive frames in which both agree


Guard = Callable[[Signals, SupervisorConfig], bool]


def _below(name: str) -> Guard:
    return lambda s, c: s.range_m is not None and s.range_m < getattr(c, name)


def _above(name: str) -> Guard:
    return lambda s, c: s.range_m is not None and s.range_m > getattr(c, name) * (1 + c.hysteresis)


GUARDS: dict[str, Guard] = {
    "motion_unsafe": lambda s, c: s.motion_unsafe,
    "motion_safe": lambda s, c: not s.motion_unsafe,
    "mr_tracking": lambda s, c: s.mr_tracking,
    "mr_lost": lambda s, c: s.mr_lost,
    "mr_lost and sr_ok": lambda s, c: s.mr_lost and s.sr_ok,
    "sr_ok, no medium track, range < MRmin": lambda s, c: s.sr_ok and not s.mr_tracking and _below("mr_min_m")(s, c),
    "range < SRmax": _below("sr_max_m"),
    "range > SRmax+h": _above("sr_max_m"),
    "agreed and range < MRmin": lambda s, c: s.agreed_frames >= c.agree_frames and _below("mr_min_m")(s, c),
    "range > MRmin+h": _above("mr_min_m"),
    "range < SRmin": _below("sr_min_m"),
    "range > SRmin+h": _above("sr_min_m"),
    "range > MRmax+h": _above("mr_max_m"),
}

# (state, guard, next state): Figure 5 for the approach, then the reverse for a departure.
TRANSITIONS: tuple[tuple[str, str, str], ...] = (
    (MR_ACQUIRE, "motion_unsafe", HOLD),
    (MR_ACQUIRE, "mr_tracking", MR_TRACK),
    (MR_ACQUIRE, "range < SRmax", OVERLAP),  # no medium pose yet (ambiguous view): short range starts anyway
    (HOLD, "motion_safe", MR_ACQUIRE),
    (MR_TRACK, "mr_lost", MR_ACQUIRE),
    (MR_TRACK, "range < SRmax", OVERLAP),
    (MR_TRACK, "range > MRmax+h", MR_ACQUIRE),
    (OVERLAP, "agreed and range < MRmin", SR_TRACK),
    (OVERLAP, "range > SRmax+h", MR_TRACK),
    (OVERLAP, "mr_lost and sr_ok", SR_TRACK),  # fallback: medium range lost while short range tracks
    (OVERLAP, "sr_ok, no medium track, range < MRmin", SR_TRACK),  # nothing to agree with: short range alone
    (OVERLAP, "mr_lost", MR_ACQUIRE),
    (SR_TRACK, "range < SRmin", CONTACT),
    (SR_TRACK, "range > MRmin+h", OVERLAP),
    (CONTACT, "range > SRmin+h", SR_TRACK),
)


class Supervisor:
    """Holds the state; ``update(signals)`` applies the first matching transition."""

    def __init__(self, config: SupervisorConfig | None = None, initial: str = MR_ACQUIRE):
        self.cfg = config or SupervisorConfig()
        self.state = initial
        self.history: list[tuple[str, str, str]] = []
        self._pending: tuple[str, str, str] | None = None
        self._held = 0

    def update(self, s: Signals) -> str:
        row = next((r for r in TRANSITIONS if r[0] == self.state and GUARDS[r[1]](s, self.cfg)), None)
        self._held = self._held + 1 if row is not None and row == self._pending else 1
        self._pending = row
        if row is not None and self._held >= self.cfg.dwell_frames:  # a dwell time on top of hysteresis
            self.history.append(row)
            self.state = row[2]
            self._pending, self._held = None, 0
        return self.state

    @property
    def runs_medium(self) -> bool:
        return self.state in (MR_ACQUIRE, HOLD, MR_TRACK, OVERLAP)

    @property
    def runs_short(self) -> bool:
        return self.state in (OVERLAP, SR_TRACK, CONTACT)
