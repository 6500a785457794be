"""The supervisor's transition table: every transition, hysteresis, handover only after agreement."""

import itertools

import pytest
from pydantic import ValidationError

from algorithms.supervisor import (
    CONTACT,
    HOLD,
    MR_ACQUIRE,
    MR_TRACK,
    OVERLAP,
    SR_TRACK,
    TRANSITIONS,
    Signals,
    Supervisor,
    SupervisorConfig,
)

CFG = SupervisorConfig(mr_max_m=25, sr_max_m=2.5, mr_min_m=1.6, sr_min_m=0.25, hysteresis=0.08, dwell_frames=1)


def sig(range_m=None, mr_tracking=False, mr_lost=False, motion_unsafe=False, sr_ok=False, agreed=0):
    return Signals(range_m, mr_tracking, mr_lost, motion_unsafe, sr_ok, agreed)


# (from, signals, expected next): one row per transition of the table, and rows where nothing fires
CASES = [
    (MR_ACQUIRE, sig(motion_unsafe=True), HOLD),
    (MR_ACQUIRE, sig(range_m=15, mr_tracking=True), MR_TRACK),
    (MR_ACQUIRE, sig(), MR_ACQUIRE),
    (MR_ACQUIRE, sig(range_m=2.3), OVERLAP),
    (HOLD, sig(motion_unsafe=False), MR_ACQUIRE),
    (HOLD, sig(motion_unsafe=True), HOLD),
    (MR_TRACK, sig(range_m=10, mr_lost=True), MR_ACQUIRE),
    (MR_TRACK, sig(range_m=2.4, mr_tracking=True), OVERLAP),
    (MR_TRACK, sig(range_m=27.5, mr_tracking=True), MR_ACQUIRE),
    (MR_TRACK, sig(range_m=10, mr_tracking=True), MR_TRACK),
    (OVERLAP, sig(range_m=1.5, mr_tracking=True, sr_ok=True, agreed=2), SR_TRACK),
    (OVERLAP, sig(range_m=1.5, mr_tracking=True, sr_ok=True, agreed=1), OVERLAP),  # not agreed long enough
    (OVERLAP, sig(range_m=2.0, mr_tracking=True, sr_ok=True, agreed=5), OVERLAP),  # agreed, not yet at MRmin
    (OVERLAP, sig(range_m=2.8, mr_tracking=True), MR_TRACK),
    (OVERLAP, sig(range_m=2.0, mr_lost=True), MR_ACQUIRE),
    (OVERLAP, sig(range_m=2.0, mr_lost=True, sr_ok=True), SR_TRACK),
    (OVERLAP, sig(range_m=1.5, sr_ok=True), SR_TRACK),
    (OVERLAP, sig(range_m=2.0, sr_ok=True), OVERLAP),
    (SR_TRACK, sig(range_m=0.2, sr_ok=True), CONTACT),
    (SR_TRACK, sig(range_m=1.8, sr_ok=True), OVERLAP),
    (SR_TRACK, sig(range_m=1.0, sr_ok=True), SR_TRACK),
    (SR_TRACK, sig(range_m=None), SR_TRACK),  # no estimate: no reconfiguration
    (CONTACT, sig(range_m=0.3, sr_ok=True), SR_TRACK),
    (CONTACT, sig(range_m=0.26, sr_ok=True), CONTACT),  # inside the hysteresis band
]


@pytest.mark.parametrize(("state", "signals", "expected"), CASES)
def test_transition(state, signals, expected):
    sup = Supervisor(CFG, initial=state)
    assert sup.update(signals) == expected


def test_every_table_row_is_exercised():
    fired = set()
    for state, signals, _ in CASES:
        sup = Supervisor(CFG, initial=state)
        sup.update(signals)
        fired |= set(sup.history)
    assert fired == set(TRANSITIONS)


@pytest.mark.parametrize("threshold", ["sr_max_m", "mr_min_m", "sr_min_m"])
def test_no_chatter_when_range_oscillates_about_a_threshold(threshold, rng):
    """A range drifting +-5 % about a threshold changes the state at most once."""
    start = {"sr_max_m": MR_TRACK, "mr_min_m": OVERLAP, "sr_min_m": SR_TRACK}[threshold]
    sup = Supervisor(CFG, initial=start)
    x = getattr(CFG, threshold)
    states = []
    for k in range(200):
        r = x * (1 + 0.05 * ((-1) ** k) * rng.random())
        states.append(sup.update(sig(range_m=r, mr_tracking=True, sr_ok=True, agreed=10)))
    changes = sum(a != b for a, b in itertools.pairwise(states))
    assert changes <= 1


def test_full_approach_and_departure_sequence():
    sup = Supervisor(CFG)
    seen = [sup.state]
    for r in [22, 20, 15, 10, 5, 3, 2.4, 2.0, 1.7, 1.5, 1.0, 0.5, 0.3, 0.24, 0.2]:
        seen.append(sup.update(sig(range_m=r, mr_tracking=True, sr_ok=True, agreed=3)))
    assert [s for i, s in enumerate(seen) if i == 0 or s != seen[i - 1]] == [
        MR_ACQUIRE,
        MR_TRACK,
        OVERLAP,
        SR_TRACK,
        CONTACT,
    ]
    for r in [0.3, 0.5, 1.0, 1.8, 2.8, 5.0]:
        seen.append(sup.update(sig(range_m=r, mr_tracking=True, sr_ok=True, agreed=3)))
    assert seen[-1] == MR_TRACK


def test_thresholds_must_be_ordered():
    with pytest.raises(ValidationError, match="mr_max_m > sr_max_m"):
        SupervisorConfig(mr_max_m=20, sr_max_m=1.0, mr_min_m=1.5, sr_min_m=0.2)


def test_dwell_time_needs_the_guard_twice_in_a_row():
    sup = Supervisor(CFG.model_copy(update={"dwell_frames": 2}), initial=MR_TRACK)
    assert sup.update(sig(range_m=2.4, mr_tracking=True)) == MR_TRACK  # once: not yet
    assert sup.update(sig(range_m=2.6, mr_tracking=True)) == MR_TRACK  # the guard broke: start again
    assert sup.update(sig(range_m=2.4, mr_tracking=True)) == MR_TRACK
    assert sup.update(sig(range_m=2.3, mr_tracking=True)) == OVERLAP


def test_a_one_frame_outlier_range_does_not_reconfigure():
    sup = Supervisor(CFG.model_copy(update={"dwell_frames": 2}), initial=OVERLAP)
    states = [sup.update(sig(range_m=r, mr_tracking=True, sr_ok=True)) for r in (2.0, 2.9, 2.0, 1.9, 3.0, 1.8)]
    assert set(states) == {OVERLAP}
