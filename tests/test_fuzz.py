"""Property-based fuzzing of the inputs a user hands proxbench (Hypothesis): scenario documents,
variant documents and suite documents with wrong types, non-finite numbers, huge values, unknown
keys, path-like names and garbage bytes. Every document must give exit 0 (valid: a dry run prints
its plan) or exit 2 with only ``error:`` lines, never a traceback, and nothing written.

``make test`` runs a seeded subset (``PROXBENCH_FUZZ_EXAMPLES``, default 150 per schema);
``make fuzz`` runs 2000 per schema.
"""

from __future__ import annotations

import contextlib
import copy
import io
import os
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from harness.cli import main

N = int(os.environ.get("PROXBENCH_FUZZ_EXAMPLES", "150"))
SETTINGS = settings(
    max_examples=N,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

SCENARIO = {
    "name": "fz",
    "duration_s": 10,
    "frames": 2,
    "rig": {"width_px": 64, "height_px": 48},
    "trajectory": {"kind": "approach", "axis": "vbar", "range_start_m": 20, "range_end_m": 10},
    "lighting": {"sun_phase_deg": 40, "eclipse_s": [[1, 2]]},
    "sensor": {"read_noise_e": 5},
    "target": {"mockup": "radarsat", "params": {}},
    "render": {"spp": 4},
}
VARIANT = {
    "stereo": {"name": "edges", "config": {}},
    "acquisition": {"name": "pca_voxel", "config": {"seed": 1}},
    "medium": {"max_jump_m": 0.5, "motion_frames": 3},
    "supervisor": {},
    "fault_injection": {"pose_noise_m": 0.0},
}
SUITE = {
    "name": "fz",
    "entries": {
        "e": {
            "scenario": "medium_approach",
            "variant": "default",
            "overrides": {"frames": 2},
            "floors": {"availability": {"min": 0.5}},
        }
    },
}

BAD_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 1e-320, 2**63, -1]),
    st.text(max_size=30),
    st.sampled_from(["../x", "a/b", "$\\x$", ".hidden", "\x00", "é" * 200, ""]),
)
VALUES = st.recursive(
    BAD_SCALARS,
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=8), kids, max_size=3),
    max_leaves=6,
)


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))


@st.composite
def mutated(draw, base: dict):
    """The base document with 1-3 mutations: a value replaced, a key added or removed."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        if not isinstance(parent, dict):
            continue
        action = draw(st.sampled_from(["replace", "add", "drop"]))
        if action == "replace":
            parent[path[-1]] = draw(VALUES)
        elif action == "add":
            parent[draw(st.text(min_size=1, max_size=10))] = draw(VALUES)
        else:
            parent.pop(path[-1], None)
    return doc


def _text(doc) -> bytes:
    return yaml.safe_dump(doc, allow_unicode=True).encode()


DOCUMENTS = {
    "scenario": st.one_of(mutated(SCENARIO).map(_text), st.binary(max_size=200)),
    "variant": st.one_of(mutated(VARIANT).map(_text), st.binary(max_size=200)),
    "suite": st.one_of(mutated(SUITE).map(_text), st.binary(max_size=200)),
}


def _check(tmp: Path, argv: list[str]) -> None:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    text = err.getvalue()
    assert "Traceback" not in text, text
    assert code in (0, 2), (code, text)
    if code == 2:
        lines = text.strip().splitlines()
        assert lines and all(ln.startswith("error: ") for ln in lines), text
    written = [p for p in ("cache", "out", "runs") if (tmp / p).exists()]
    assert not written, (written, text)


@seed(10)
@SETTINGS
@given(data=DOCUMENTS["scenario"])
def test_fuzz_scenario_documents(tmp_path, data):
    f = tmp_path / "spec.yaml"
    f.write_bytes(data)
    _check(
        tmp_path, ["render", str(f), "--cache", str(tmp_path / "cache"), "--out", str(tmp_path / "out"), "--dry-run"]
    )


@seed(11)
@SETTINGS
@given(data=DOCUMENTS["variant"])
def test_fuzz_variant_documents(tmp_path, data):
    f = tmp_path / "variant.yaml"
    f.write_bytes(data)
    _check(
        tmp_path,
        [
            "run",
            "medium_approach",
            "--frames",
            "2",
            "--variant",
            str(f),
            "--cache",
            str(tmp_path / "cache"),
            "--runs",
            str(tmp_path / "runs"),
            "--dry-run",
        ],
    )


@seed(12)
@SETTINGS
@given(data=DOCUMENTS["suite"])
def test_fuzz_suite_documents(tmp_path, data):
    """A suite is checked before any entry runs; the baseline is checked first, so a valid suite
    stops at the (deliberately damaged) baseline: exit 2, nothing written."""
    f = tmp_path / "suite.yaml"
    f.write_bytes(data)
    b = tmp_path / "baseline.json"
    b.write_text("{")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(
            [
                "gate",
                "--suite",
                str(f),
                "--baseline",
                str(b),
                "--runs",
                str(tmp_path / "runs"),
                "--cache",
                str(tmp_path / "cache"),
            ]
        )
    text = err.getvalue()
    assert code == 2 and "Traceback" not in text, text
    assert all(ln.startswith("error: ") for ln in text.strip().splitlines()), text
    assert not (tmp_path / "runs").exists() and not (tmp_path / "cache").exists()
