"""Geometry is exact: rendered dot centroids agree with cv2.projectPoints; depth with the truth."""

import numpy as np
import pytest

from harness.core import se3
from renderers.assets import build_target_model
from renderers.preview import tone_map
from tests.conftest import save_images_on_failure
from tests.render_helpers import dot_centroid, projected_dots, render

pytestmark = [pytest.mark.render, pytest.mark.slow]

SPEC = {
    "frames": 2,
    "rig": {"width_px": 1024, "height_px": 768, "hfov_deg": 40, "baseline_m": 0.1},
    "trajectory": {
        "kind": "approach",
        "axis": "interface",
        "aim": "interface",
        "range_start_m": 5.0,
        "range_end_m": 0.6,
    },
    "lighting": {"sun_phase_deg": 10, "sun_elevation_deg": 5, "camera_light": None},
    "sensor": {"exposure": "fixed", "exposure_ms": 0.6},
    "render": {"spp": 16, "depth": True, "mask": True},
}


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    return render("short_capture", SPEC, tmp_path_factory.mktemp("geom"))


def _annotated(img, bit_depth, expected, found):
    import cv2

    out = cv2.cvtColor(tone_map(img, bit_depth), cv2.COLOR_GRAY2BGR)
    for (u, v), (a, b) in zip(expected, found, strict=True):
        cv2.drawMarker(out, (round(u), round(v)), (0, 0, 255), cv2.MARKER_CROSS, 12)
        cv2.drawMarker(out, (round(a), round(b)), (0, 255, 0), cv2.MARKER_TILTED_CROSS, 12)
    return out


@pytest.mark.parametrize("frame", [0, 1])
@pytest.mark.parametrize("eye", ["left", "right"])
def test_dot_centroids_match_projection(sequence, frame, eye, artifacts):
    model = build_target_model("radarsat")
    truth = sequence.truth(frame)
    visible = truth.dots_visible_left if eye == "left" else truth.dots_visible_right
    assert visible.all()
    img = getattr(sequence.frame(frame), eye)
    uv, r_px = projected_dots(sequence, frame, eye, model)
    found = np.array([dot_centroid(img, p, r) for p, r in zip(uv, r_px, strict=True)])
    rms = float(np.sqrt(np.mean(np.sum((found - uv) ** 2, axis=1))))
    msg = (
        save_images_on_failure(artifacts, {"annotated": _annotated(img, sequence.bit_depth, uv, found)})
        if rms >= 0.25
        else ""
    )
    assert rms < 0.25, f"RMS {rms:.3f} px at range {truth.range_m:.2f} m; {msg}"


@pytest.mark.parametrize(("frame", "range_m"), [(0, 5.0), (1, 0.6)])
def test_depth_at_dots_matches_truth(sequence, frame, range_m):
    model = build_target_model("radarsat")
    truth = sequence.truth(frame)
    assert abs(truth.range_m - range_m) < 1e-9
    depth, mask = sequence.depth(frame, "left"), sequence.mask(frame, "left")
    labels = sequence.manifest["mask_labels"]
    uv, _ = projected_dots(sequence, frame, "left", model)
    T = truth.T_left_target
    n_cam = T[:3, :3] @ model.visual_target.normal_target
    errors = []
    for p_t, (u, v) in zip(model.visual_target.dots_target_m, uv, strict=True):
        px = np.array([round(u), round(v)], dtype=float)
        c = se3.transform_points(T, p_t[None])[0]
        ray = sequence.rig.left.rays(px[None])[0]
        z_true = ray[2] * np.dot(n_cam, c) / np.dot(n_cam, ray)  # ray meets the dot's plane
        errors.append(abs(float(depth[int(px[1]), int(px[0])]) - z_true))
        assert labels[mask[int(px[1]), int(px[0])]] == "target_dot"
    assert max(errors) < 1e-3, errors
