"""The built-model cache: a loaded model equals a built one; keys follow what the model depends on."""

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from renderers.assets import build_target_model
from renderers.assets.model_cache import cached_target_model, model_arrays, model_from_arrays, model_key

ROOT = Path(__file__).resolve().parents[1]
FEW = 500  # surface samples: the cache's logic does not depend on their number, the build's cost does


def assert_same_model(a, b) -> None:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "visual_target":
            for g in dataclasses.fields(x):
                np.testing.assert_array_equal(getattr(x, g.name), getattr(y, g.name), err_msg=g.name)
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


@pytest.mark.parametrize("mockup", ["radarsat", "comms", "cubesat"])
def test_arrays_round_trip(mockup):
    m = build_target_model(mockup, n_surface_points=FEW)
    assert_same_model(model_from_arrays(model_arrays(m)), m)


def test_cached_model_equals_built(tmp_path):
    built = build_target_model("comms", {"scale": 0.9}, n_surface_points=FEW)
    first = cached_target_model("comms", {"scale": 0.9}, tmp_path, FEW)
    files = sorted(tmp_path.glob("mockup-*.npz"))
    assert len(files) == 1
    second = cached_target_model("comms", {"scale": 0.9}, tmp_path, FEW)  # loaded from the file
    assert_same_model(first, built)
    assert_same_model(second, built)


def test_keys_follow_name_params_and_samples():
    k = model_key("comms", {}, FEW)
    assert k == model_key("comms", None, FEW)
    assert (
        len(
            {
                k,
                model_key("radarsat", {}, FEW),
                model_key("comms", {"scale": 0.9}, FEW),
                model_key("comms", {}, 2 * FEW),
            }
        )
        == 4
    )


def test_damaged_file_is_rebuilt(tmp_path):
    cached_target_model("cubesat", None, tmp_path, FEW)
    (path,) = tmp_path.glob("mockup-*.npz")
    path.write_bytes(path.read_bytes()[:100])
    again = cached_target_model("cubesat", None, tmp_path, FEW)
    assert_same_model(again, build_target_model("cubesat", n_surface_points=FEW))
    assert path.stat().st_size > 100


def test_bad_params_fail_as_a_spec_error(tmp_path):
    from harness import render_job
    from scenarios.library import SpecError, load_spec

    spec = load_spec("medium_approach", {"target": {"params": {"no_such_param": 1.0}}})
    with pytest.raises(SpecError, match=r"target\.params"):
        render_job.build_model(spec, tmp_path)
    assert not list((tmp_path / "models").glob("mockup-*.npz"))


def test_prepare_from_the_cache_does_not_import_trimesh(tmp_path):
    code = (
        "import sys; from harness import render_job;"
        f"sc = render_job.prepare('medium_approach', {{'frames': 3}}, {str(tmp_path)!r});"
        "print('trimesh' in sys.modules, sc.model.name)"
    )
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT) for _ in range(2)]
    assert [r.returncode for r in runs] == [0, 0], runs[-1].stderr
    assert [r.stdout.split() for r in runs] == [["True", "radarsat"], ["False", "radarsat"]]


def test_the_cache_check_does_not_import_the_scene_code(tmp_path):
    code = (
        "import sys; from harness import render_job;"
        f"sc = render_job.prepare('medium_approach', {{'frames': 3}}, {str(tmp_path)!r});"
        "heavy = {'scipy.spatial', 'mitsuba', 'renderers.mitsuba.scene'};"
        f"print(render_job.cached(sc, {str(tmp_path)!r}), sorted(heavy & set(sys.modules)))"
    )
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT) for _ in range(2)]
    assert [r.returncode for r in runs] == [0, 0], runs[-1].stderr
    assert runs[1].stdout.split() == ["None", "[]"]  # the model cached by the first: no trimesh, no scipy


def test_prepare_without_store_writes_nothing_until_asked(tmp_path):
    from harness import render_job

    sc = render_job.prepare("medium_approach", {"frames": 3}, tmp_path, store=False)
    assert not (tmp_path / "models").exists()
    render_job.store_model(sc, tmp_path)
    (path,) = (tmp_path / "models").glob("mockup-*.npz")
    again = render_job.prepare("medium_approach", {"frames": 3}, tmp_path, store=False)
    assert_same_model(again.model, sc.model)
    assert path.is_file()
