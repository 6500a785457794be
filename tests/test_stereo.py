"""Sparse stereo on synthetic pairs with known disparity, adaptive point count, degenerate frames."""

import cv2
import numpy as np
import pytest

from algorithms.base import STEREO
from algorithms.components import build
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.estimates import Status
from harness.core.registry import UnknownNameError
from harness.core.types import StereoFrame

W, H = 640, 480


def rig(baseline_m=0.4):
    return StereoRig.parallel(CameraIntrinsics.from_hfov(W, H, 40.0), baseline_m)


def textured_pair(rng, disparity_px: float, bit_depth=12):
    """A fronto-parallel textured plane filling the middle of the image (black around it)."""
    tex = cv2.GaussianBlur(rng.random((H, W)).astype(np.float32), (0, 0), 2.0)
    tex = (tex - tex.min()) / (tex.max() - tex.min())
    tex[:, : W // 5] = 0
    tex[:, -W // 5 :] = 0
    xs, ys = np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32))
    right = cv2.remap(tex, xs + disparity_px, ys, cv2.INTER_CUBIC, borderValue=0)
    full = 2**bit_depth - 1
    noise = rng.normal(0, 2.0, (2, H, W))
    L = np.clip(tex * 0.8 * full + noise[0], 0, full).astype(np.uint16)
    R = np.clip(right * 0.8 * full + noise[1], 0, full).astype(np.uint16)
    return StereoFrame(0, 0.0, L, R, 5.0, bit_depth)


@pytest.mark.parametrize(("name", "median_tol"), [("edges", 0.003), ("sgbm", 0.01)])  # SGBM: 1/16 px steps, locking
def test_depth_of_a_plane(name, median_tol, rng):
    r = rig()
    d = 40.37
    z_true = r.left.fx_px * r.baseline_m / d
    st = build(STEREO, name, {"n_points": 1500}, rig=r)
    c = st.compute(textured_pair(rng, d))
    assert c.ok, c.reason
    assert 500 <= len(c) <= 1500
    z = c.points_cam_m[:, 2]
    assert abs(np.median(z) - z_true) / z_true < median_tol
    assert np.mean(np.abs(z - z_true) / z_true < 0.02) > 0.95
    # pixels are consistent with the 3D points
    assert np.allclose(r.left.project(c.points_cam_m), c.uv_left)
    assert np.allclose(c.uv_left[:, 0] - c.uv_right[:, 0], r.left.fx_px * r.baseline_m / z)


def test_threshold_control_tracks_the_wanted_count(rng):
    st = build(STEREO, "edges", {"n_points": 300}, rig=rig())
    frame = textured_pair(rng, 25.0)
    counts = [len(st.compute(frame)) for _ in range(6)]
    assert counts[-1] == 300  # the control law leaves enough matches to pick N from
    assert st.high > st.cfg.canny_high  # with far more edges than needed it raised the threshold


@pytest.mark.parametrize("name", ["edges", "sgbm"])
@pytest.mark.parametrize("case", ["blank", "saturated", "tiny"])
def test_degenerate_frames_give_no_estimate(name, case, rng):
    full = 4095
    if case == "blank":
        L = R = np.zeros((H, W), np.uint16)
    elif case == "saturated":
        L = R = np.full((H, W), full, np.uint16)
    else:  # the target is a few pixels: out of view but for a speck
        L = np.zeros((H, W), np.uint16)
        L[200:203, 300:303] = 3000
        R = L.copy()
    c = build(STEREO, name, rig=rig()).compute(StereoFrame(0, 0.0, L, R, 5.0, 12))
    assert c.status is Status.NO_ESTIMATE
    assert c.reason
    assert len(c) == 0


def test_unknown_stereo_name_lists_the_known_ones():
    with pytest.raises(UnknownNameError, match="edges"):
        build(STEREO, "nope", rig=rig())


def test_unknown_config_key_is_rejected():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="n_pionts"):
        build(STEREO, "edges", {"n_pionts": 10}, rig=rig())


@pytest.mark.parametrize("density", [0.0, 0.03, 0.5, 1.0])
def test_nonzero_pixels_equal_numpys(density, rng):
    from algorithms.stereo import nonzero_pixels

    mask = ((rng.random((97, 131)) < density) * 255).astype(np.uint8)
    r, c = nonzero_pixels(mask)
    r0, c0 = np.nonzero(mask)
    assert np.array_equal(r, r0) and np.array_equal(c, c0) and r.dtype == r0.dtype and c.dtype == c0.dtype


@pytest.mark.parametrize("half,step", [(5, 1), (5, 2), (3, 3), (2, 1)])
def test_patches_gather_the_same_pixels_as_two_dimensional_indexing(half, step, rng):
    from algorithms.imageops import patches

    img = rng.integers(0, 256, (60 + 2 * half, 80 + 2 * half), dtype=np.uint8)
    rows, cols = rng.integers(0, 60, 500), rng.integers(0, 80, 500)
    k = np.arange(-half, half + 1, step)
    k = k - (k[0] + k[-1]) // 2 if step > 1 else k
    dr, dc = np.meshgrid(k, k, indexing="ij")
    ref = img[rows[:, None] + half + dr.ravel()[None, :], cols[:, None] + half + dc.ravel()[None, :]]
    ref = ref.astype(np.float32)
    ref -= ref.mean(axis=1, keepdims=True)
    ref /= np.maximum(np.linalg.norm(ref, axis=1, keepdims=True), 1e-3)
    assert np.array_equal(patches(img, rows, cols, half, step), ref)


def test_sobel_at_equals_opencvs_filter_everywhere_border_included(rng):
    from algorithms.stereo import sobel_at

    img = rng.integers(0, 256, (37, 53), dtype=np.uint8)
    r, c = (a.ravel() for a in np.meshgrid(np.arange(37), np.arange(53), indexing="ij"))
    gx, gy = sobel_at(img, r, c)
    assert np.array_equal(gx, cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3)[r, c])
    assert np.array_equal(gy, cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3)[r, c])
    assert gx.dtype == np.float32


@pytest.mark.parametrize("n,k", [(10, 20), (1000, 7), (1000, 999), (5, 5), (12345, 2000)])
def test_spread_equals_the_sorted_unique_reference(n, k):
    from algorithms.stereo import _spread

    assert np.array_equal(
        _spread(n, k), np.unique(np.linspace(0, n - 1, k).round().astype(int)) if n > k else np.arange(n)
    )


def test_window_std_equals_the_per_window_reference(rng):
    from algorithms.stereo import _window_std

    img = rng.integers(0, 256, (40, 50)).astype(np.uint8)
    k, h = 11, 5
    got = _window_std(img, k)
    for r, c in [(h, h), (20, 25), (39 - h, 49 - h), (12, 30)]:  # interior: no border involved
        ref = img[r - h : r + h + 1, c - h : c + h + 1].astype(np.float64).std()
        assert abs(got[r, c] - ref) < 1e-2


def dark_noise_pair(rng, disparity_px: float, bit_depth=12):
    """The textured plane of ``textured_pair`` on the left half; on the right half a dark face whose
    faint noise differs between the eyes (a renderer's noise on an unlit face: no true match)."""
    f = textured_pair(rng, disparity_px, bit_depth)
    L, R = f.left.copy(), f.right.copy()
    full = 2**bit_depth - 1
    dark = slice(W // 2, W - W // 5)
    for img in (L, R):  # sparse bright speckles, independent in each eye: a few DN of window std
        speck = rng.random((H, dark.stop - dark.start)) < 0.05
        img[:, dark] = (speck * rng.uniform(0, 0.12 * full, speck.shape)).astype(np.uint16)
    L[:, : W // 5] = R[:, : W // 5] = 0
    return StereoFrame(0, 0.0, L, R, 5.0, bit_depth)


def test_min_texture_drops_the_matches_in_dark_noise(rng):
    """With the edges' threshold driven down for points, the dark face's noise gives matches at
    random depths; a floor on the window's contrast drops them and keeps the textured plane's."""
    r = rig()
    d = 40.37
    z_true = r.left.fx_px * r.baseline_m / d
    frame = dark_noise_pair(rng, d)

    def wrong_in_dark(cfg: dict) -> tuple[int, int]:
        st = build(STEREO, "edges", {"n_points": 20000, **cfg}, rig=r)  # more than the plane holds
        for _ in range(4):  # the threshold control settles
            c = st.compute(frame)
        in_dark = c.uv_left[:, 0] > W // 2 + 6
        return int(in_dark.sum()), int(np.sum(np.abs(c.points_cam_m[~in_dark, 2] - z_true) / z_true < 0.02))

    n_dark, n_good = wrong_in_dark({})
    n_dark_t, n_good_t = wrong_in_dark({"min_texture": 12.0})
    assert n_dark > 50  # the failure the floor is for
    assert n_dark_t <= 0.1 * n_dark
    assert n_good_t >= 0.8 * n_good


def test_blur_keeps_the_plane_depth(rng):
    r = rig()
    d = 40.37
    z_true = r.left.fx_px * r.baseline_m / d
    st = build(STEREO, "edges", {"n_points": 1500, "blur_sigma_px": 1.0}, rig=r)
    c = st.compute(textured_pair(rng, d))
    assert c.ok, c.reason
    assert abs(np.median(c.points_cam_m[:, 2]) - z_true) / z_true < 0.003
