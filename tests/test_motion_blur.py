"""Motion blur: a spinning target's dot is smeared by its image velocity x the exposure window; with
one sub-frame nothing changes."""

import numpy as np
import pytest
import yaml

from harness import render_job
from harness.core import se3
from renderers.sequence import sequence_keys
from scenarios.library import load_spec, read_yaml, resolve_path
from scenarios.scenario import subframe_times
from tests.conftest import save_images_on_failure

OMEGA_DPS = 100.0
WINDOW_MS = 50.0


@pytest.fixture
def spin_scenario(tmp_path) -> str:
    """``short_capture`` with the camera held 1 m off the grapple fixture (a fixed station)."""
    data = read_yaml(resolve_path("short_capture"))
    data["trajectory"] = {"kind": "hold", "range_m": 1.0, "axis": "interface"}
    path = tmp_path / "spin.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def _spec(k: int, spp: int = 64) -> dict:
    """Overrides: a target that spins about the fixture's axis, a fixed 50 ms exposure."""
    return {
        "frames": 2,
        "duration_s": 0.1,
        "attitude": {"mode": "spin", "omega_dps": [0.0, OMEGA_DPS, 0.0]},  # about the interface normal
        "rig": {"width_px": 640, "height_px": 480},
        "sensor": {"exposure": "fixed", "exposure_ms": WINDOW_MS},
        "render": {"spp": spp, "motion_blur_subframes": k},
    }


def test_subframes_span_the_window_centred_on_the_frame(spin_scenario):
    spec = load_spec(spin_scenario, _spec(8))
    t = subframe_times(spec)
    assert t.shape == (2, 8)
    np.testing.assert_allclose(t.mean(axis=1), spec.times_s())
    np.testing.assert_allclose(t[:, -1] - t[:, 0], WINDOW_MS / 1000 * 7 / 8)
    assert spec.blur_window_ms == WINDOW_MS and load_spec(spin_scenario, _spec(1)).blur_window_ms == 0


def test_one_subframe_keeps_the_sequence_keys():
    plain = render_job.prepare("short_capture", {"frames": 2})
    explicit = render_job.prepare("short_capture", {"frames": 2, "render": {"motion_blur_subframes": 1}})
    a, b = (sequence_keys(sc, "mitsuba-1", "llvm_ad_rgb") for sc in (plain, explicit))
    assert a.sequence_hash == b.sequence_hash and a.radiance_hash == b.radiance_hash
    blurred = render_job.prepare("short_capture", _spec(4))
    assert sequence_keys(blurred, "mitsuba-1", "llvm_ad_rgb").radiance_hash != a.radiance_hash


def _second_moments(img: np.ndarray, uv: np.ndarray, half: int) -> np.ndarray:
    u0, v0 = np.round(uv).astype(int)
    sub = img[v0 - half : v0 + half + 1, u0 - half : u0 + half + 1].astype(float)
    yy, xx = np.mgrid[v0 - half : v0 + half + 1, u0 - half : u0 + half + 1]
    ring = np.hypot(xx - uv[0], yy - uv[1]) > half - 2
    w = np.maximum(sub - np.median(sub[ring]), 0.0)
    w[ring] = 0.0
    m = np.array([(w * xx).sum(), (w * yy).sum()]) / w.sum()
    dx, dy = xx - m[0], yy - m[1]
    return np.array([[(w * dx * dx).sum(), (w * dx * dy).sum()], [(w * dx * dy).sum(), (w * dy * dy).sum()]]) / w.sum()


@pytest.mark.render
@pytest.mark.slow
def test_blur_length_is_velocity_times_exposure(artifacts, spin_scenario):
    from renderers.mitsuba.renderer import MitsubaStereoRenderer

    images = {}
    for k in (1, 16):
        sc = render_job.prepare(spin_scenario, _spec(k))
        r = MitsubaStereoRenderer(sc, threads=2)
        r.set_frame(0)
        images[k] = r.render("left", 11)
    # independent: the dots turned about the body y axis over the window, projected
    t0 = sc.truth(0)
    intr = sc.rig.left
    w = np.radians([0.0, OMEGA_DPS, 0.0])

    def uv_at(t: float) -> np.ndarray:
        R = se3.so3_exp(w * t)
        p = sc.model.visual_target.dots_target_m @ R.T
        return intr.project(se3.transform_points(t0.T_left_target, p))

    h = WINDOW_MS / 2000
    travel = uv_at(h) - uv_at(-h)
    k = int(np.argmax(np.linalg.norm(travel, axis=1)))
    length = float(np.linalg.norm(travel[k]))
    e = travel[k] / length
    assert 8 < length < 30
    centre = uv_at(0.0)[k]
    half = int(np.ceil(length / 2 + 10))
    along = [e @ _second_moments(images[n], centre, half) @ e for n in (1, 16)]
    measured = float(np.sqrt(12 * (along[1] - along[0])))
    note = ""
    if abs(measured / length - 1) >= 0.1:
        scale = 255 / max(float(np.percentile(images[1], 99.9)), 1e-9)
        note = save_images_on_failure(
            artifacts,
            {n: np.clip(images[m] * scale, 0, 255).astype(np.uint8) for n, m in (("sharp", 1), ("blurred", 16))},
        )
    print(f"blur: measured {measured:.2f} px, velocity x window {length:.2f} px")
    assert abs(measured / length - 1) < 0.1, (measured, length, note)
