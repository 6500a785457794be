"""Variant files with ``base:``: the base's document with the file's fields merged over it."""

from __future__ import annotations

import pytest

from algorithms.config import load_variant, load_variant_document
from harness.core.fileio import YamlError


def test_near_is_the_default_with_one_tracker_setting():
    near, default = load_variant("near").model_dump(), load_variant("default").model_dump()
    assert near["tracking"]["config"] == default["tracking"]["config"] | {"near_m": 5.0}
    assert near["tracking"]["name"] == default["tracking"]["name"]
    changed = {k for k in near if near[k] != default[k]}
    assert changed == {"name", "description", "tracking"}


def _write(tmp_path, name: str, text: str):
    p = tmp_path / f"{name}.yaml"
    p.write_text(text)
    return p


def test_a_derived_file_keeps_its_own_name_and_description(tmp_path):
    doc = load_variant_document(_write(tmp_path, "mine", "base: default\nmedium: {flip_margin: 0.1}\n"))
    assert doc["name"] == "mine" and doc["description"] == ""
    assert doc["medium"]["flip_margin"] == 0.1
    assert doc["medium"]["flip_check_every"] == load_variant_document("default")["medium"]["flip_check_every"]


def test_another_component_replaces_the_base_stage_whole(tmp_path):
    doc = load_variant_document(_write(tmp_path, "other", "base: default\ntracking: {name: icp_other}\n"))
    assert doc["tracking"] == {"name": "icp_other"}


def test_a_cycle_of_bases_is_an_error(tmp_path, monkeypatch):
    import algorithms.config as config

    monkeypatch.setattr(config, "VARIANTS_DIR", tmp_path)
    _write(tmp_path, "a", "base: b\n")
    _write(tmp_path, "b", "base: a\n")
    with pytest.raises(YamlError, match="cycle"):
        load_variant_document("a")
    with pytest.raises(FileNotFoundError, match="unknown variant 'nowhere'"):
        load_variant_document(_write(tmp_path, "c", "base: nowhere\n"))
