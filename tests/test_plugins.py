"""A component from another package: the ``proxbench.components`` entry-point group, end to end.

A package made in the test's tmp folder is installed editable into this environment (and removed
after), registers a predictor, and a variant that names it runs."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
import yaml

from algorithms.config import VARIANTS_DIR

PLUGIN = textwrap.dedent("""
    from pydantic import Field

    from algorithms.base import PREDICTORS
    from algorithms.predictors import ConstantVelocityConfig, ConstantVelocityPredictor


    class HeldConfig(ConstantVelocityConfig):
        hold_fraction: float = Field(0.5, ge=0, le=1, description="share of the velocity kept")


    @PREDICTORS.register("pb_test_held_velocity")
    class HeldVelocityPredictor(ConstantVelocityPredictor):
        Config = HeldConfig
""")


def _pip(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "pip", "-q", *args], check=True, capture_output=True, text=True)


@pytest.fixture
def plugin(tmp_path):
    pkg = tmp_path / "pb_test_plugin"
    (pkg / "pb_test_plugin").mkdir(parents=True)
    (pkg / "pb_test_plugin" / "__init__.py").write_text("")
    (pkg / "pb_test_plugin" / "predictor.py").write_text(PLUGIN)
    (pkg / "pyproject.toml").write_text(
        textwrap.dedent("""
        [build-system]
        requires = ["setuptools>=64"]
        build-backend = "setuptools.build_meta"
        [project]
        name = "pb-test-plugin"
        version = "0.0.1"
        [project.entry-points."proxbench.components"]
        held_velocity = "pb_test_plugin.predictor"
        [tool.setuptools]
        packages = ["pb_test_plugin"]
        """)
    )
    _pip("install", "--no-deps", "-e", str(pkg))  # build isolation: setuptools from the index
    yield pkg
    _pip("uninstall", "-y", "pb-test-plugin")


@pytest.mark.slow
@pytest.mark.render
def test_a_plugin_package_registers_a_component_that_a_variant_runs(plugin, tmp_path):
    exe = [sys.executable, "-m", "harness.cli"]
    out = subprocess.run([*exe, "components", "list", "--fields"], capture_output=True, text=True, check=True).stdout
    assert "pb_test_held_velocity" in out and "hold_fraction = 0.5" in out
    assert "plug-in held_velocity: pb_test_plugin.predictor" in out
    v = yaml.safe_load((VARIANTS_DIR / "default.yaml").read_text())
    v |= {"name": "held", "predictor": {"name": "pb_test_held_velocity", "config": {"hold_fraction": 0.25}}}
    (tmp_path / "held.yaml").write_text(yaml.safe_dump(v))
    run = [*exe, "run", "short_capture", "--frames", "3", "--resolution", "160x120", "--spp", "1", "--no-progress"]
    where = ["--cache", str(tmp_path / "cache"), "--runs", str(tmp_path / "runs"), "--run-id", "held"]
    r = subprocess.run([*run, *where, "--variant", str(tmp_path / "held.yaml")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    config = yaml.safe_load((tmp_path / "runs" / "held" / "config.yaml").read_text())
    assert "pb_test_held_velocity" in yaml.safe_dump(config)
    v["predictor"]["config"] = {"hold_fraction": 2.0}  # the plug-in's own config is validated
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(v))
    r = subprocess.run(
        [*run, *where[:-1], "bad", "--variant", str(tmp_path / "bad.yaml")], capture_output=True, text=True
    )
    assert r.returncode == 2 and "hold_fraction" in r.stderr


def test_an_unknown_component_lists_the_known_ones_including_plugins():
    from algorithms.components import REGISTRIES, build
    from harness.core.registry import UnknownNameError

    with pytest.raises(UnknownNameError, match="known: constant_velocity"):
        build(REGISTRIES["predictor"], "no_such_predictor")
