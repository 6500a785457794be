"""Rendered sequences: reproducibility, seeds, cache behaviour, sensor sweeps, eclipse."""

import json

import numpy as np
import pytest

from harness import render_job
from renderers.sequence import load_radiance, render_sequence
from renderers.sequence_io import SequenceReader, frame_name
from tests.render_helpers import render

pytestmark = pytest.mark.render

SMALL = {"frames": 3, "rig": {"width_px": 160, "height_px": 120}, "render": {"spp": 4}}


def _radiance(reader: SequenceReader, cache, i: int, eye: str) -> np.ndarray:
    return load_radiance(cache / "radiance" / reader.manifest["radiance_hash"] / eye / frame_name(i, "npy"))


@pytest.fixture(scope="module")
def twice(tmp_path_factory):
    a, b = tmp_path_factory.mktemp("a"), tmp_path_factory.mktemp("b")
    return render("medium_approach", SMALL, a), render("medium_approach", SMALL, b), a


def test_same_spec_and_seed_reproduce(twice):
    ra, rb, _ = twice
    assert ra.manifest["sequence_hash"] == rb.manifest["sequence_hash"]
    for i in range(len(ra)):
        for eye in ("left", "right"):
            a = getattr(ra.frame(i), eye).astype(int)
            b = getattr(rb.frame(i), eye).astype(int)
            diff = np.abs(a - b)
            assert diff.max() <= 1 and np.mean(diff > 0) <= 1e-3, (i, eye, diff.max(), np.mean(diff > 0))


def test_every_frame_and_eye_has_its_own_seed(twice):
    ra, _, _ = twice
    seeds = ra.frames_df[["render_seed_left", "render_seed_right"]].to_numpy().ravel()
    assert len(set(seeds.tolist())) == seeds.size


def test_noise_is_not_frozen_and_follows_the_seed(tmp_path):
    hold = {
        "frames": 2,
        "duration_s": 1,
        "rig": {"width_px": 96, "height_px": 72},
        "render": {"spp": 2},
        "attitude": {"mode": "lvlh_hold"},
    }
    r1 = render("tumbling_hold", hold, tmp_path)
    a0, a1 = _radiance(r1, tmp_path, 0, "left"), _radiance(r1, tmp_path, 1, "left")
    # the scene is static (hold + LVLH hold over 1 s): frames differ only by render noise
    assert not np.array_equal(a0, a1)
    assert abs(a0.mean() - a1.mean()) < 0.1 * a0.mean()
    r2 = render("tumbling_hold", hold | {"seed": 99}, tmp_path)
    b0 = _radiance(r2, tmp_path, 0, "left")
    assert not np.array_equal(a0, b0)
    assert not np.array_equal(r1.frame(0).left, r2.frame(0).left)


def test_cache_reuse_sensor_sweep_and_stale_manifest(twice):
    ra, _, cache = twice
    sc = render_job.prepare("medium_approach", SMALL)

    def no_render():
        raise AssertionError("must not render")

    path, reused = render_sequence(sc, cache, no_render, "mitsuba-1", "llvm_ad_rgb", progress=False)
    assert reused and path == ra.root
    # a sensor sweep re-uses the radiance: a new sequence, no rendering
    sweep = render_job.prepare("medium_approach", SMALL | {"sensor": {"read_noise_e": 20.0}})
    p2, reused2 = render_sequence(sweep, cache, no_render, "mitsuba-1", "llvm_ad_rgb", progress=False)
    assert not reused2 and p2 != path
    r2 = SequenceReader(p2)
    assert r2.manifest["radiance_hash"] == ra.manifest["radiance_hash"]
    assert not np.array_equal(r2.frame(1).left, ra.frame(1).left)
    # a manifest that does not match its hash is never silently re-used
    m = json.loads((p2 / "manifest.json").read_text())
    m["spec"]["seed"] = 12345
    (p2 / "manifest.json").write_text(json.dumps(m))
    p3, reused3 = render_sequence(sweep, cache, no_render, "mitsuba-1", "llvm_ad_rgb", progress=False)
    assert p3 == p2 and not reused3
    assert json.loads((p3 / "manifest.json").read_text())["spec"]["seed"] == sweep.spec.seed


def test_manifest_describes_the_sequence(twice):
    ra, _, _ = twice
    m = ra.manifest
    for key in (
        "schema_version",
        "spec",
        "seed",
        "sequence_hash",
        "radiance_hash",
        "renderer",
        "model",
        "environment",
        "files",
    ):
        assert key in m
    assert m["environment"]["packages"]["mitsuba"] is not None
    assert (ra.root / "preview.png").is_file()
    t = ra.truth(0)
    assert t.T_left_target.shape == (4, 4) and abs(t.range_m - 20) < 1e-9


def test_eclipse_puts_the_sun_out(tmp_path):
    r = render(
        "eclipse_transition", {"frames": 3, "rig": {"width_px": 128, "height_px": 96}, "render": {"spp": 4}}, tmp_path
    )
    lit, dark = _radiance(r, tmp_path, 0, "left"), _radiance(r, tmp_path, 2, "left")
    assert r.truth(0).sun_fraction == 1 and r.truth(2).eclipse
    assert dark.max() < 1e-3 * lit.max()
    assert r.frames_df["exposure_ms"].iloc[2] == pytest.approx(50.0)


def test_scalar_fallback_agrees_with_llvm(tmp_path):
    # the end of short_capture: the lamp-lit diffuse target fills the view (little render noise)
    spec = {
        "frames": 2,
        "duration_s": 0.1,
        "trajectory": {"range_start_m": 0.21},
        "rig": {"width_px": 64, "height_px": 48},
        "render": {"spp": 16},
    }
    sc = render_job.prepare("short_capture", spec)
    means = {}
    for variant in ("scalar_rgb", "llvm_ad_rgb"):
        res = render_job.render(sc, tmp_path / variant, variant=variant, progress=False)
        r = SequenceReader(res.path)
        means[variant] = _radiance(r, tmp_path / variant, 0, "left").mean()
        assert r.manifest["renderer"]["variant"] == variant
    assert abs(means["scalar_rgb"] / means["llvm_ad_rgb"] - 1) < 0.03, means


def test_the_writer_thread_gives_the_serial_paths_files(twice, tmp_path):
    """The same sequence (radiance re-used from the cache, sensor re-applied) written inline and
    on the worker thread: every file byte for byte the same; the manifest's stage times are there."""
    _, _, cache = twice
    sweep = render_job.prepare("medium_approach", SMALL | {"sensor": {"read_noise_e": 11.0}})

    def no_render():
        raise AssertionError("must not render")

    records = []
    for depth in (0, 2):
        out = tmp_path / f"depth{depth}"
        p, _ = render_sequence(
            sweep, cache, no_render, "mitsuba-1", "llvm_ad_rgb", progress=False, out_dir=out, writer_depth=depth
        )
        m = json.loads((p / "manifest.json").read_text())
        assert set(m["stage_cpu_s"]) == {"render", "radiance_write", "sensor", "encode_write"}
        records.append({k: v["sha256"] for k, v in m["files"].items()})
    assert records[0] == records[1] and len(records[0]) > 6
