"""Crease verification: the model's visible creases at a pose against an image's edges. On an image
drawn from the creases at the true pose, the true pose scores best and its half turns far worse."""

import cv2
import numpy as np

from algorithms.edge_verification import EdgeScorer
from harness.core import se3
from harness.core.camera import CameraIntrinsics

INTR = CameraIntrinsics.from_hfov(640, 480, 40.0)


def crease_image(scorer: EdgeScorer, T: np.ndarray) -> np.ndarray:
    """A 12-bit image with the visible crease samples at T drawn as 2 px dots (what the creases'
    edges in a rendered image approximate)."""
    img = np.zeros((INTR.height_px, INTR.width_px), np.uint16)
    p = se3.transform_points(T, scorer.points)
    eye = se3.invert(T)[:3, 3]
    facing = np.any(np.einsum("nkj,nj->nk", scorer.normals, eye - scorer.points) > 0, axis=1)
    for u, v in np.round(INTR.project(p[facing & (p[:, 2] > 0.05)])).astype(int):
        cv2.circle(img, (int(u), int(v)), 1, 4095, -1)
    return img


def test_the_true_pose_beats_its_half_turns(radarsat, rng):
    scorer = EdgeScorer(radarsat, INTR)
    assert len(scorer.points) > 1000 and scorer.normals.shape == (len(scorer.points), 2, 3)
    R = se3.so3_exp(rng.normal(size=3) * 0.3) @ np.diag([1.0, -1.0, -1.0])
    T = se3.make_T(R, np.array([0.1, -0.2, 12.0]))
    dist = scorer.distance_map(crease_image(scorer, T))
    at_truth = scorer.chamfer_px(T, dist)
    assert at_truth < 1.5
    c = radarsat.surface_points_m.mean(axis=0)
    for axis in np.eye(3):  # the half turns about the model's axes through its centre
        Rh = 2 * np.outer(axis, axis) - np.eye(3)
        T_turn = T @ se3.make_T(Rh, c - Rh @ c)
        assert scorer.chamfer_px(T_turn, dist) > at_truth + 1.0
        assert scorer.score(T_turn, dist) < scorer.score(T, dist)
    # nothing in view: the cap
    assert scorer.chamfer_px(se3.make_T(np.eye(3), np.array([0.0, 0.0, -5.0])), dist) == scorer.tau_px


def test_shifted_chamfer_matches_one_pose_at_a_time(radarsat, rng):
    """The slide's batched chamfer against ``chamfer_px`` pose by pose, on seeded random poses and
    lines of shifts long enough to turn faces towards and away from the camera."""
    scorer = EdgeScorer(radarsat, INTR)
    dist = scorer.distance_map(crease_image(scorer, se3.make_T(np.diag([1.0, -1.0, -1.0]), np.array([0, 0, 6.0]))))
    mixed = 0
    for _ in range(6):
        R = se3.so3_exp(rng.normal(size=3))
        T = se3.make_T(R, np.array([*rng.normal(0.0, 0.5, 2), rng.uniform(1.5, 15.0)]))
        d = rng.normal(size=3)
        shifts = np.linspace(-1.0, 1.0, 21)[:, None] * (rng.uniform(0.05, 3.0) * d / np.linalg.norm(d))
        batched = scorer.chamfer_shifted_px(T, shifts, dist)
        one_by_one = []
        for s in shifts:
            Ts = T.copy()
            Ts[:3, 3] += s
            one_by_one.append(scorer.chamfer_px(Ts, dist))
        np.testing.assert_allclose(batched, one_by_one, rtol=1e-5, atol=1e-5)
        eyes = -((T[:3, 3][None] + shifts) @ R)
        f = scorer._facing_along(eyes)
        mixed += int(np.sum(f.any(axis=0) & ~f.all(axis=0)))
    assert mixed > 0  # some samples turned towards or away from the camera along a line


def test_the_log_view_table_gives_the_reference_bytes(rng):
    """The lookup table is the reference's float64 expression evaluated once per DN: the same
    uint8 view for every integer image, at any bit depth and knee, values above full scale too."""
    from algorithms.edge_verification import log_view, log_view_reference

    for bit_depth, knee in ((8, 4.0), (12, 8.0), (12, 2.5), (16, 30.0)):
        img = rng.integers(0, 1 << 16, size=(97, 131), dtype=np.uint16)
        img[0, :5] = (0, 1, (1 << bit_depth) - 1, min(1 << bit_depth, 65535), 65535)
        assert np.array_equal(log_view(img, bit_depth, knee), log_view_reference(img, bit_depth, knee))
        small = rng.integers(0, 256, size=(31, 17), dtype=np.uint8)
        assert np.array_equal(log_view(small, bit_depth, knee), log_view_reference(small, bit_depth, knee))
    floats = rng.uniform(0, 5000, size=(20, 30))  # not integers: the reference's own path
    assert np.array_equal(log_view(floats, 12, 8.0), log_view_reference(floats, 12, 8.0))
