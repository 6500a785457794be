"""Built mockup models cached on disk, so that a run on a cached sequence never imports trimesh.

Building a mockup's ``TargetModel`` (``build_target_model``: trimesh's primitives, 20,000 surface
samples, the symmetry search) took 0.98 s of `make demo`'s start under cProfile on a 2-core AMD EPYC
(the start took 3.8 s to its first line without the profiler); trimesh's import alone is 0.54 s
(``python -X importtime``). The built model is stored under ``<cache>/models/mockup-<key>.npz``, keyed
by the mockup's name and parameters, the sample count, the source of the code that builds it
(every module of this package and the geometry it calls) and the versions of trimesh and numpy
(the surface samples come from their random streams): any change to any of them is a new key,
never a stale model. A damaged file is rebuilt (``harness.core.npzcache``)."""

from __future__ import annotations

import contextlib
import hashlib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from harness.core.npzcache import cached_npz, load_npz
from harness.core.provenance import content_hash
from harness.core.types import TargetModel, VisualTargetLayout

MODEL_CACHE_VERSION = 1
_HERE = Path(__file__).resolve().parent
_CORE = _HERE.parents[1] / "harness" / "core"
SOURCES = (*sorted(_HERE.glob("*.py")), _CORE / "geometry.py", _CORE / "se3.py", _CORE / "types.py")


def source_digest() -> str:
    """sha256 of the code a model is built by (file names and bytes)."""
    h = hashlib.sha256()
    for p in SOURCES:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def _version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def model_key(mockup: str, params: dict | None, n_surface_points: int) -> str:
    """The cache key of a built model: everything its arrays depend on."""
    return content_hash(
        {
            "version": MODEL_CACHE_VERSION,
            "mockup": mockup,
            "params": params or {},
            "n_surface_points": n_surface_points,
            "code": source_digest(),
            "trimesh": _version("trimesh"),
            "numpy": _version("numpy"),
        }
    )


def model_arrays(m: TargetModel) -> dict[str, np.ndarray]:
    """A model as plain arrays (no pickles): ``model_from_arrays``'s inverse."""
    vt = m.visual_target
    materials = sorted(m.part_materials.items())
    return {
        "name": np.array(m.name),
        "vertices_m": m.vertices_m,
        "faces": m.faces,
        "part_of_face": m.part_of_face,
        "part_names": np.array(m.part_names, dtype=str),
        "surface_points_m": m.surface_points_m,
        "surface_normals": m.surface_normals,
        "T_target_interface": m.T_target_interface,
        "symmetries": m.symmetries,
        "material_parts": np.array([k for k, _ in materials], dtype=str),
        "material_names": np.array([v for _, v in materials], dtype=str),
        "vt_T_target_vt": vt.T_target_vt,
        "vt_dots_vt_m": vt.dots_vt_m,
        "vt_dot_radii_m": vt.dot_radii_m,
        "vt_plate_size_m": np.asarray(vt.plate_size_m, dtype=float),
    }


def model_from_arrays(z) -> TargetModel:
    """The model ``model_arrays`` wrote (``z``: a mapping such as ``np.load``'s)."""
    layout = VisualTargetLayout(
        T_target_vt=np.array(z["vt_T_target_vt"]),
        dots_vt_m=np.array(z["vt_dots_vt_m"]),
        dot_radii_m=np.array(z["vt_dot_radii_m"]),
        plate_size_m=tuple(float(x) for x in z["vt_plate_size_m"]),
    )
    return TargetModel(
        name=str(z["name"]),
        vertices_m=np.array(z["vertices_m"]),
        faces=np.array(z["faces"]),
        part_of_face=np.array(z["part_of_face"]),
        part_names=tuple(str(s) for s in z["part_names"]),
        surface_points_m=np.array(z["surface_points_m"]),
        surface_normals=np.array(z["surface_normals"]),
        visual_target=layout,
        T_target_interface=np.array(z["T_target_interface"]),
        symmetries=np.array(z["symmetries"]),
        part_materials=dict(
            zip((str(s) for s in z["material_parts"]), (str(s) for s in z["material_names"]), strict=True)
        ),
    )


def model_path(mockup: str, params: dict | None, cache_dir: Path, n_surface_points: int = 20000) -> Path:
    return Path(cache_dir) / f"mockup-{model_key(mockup, params, n_surface_points)}.npz"


def cached_target_model(
    mockup: str, params: dict | None, cache_dir: Path, n_surface_points: int = 20000, store: bool = True
) -> TargetModel:
    """``build_target_model(mockup, params, n_surface_points)``, from ``cache_dir`` when built
    before (``cache_dir``: a cache root's ``models`` folder). The mockup's name and parameters are
    validated by the build, so a file exists only for a valid pair. ``store=False``: a model not
    in the cache is built but not written (``store_target_model`` writes it once the caller's
    checks have passed)."""

    def build() -> TargetModel:
        from renderers.assets.mockups import build_target_model

        return build_target_model(mockup, params, n_surface_points)

    path = model_path(mockup, params, cache_dir, n_surface_points)
    if not store:
        found = load_npz(path, model_from_arrays)
        return found if found is not None else build()
    return cached_npz(path, model_from_arrays, build, model_arrays, static=False)


def store_target_model(
    model: TargetModel, mockup: str, params: dict | None, cache_dir: Path, n_surface_points: int = 20000
) -> None:
    """Write ``model`` (built by ``build_target_model(mockup, params, n_surface_points)``) into the
    cache, unless a good copy is there already. A cache that cannot be written is left as it is:
    the model is only a shortcut, and the run goes on without it."""
    path = model_path(mockup, params, cache_dir, n_surface_points)
    with contextlib.suppress(OSError):
        cached_npz(path, model_from_arrays, lambda: model, model_arrays, static=False)
