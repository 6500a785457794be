"""The trajectory's clearance check: batched segment tests equal the one-ray reference, and a camera
that comes too close, starts inside or passes through the target is caught at its first frame, also
where a move crosses the target between two frames outside its bounding sphere."""

from types import SimpleNamespace

import numpy as np
import pytest

from harness.core import se3
from harness.core.geometry import ray_hits_triangles, segments_hit_triangles
from scenarios.scenario import ScenarioError, check_clearance


def _cube(half_m: float = 0.5) -> np.ndarray:
    """The triangles (12, 3, 3) of an axis-aligned cube centred on the origin."""
    c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * half_m
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return np.array([c[list(t)] for a, b, cc, d in quads for t in ((a, b, cc), (a, cc, d))])


def test_segments_equal_the_one_ray_reference(rng):
    tris = _cube()
    a = rng.uniform(-1.5, 1.5, (200, 3))
    b = a + rng.normal(0.0, 0.8, (200, 3))
    ref = [ray_hits_triangles(p, q - p, tris, 1.0) for p, q in zip(a, b, strict=True)]
    got = segments_hit_triangles(a, b, tris)
    assert got.tolist() == ref and 20 < sum(ref) < 180


def _scenario(path_m: np.ndarray):
    """A duck-typed scenario: the left camera at each point of ``path_m`` (target frame), the
    right camera 0.1 m along its x."""
    T = [se3.make_T(np.eye(3), p) for p in path_m]
    model = SimpleNamespace(triangles_m=_cube(), bounding_radius_m=float(np.sqrt(3) * 0.5))
    rig = SimpleNamespace(T_left_right=se3.make_T(np.eye(3), np.array([0.1, 0.0, 0.0])))
    return SimpleNamespace(
        model=model, rig=rig, n_frames=len(T), T_target_left=lambda i: T[i], t_s=0.5 * np.arange(len(T))
    )


@pytest.mark.parametrize(
    ("path", "message", "frame"),
    [
        ([[0, 0, -5], [0, 0, -3], [0, 0, -1]], None, None),
        ([[0, 0, -5], [0, 0, -1], [0, 0, -0.52]], "comes within", 2),
        ([[0, 0, -5], [0, 0, -0.8], [0, 0, 0.8]], "passes through", 2),
        ([[0, 0, -5], [0, 0, -1], [0, 0, 1]], "passes through", 2),  # both ends outside the bounding sphere
        ([[0, 0, -0.52], [0, 0, -3]], "comes within", 0),
    ],
)
def test_the_first_frame_that_fails_is_named(path, message, frame):
    sc = _scenario(np.array(path, float))
    if message is None:
        check_clearance(sc, min_clearance_m=0.05)
        return
    with pytest.raises(ScenarioError, match=rf"{message}.*\(frame {frame}\)"):
        check_clearance(sc, min_clearance_m=0.05)


def test_a_camera_inside_with_room_to_spare_is_caught():
    sc = _scenario(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -3.0]]))
    sc.model.triangles_m = _cube(2.0)
    sc.model.bounding_radius_m = float(np.sqrt(3) * 2.0)
    with pytest.raises(ScenarioError, match=r"starts inside.*\(frame 0\)"):
        check_clearance(sc, min_clearance_m=0.05)
