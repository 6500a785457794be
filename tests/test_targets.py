"""Short range: dot detection, identification, robust planar pose, tracking through glints and
occlusions (synthetic images with exactly known dots)."""

import cv2
import numpy as np
import pytest

from algorithms.imageops import to_uint8
from algorithms.target_detect import blobs, identify
from algorithms.targets import DotTracker, DotTrackerConfig
from harness.core import se3
from harness.core.camera import CameraIntrinsics
from harness.core.estimates import Status
from tests.target_images import facing_pose, target_image

INTR = CameraIntrinsics.from_hfov(1024, 768, 40.0)


def errors(T, T_true):
    return 1e3 * np.linalg.norm(T[:3, 3] - T_true[:3, 3]), se3.rotation_angle_deg(T[:3, :3].T @ T_true[:3, :3])


def tracker(model, **over):
    return DotTracker(DotTrackerConfig(**over), model, INTR)


def test_blob_centroids_are_subpixel(radarsat, rng):
    T = facing_pose(radarsat, 0.8, rng)
    img = target_image(radarsat, INTR, T, rng)
    uv, _ = blobs(to_uint8(img, float(img.max())))
    truth, _ = tracker(radarsat).project_dots(T)
    d = np.linalg.norm(uv[:, None] - truth[None], axis=2).min(axis=0)
    assert len(uv) == 8 and d.max() < 0.25


def test_identification_is_invariant_to_blob_order(radarsat, rng):
    T = facing_pose(radarsat, 1.0, rng)
    truth, _ = tracker(radarsat).project_dots(T)
    perm = rng.permutation(8)
    dot, blob = identify(truth[perm], radarsat.visual_target.dots_vt_m[:, :2])
    assert len(dot) == 8 and np.array_equal(perm[blob], dot)


def test_irregular_glints_are_not_dots(rng):
    img = np.zeros((100, 100), np.uint8)
    img[20:24, 10:60] = 250  # a streak
    tri = np.array([[60, 60], [90, 62], [62, 90]], np.int32)
    cv2.fillPoly(img, [tri], 250)  # a triangle is not an ellipse either
    yy, xx = np.mgrid[:100, :100]
    img[(xx - 30) ** 2 + (yy - 80) ** 2 < 36] = 250
    uv, _ = blobs(img)
    assert len(uv) == 1 and np.allclose(uv[0], [30, 80], atol=0.3)


# Tilt of a small planar target is ill-conditioned: sigma ~ (sigma_px / f) * (range / size)^2, about
# 0.15 / 1407 * (1.5 / 0.12)^2 = 0.017 rad = 1 deg at 1.5 m with these synthetic centroids (~0.15 px).
@pytest.mark.parametrize(("range_m", "max_mm", "max_deg"), [(0.3, 1.0, 0.2), (0.7, 3.0, 0.5), (1.5, 10.0, 1.2)])
def test_full_image_acquisition(radarsat, rng, range_m, max_mm, max_deg):
    T = facing_pose(radarsat, range_m, rng)
    r = tracker(radarsat).step(target_image(radarsat, INTR, T, rng), 12, 0.0)
    assert r.ok, r.reason
    et, er = errors(r.T_cam_target, T)
    assert et < max_mm and er < max_deg


@pytest.mark.parametrize("robust", ["ransac", "lmeds"])
def test_two_glints_in_place_of_dots(radarsat, rng, robust):
    """Two dots hidden, a glint beside each inside its search window: the track keeps < 1 deg."""
    T = facing_pose(radarsat, 0.6, rng)
    trk = tracker(radarsat, robust=robust)
    assert trk.step(target_image(radarsat, INTR, T, rng), 12, 0.0).ok
    uv, r_px = trk.project_dots(T)
    glints = [(uv[k, 0] + 2.2 * r_px[k], uv[k, 1] - 1.5 * r_px[k], r_px[k]) for k in (2, 5)]
    r = trk.step(target_image(radarsat, INTR, T, rng, hide=(2, 5), glints=glints), 12, 0.1)
    assert r.ok, r.reason
    assert errors(r.T_cam_target, T)[1] < 1.0
    assert r.inlier_fraction <= 6 / 8 + 1e-9  # the glints were found and rejected


def test_track_continues_with_three_dots_occluded(radarsat, rng):
    T = facing_pose(radarsat, 0.5, rng)
    trk = tracker(radarsat)
    assert trk.step(target_image(radarsat, INTR, T, rng), 12, 0.0).ok
    for k in range(1, 6):
        r = trk.step(target_image(radarsat, INTR, T, rng, hide=(0, 4, 7)), 12, 0.1 * k)
        assert r.ok and r.n_dots == 5
        et, er = errors(r.T_cam_target, T)
        assert et < 2.0 and er < 0.5


def test_blank_and_lost_frames(radarsat, rng):
    trk = tracker(radarsat)
    blank = np.zeros((768, 1024), np.uint16)
    r = trk.step(blank, 12, 0.0)
    assert r.status is Status.NO_ESTIMATE and "blank" in r.reason
    T = facing_pose(radarsat, 0.5, rng)
    img = target_image(radarsat, INTR, T, rng, hide=tuple(range(5)))  # only 3 dots
    r = trk.step(img, 12, 0.1)
    assert r.status is Status.NO_ESTIMATE and "dots" in r.reason
