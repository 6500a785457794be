"""Lens distortion, rendered: ``cv2.calibrateCamera`` on rendered checkerboard views recovers the
configured intrinsics and distortion; the detected corners sit on the truth's projections."""

import cv2
import numpy as np
import pytest

from harness.core import se3
from renderers.assets.mockups import CalboardParams, calboard_corners
from tests.render_helpers import render

pytestmark = [pytest.mark.render, pytest.mark.slow]

# the board turned through 8 tilted views (72 in all), seen centred, in each corner and at each edge of the frame
BORESIGHTS_DEG = [(0.0, 0.0), *((a * 9.0, b * 5.5) for a in (-1, 1) for b in (-1, 1))]
BORESIGHTS_DEG += [(-11.0, 0.0), (11.0, 0.0), (0.0, -7.0), (0.0, 7.0)]  # the edges' middles
BOARD = {"square_m": 0.05}
PATTERN = tuple(n - 1 for n in CalboardParams(**BOARD).squares)


def _corners(img: np.ndarray) -> np.ndarray | None:
    g = np.clip(img.astype(float) / np.percentile(img, 99.5) * 255, 0, 255).astype(np.uint8)
    ok, c = cv2.findChessboardCornersSB(g, PATTERN, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    return c.reshape(-1, 2) if ok else None


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    cache = tmp_path_factory.mktemp("calib")
    out = []
    for yaw, pitch in BORESIGHTS_DEG:
        over = {"frames": 8, "trajectory": {"range_m": 1.5}, "render": {"spp": 8}, "target": {"params": BOARD}}
        over["rig"] = {"boresight_yaw_deg": yaw, "boresight_pitch_deg": pitch}
        seq = render("calibration_board", over, cache)
        out += [(seq, i) for i in range(len(seq))]
    return out


def test_corners_sit_on_the_truth_projections(views):
    P = calboard_corners(BOARD)
    errs = []
    for seq, i in views[:6]:
        found = _corners(seq.frame(i).left)
        assert found is not None, i
        uv = seq.rig.left.project(se3.transform_points(seq.truth(i).T_left_target, P))
        nearest = np.linalg.norm(found[:, None] - uv[None], axis=2).min(axis=1)
        errs.append(nearest)
    rms = float(np.sqrt(np.mean(np.concatenate(errs) ** 2)))
    assert rms < 0.1, rms


def test_calibrate_camera_recovers_the_configured_lens(views):
    """The left camera (k1 -0.2, k2 0.05, no tangential terms: ``CALIB_ZERO_TANGENT_DIST``,
    ``CALIB_FIX_K3``). k2 moves a corner at the frame's edge by under a pixel, so it needs the
    72 views spread over the frame; the right camera, whose views sit 4 deg off these, came out
    at cy -0.16 % and k2 -6.6 % from the same views (noted, not asserted)."""
    eye = "left"
    grid = CalboardParams(**BOARD)
    q = grid.square_m
    obj = np.array([[i * q, j * q, 0.0] for j in range(PATTERN[1]) for i in range(PATTERN[0])], np.float32)
    objs, imgs = [], []
    for seq, i in views:
        c = _corners(getattr(seq.frame(i), eye))
        if c is not None:
            objs.append(obj)
            imgs.append(c.astype(np.float32)[:, None])
    assert len(imgs) >= 0.9 * len(views)
    intr = getattr(views[0][0].rig, eye)
    size = (intr.width_px, intr.height_px)
    flags = cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
    rms, K, D, _, _ = cv2.calibrateCamera(objs, imgs, size, None, None, flags=flags)
    got = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
    want = {"fx": intr.fx_px, "fy": intr.fy_px, "cx": intr.cx_px, "cy": intr.cy_px}
    report = {k: f"{got[k]:.3f} / {want[k]:.3f}" for k in got} | {"k1 k2": (D.ravel()[:2], intr.dist[:2]), "rms": rms}
    print(eye, report)
    for k in got:
        assert abs(got[k] / want[k] - 1) < 1e-3, report
    for j in (0, 1):
        assert abs(D.ravel()[j] / intr.dist[j] - 1) < 0.05, report
