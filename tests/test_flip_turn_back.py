"""The flip check's turn back (``medium.flip_turn_back``): the winning half turn's own half turn
that is nearest the tracked pose in rotation and translation together is the one tracked back,
not merely the nearest in rotation (which, on a fresh-seed CI run, lay 1.2 m from the pose)."""

from types import SimpleNamespace

import numpy as np

from algorithms.medium import MediumRange
from harness.core import se3
from harness.core.estimates import PoseResult, SparseCloud, Status

CLOUD = SparseCloud(Status.OK, points_cam_m=np.zeros((5, 3)))


def _medium(turns: list[np.ndarray], tracked: list[np.ndarray]) -> SimpleNamespace:
    """What ``_turned_back`` reads: the half turns, and ICP / polish / score stand-ins."""

    def track(cloud, inits, ms):
        tracked.extend(inits)
        return [PoseResult(status=Status.OK, T_cam_target=T) for T in inits]

    return SimpleNamespace(
        acquirer=SimpleNamespace(half_turns=lambda T_win, points, through_points: turns),
        _flip_track=track,
        _flip_polish=lambda frame, cloud, T0, quick, ms: T0,
        _flip_scores=lambda frame, cloud, poses: [0.5] * len(poses),
    )


def _pose(deg_about_y: float, t_m) -> np.ndarray:
    return se3.make_T(se3.so3_exp(np.radians([0.0, deg_about_y, 0.0])), np.asarray(t_m, float))


def test_the_turn_back_starts_from_the_half_turn_nearest_in_rotation_and_translation():
    T = _pose(0.0, [0.0, 0.0, 7.0])
    far = _pose(8.7, [1.2, 0.0, 7.0])  # nearer in rotation, 1.2 m away
    near = _pose(13.3, [0.1, 0.1, 7.0])
    behind = _pose(170.0, [0.0, 0.0, 7.0])
    tracked: list[np.ndarray] = []
    T_back, score = MediumRange._turned_back(_medium([far, behind, near], tracked), None, CLOUD, T, T, False, {})
    assert len(tracked) == 1 and np.allclose(tracked[0], near)
    assert np.allclose(T_back, near) and score == 0.5


def test_no_turn_back_where_every_turn_is_over_90_deg_from_the_pose():
    T = _pose(0.0, [0.0, 0.0, 7.0])
    tracked: list[np.ndarray] = []
    turns = [_pose(170.0, [0.0, 0.0, 7.0]), _pose(95.0, [0.0, 0.0, 7.0])]
    assert MediumRange._turned_back(_medium(turns, tracked), None, CLOUD, T, T, False, {}) is None
    assert not tracked
