"""Render a scenario into a content-addressed sequence directory, resumably and atomically.

Two cache levels: ``radiance/<rhash>`` keeps mono radiance per frame and eye (a function of the
spec without the sensor), ``sequences/<shash>`` the sensor's images plus truth (a function of
the whole spec). A sensor sweep therefore re-uses the radiance and never re-renders. A crash
loses at most the frame in flight: finished radiance frames are kept and re-used on the rerun.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd

from harness.core.errors import MachineError, UsageError
from harness.core.fileio import (
    DamagedFileError,
    check_bytes,
    check_hashes,
    check_sizes,
    foreign_files,
    parquet_hash,
    record_files,
)
from harness.core.geometry import feature_edges
from harness.core.progress import progress_bar
from harness.core.provenance import content_hash, environment
from harness.core.rundir import recover_dir, replace_dir
from harness.core.types import TargetModel
from renderers import sensor as sm
from renderers.base import Renderer
from renderers.frame_writer import FrameWriter
from renderers.preview import contact_sheet, preview_indices, write_contact_sheet
from renderers.sequence_io import (
    EYES,
    MODEL_FILE,
    SCHEMA_VERSION,
    atomic_write_bytes,
    atomic_write_json,
    frame_name,
    manifest_digest,
    save_radiance,  # noqa: F401 (re-exported: benchmarks use it)
    truth_table,
    write_parquet,
)
from scenarios.scenario import Scenario
from scenarios.spec import estimated_bytes, spec_key_dump

SENSOR_MODEL_VERSION = "sensor-2"  # 2: shot + read noise as one Normal where its skew is small, float32
SCORING_POINTS = 2000


def model_hash(model: TargetModel) -> str:
    h = hashlib.sha256()
    for a in (model.vertices_m.astype(np.float64), model.faces.astype(np.int64), model.part_of_face.astype(np.int64)):
        h.update(a.tobytes())
    h.update(json.dumps(model.part_materials, sort_keys=True).encode())
    return h.hexdigest()[:16]


RADIANCE_IRRELEVANT = ("name", "description")  # top-level spec fields that do not change a pixel
RENDER_IRRELEVANT = ("depth", "mask")  # render options that add files, not radiance


@dataclass(frozen=True)
class SequenceKeys:
    radiance_hash: str
    sequence_hash: str
    spec: dict
    model_hash: str


def sequence_keys(sc: Scenario, renderer_version: str, variant: str) -> SequenceKeys:
    """Content keys: the radiance key holds only what changes radiance (not the sensor, the name,
    the description, or whether depth and masks are written); the sequence key adds the sensor
    and the optional outputs."""
    spec = spec_key_dump(sc.spec)  # effects at their defaults leave the keys as they were
    mh = model_hash(sc.model)
    radiance_key = {k: v for k, v in spec.items() if k not in ("sensor", *RADIANCE_IRRELEVANT)}
    radiance_key["render"] = {k: v for k, v in spec["render"].items() if k not in RENDER_IRRELEVANT}
    rhash = content_hash({"spec": radiance_key, "renderer": renderer_version, "variant": variant, "model": mh})
    outputs = {k: spec["render"][k] for k in RENDER_IRRELEVANT}
    shash = content_hash(
        {
            "radiance": rhash,
            "sensor": spec["sensor"],
            "outputs": outputs,
            "sensor_model": SENSOR_MODEL_VERSION,
            "schema": SCHEMA_VERSION,
        }
    )
    return SequenceKeys(rhash, shash, spec, mh)


class RenderCancelledError(RuntimeError):
    """The render was stopped from outside (``RenderHooks.cancel``); finished radiance is kept."""


@dataclass(frozen=True)
class RenderHooks:
    """Callbacks into a render: benchmarks sample it, ``harness.stream`` runs a pipeline beside it.

    ``on_start(work, final)``: before the first frame, the folder the frames are written into and the
    one it becomes when the render finishes. ``on_frame(i)``: frame i rendered and handed to the
    writer (render thread). ``on_written(i, row, dn)``: frame i's images are written; ``row`` is its
    ``frames.parquet`` row, ``dn`` eye -> the DN image the PNG holds (writer thread).
    ``cancel()``: asked before each frame; True stops the render with ``RenderCancelledError``."""

    on_start: Callable[[Path, Path], None] | None = None
    on_frame: Callable[[int], None] | None = None
    on_written: Callable[[int, dict, dict], None] | None = None
    cancel: Callable[[], bool] | None = None


WRITER_DEPTH = 2  # frames queued for the sensor / PNG worker (bounded: memory stays flat)


def load_radiance(path: Path, shape: tuple[int, int] | None = None, record: dict | None = None) -> np.ndarray | None:
    """The radiance in ``path``, or None when it is missing, truncated, of another shape or does not
    match its record: such a frame is rendered again, never trusted."""
    import io

    try:
        data = Path(path).read_bytes()
        check_bytes(path, data, record)
        rad = np.load(io.BytesIO(data), allow_pickle=False)
    except (OSError, ValueError, EOFError, DamagedFileError):
        return None
    if shape is not None and rad.shape[:2] != shape:
        return None
    return rad


def _read_manifest(root: Path) -> dict | None:
    try:
        m = json.loads((root / "manifest.json").read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    return m if isinstance(m, dict) else None


def _pixel_spec(spec: dict) -> dict:
    return {k: v for k, v in (spec or {}).items() if k not in RADIANCE_IRRELEVANT}


def manifest_matches(root: Path, keys: SequenceKeys) -> bool:
    """The folder holds a sequence of these keys: its hash, model and spec (name and description
    aside: they change no pixel), under an intact manifest."""
    m = _read_manifest(root) or {}
    return (
        m.get("schema_version") == SCHEMA_VERSION
        and m.get("sequence_hash") == keys.sequence_hash
        and m.get("model", {}).get("hash") == keys.model_hash
        and _pixel_spec(m.get("spec")) == _pixel_spec(keys.spec)
        and m.get("manifest_sha256") == manifest_digest(m)
    )


def _check_out_dir(final: Path, keys: SequenceKeys, force: bool) -> None:
    """Refuse to replace a folder that is not a proxbench sequence, holds a user's files, or (unless
    ``force``) holds a sequence of another spec. An empty folder is fine."""
    if not final.is_dir():
        raise UsageError(f"out: {final} exists and is not a folder")
    if not any(final.iterdir()):
        return
    m = _read_manifest(final)
    if m is None or m.get("kind") != "sequence":
        raise UsageError(f"out: {final} exists and is not a proxbench sequence; use another folder")
    extra = foreign_files(final, m.get("files") or {}, own=("manifest.json",))
    if extra:
        names = ", ".join(extra[:5]) + (" ..." if len(extra) > 5 else "")
        raise UsageError(f"out: {final} holds files proxbench did not write ({names}); move them or use another folder")
    if not manifest_matches(final, keys) and not force:
        raise UsageError(f"out: {final} holds a sequence of another spec; use --force or another folder")


def verify_sequence(root: Path, full: bool = True) -> dict:
    """Check a sequence's files against its manifest (sizes; sha256 too when ``full``); returns the
    manifest. DamagedFileError names the first bad file."""
    m = _read_manifest(root)
    if m is None or m.get("kind") != "sequence":
        raise DamagedFileError(Path(root) / "manifest.json", "missing or not a sequence manifest")
    if m.get("manifest_sha256") != manifest_digest(m):
        raise DamagedFileError(Path(root) / "manifest.json", "edited: its own sha256 does not match")
    (check_hashes if full else check_sizes)(Path(root), m.get("files") or {})
    return m


def _reusable(final: Path, keys: SequenceKeys) -> bool:
    """A finished sequence of these keys whose files all check out (a damaged one is re-rendered)."""
    if not final.exists() or not manifest_matches(final, keys):
        return False
    try:
        verify_sequence(final)
    except DamagedFileError as e:
        print(f"warning: {e}; rendering the sequence again (radiance first)", file=sys.stderr)
        return False
    return True


def cached_sequence(sc: Scenario, cache_root: Path, renderer_version: str, variant: str) -> Path | None:
    """The cache's finished, intact sequence of the scenario, or None (it would be rendered)."""
    keys = sequence_keys(sc, renderer_version, variant)
    final = Path(cache_root) / "sequences" / keys.sequence_hash
    recover_dir(final)
    return final if _reusable(final, keys) else None


def check_disk_space(folder: Path, need_bytes: float) -> None:
    """MachineError when the file system holding ``folder`` has less free space than needed."""
    probe = Path(folder)
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    free = shutil.disk_usage(probe).free
    if free < need_bytes:
        raise MachineError(
            f"disk: this render needs about {need_bytes / 1e6:.0f} MB and {probe} has {free / 1e6:.0f} MB free"
        )


def render_sequence(
    sc: Scenario,
    cache_root: Path,
    make_renderer: Callable[[], Renderer],
    renderer_version: str,
    variant: str,
    progress: bool = True,
    out_dir: Path | None = None,
    force: bool = False,
    writer_depth: int = WRITER_DEPTH,
    hooks: RenderHooks | None = None,
) -> tuple[Path, bool]:
    """Render (or re-use) the sequence of a scenario. Returns (directory, reused).

    One render per radiance key at a time (a file lock): a second process waits, then re-uses.
    ``writer_depth``: frames queued for the sensor / PNG worker thread (0: inline, the serial
    reference; the images are the same). ``hooks`` (``RenderHooks``): callbacks at the start, at
    each frame rendered and at each frame written (benchmarks sample memory there; streamed runs
    follow the render). The manifest records the CPU and wall seconds of each stage (``stage_cpu_s``,
    ``stage_wall_s``)."""
    from filelock import FileLock

    keys = sequence_keys(sc, renderer_version, variant)
    final = Path(out_dir) if out_dir else Path(cache_root) / "sequences" / keys.sequence_hash
    recover_dir(final)
    if out_dir is not None and final.exists():
        _check_out_dir(final, keys, force)
    if _reusable(final, keys):
        return final, True
    lock_dir = Path(cache_root) / "locks"
    lock_dir.mkdir(parents=True, exist_ok=True)
    with FileLock(str(lock_dir / f"{keys.radiance_hash}.lock")):
        if _reusable(final, keys):  # another process rendered it while we waited
            return final, True
        check_disk_space(Path(cache_root), estimated_bytes(sc.spec))
        work = final.with_name(final.name + ".partial")
        if work.exists():
            shutil.rmtree(work)  # a killed render's images: redone from the radiance cache
        hooks = hooks or RenderHooks()
        if hooks.on_start is not None:
            hooks.on_start(work, final)
        run = (writer_depth, hooks)
        _render_into(sc, keys, Path(cache_root), work, make_renderer, renderer_version, variant, progress, run)
        replace_dir(work, final)
    return final, False


def _render_into(sc, keys, cache_root, work, make_renderer, renderer_version, variant, progress, hooks) -> None:
    rad_final = cache_root / "radiance" / keys.radiance_hash
    rad_manifest = _read_manifest(rad_final) if rad_final.exists() else None
    rad_dir = rad_final if rad_manifest else cache_root / "radiance" / (keys.radiance_hash + ".partial")
    rad_records = dict((rad_manifest or {}).get("files") or {})
    for eye in EYES:
        (work / eye).mkdir(parents=True, exist_ok=True)
        (rad_dir / eye).mkdir(parents=True, exist_ok=True)
    spec = sc.spec
    shape = (spec.rig.height_px, spec.rig.width_px)
    renderer = None
    bar = progress_bar(sc.n_frames, progress, f"render {spec.name}")
    t_render = 0.0
    writer_depth, hooks = hooks
    cpu = {"render": 0.0}  # process CPU in the render calls (Dr.Jit's threads), less the worker's

    def row_of(i: int) -> dict:
        seeds = {f"render_seed_{eye}": sm.render_seed(spec.seed, i, k) for k, eye in enumerate(EYES)}
        blur = {}
        if spec.render.motion_blur_subframes > 1:  # columns only where there is blur: frames.parquet as before
            blur = {"blur_subframes": spec.render.motion_blur_subframes, "blur_window_ms": spec.blur_window_ms}
        return {"frame": i, "t_s": float(sc.t_s[i])} | seeds | blur

    # the sensor and the PNG writes of frame i run on a worker thread while frame i + 1 renders
    with FrameWriter(work, spec.sensor, spec.seed, row_of, writer_depth, hooks.on_written) as writer:
        for i in range(sc.n_frames):
            if hooks.cancel is not None and hooks.cancel():
                raise RenderCancelledError(f"render of {spec.name} stopped before frame {i}")
            names = {eye: f"{eye}/{frame_name(i, 'npy')}" for eye in EYES}
            rad = {eye: load_radiance(rad_dir / names[eye], shape, rad_records.get(names[eye])) for eye in EYES}
            fresh = {}
            if any(r is None for r in rad.values()):
                renderer = renderer or make_renderer()
                t0, c0 = time.perf_counter(), time.process_time() - writer.thread_cpu_s()
                renderer.set_frame(i)
                for k, eye in enumerate(EYES):
                    if rad[eye] is None:
                        if names[eye] in rad_records:
                            print(f"warning: {rad_dir / names[eye]} is damaged; rendering it again", file=sys.stderr)
                        rad[eye] = renderer.render(eye, sm.render_seed(spec.seed, i, k))
                        fresh[eye] = rad_dir / names[eye]
                cpu["render"] += time.process_time() - writer.thread_cpu_s() - c0
                t_render += time.perf_counter() - t0
            writer.submit(i, rad, fresh)  # the worker writes the new radiance, then the images
            if hooks.on_frame is not None:
                hooks.on_frame(i)
            if spec.render.depth or spec.render.mask:
                renderer = renderer or make_renderer()
                _write_aovs(renderer, work, i, spec.render.depth, spec.render.mask)
            bar.update(1)
    bar.close()
    rows = [writer.rows[i] for i in range(sc.n_frames)]
    rad_records |= {str(p.relative_to(rad_dir)): rec for p, rec in writer.radiance_records.items()}
    stages = {"cpu_s": cpu | writer.cpu_s, "wall_s": writer.wall_s}
    if rad_dir != rad_final or rad_records != (rad_manifest or {}).get("files"):
        atomic_write_json(
            rad_dir / "manifest.json",
            {
                "radiance_hash": keys.radiance_hash,
                "spec": keys.spec,
                "renderer": renderer_version,
                "variant": variant,
                "files": rad_records,
            },
        )
        if rad_dir != rad_final:
            rad_dir.rename(rad_final)
    _finish(sc, keys, work, rows, renderer_version, variant, t_render, stages)


def write_model_file(path: Path, model: TargetModel, mockup: str, params: dict) -> None:
    """``model.npz`` of a sequence: the mesh, its feature edges (report wireframes) and the 2000
    surface points ADD and ADI are scored on, so that scoring reads files only (never today's
    mockup code) and the points are covered by the manifest's hash."""
    import io

    from renderers.assets import build_target_model

    scoring = build_target_model(mockup, params, n_surface_points=SCORING_POINTS).surface_points_m
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        vertices_m=model.vertices_m,
        faces=model.faces,
        edges=feature_edges(model.vertices_m, model.faces),
        scoring_points_m=scoring,
    )
    atomic_write_bytes(path, buf.getvalue())


def _write_aovs(renderer: Renderer, work: Path, i: int, depth: bool, mask: bool) -> None:
    import cv2

    for eye in EYES:
        d, label = renderer.cast_pixel_rays(eye, i)
        if depth:
            import io

            (work / "depth" / eye).mkdir(parents=True, exist_ok=True)
            buf = io.BytesIO()
            np.save(buf, d)
            atomic_write_bytes(work / "depth" / eye / frame_name(i, "npy"), buf.getvalue())
        if mask:
            (work / "mask" / eye).mkdir(parents=True, exist_ok=True)
            ok, buf = cv2.imencode(".png", (label + 1).astype(np.uint8))
            if not ok:
                raise OSError(f"mask encoding failed for frame {i}")
            atomic_write_bytes(work / "mask" / eye / frame_name(i, "png"), buf.tobytes())


def _finish(
    sc: Scenario,
    keys: SequenceKeys,
    work: Path,
    rows: list[dict],
    renderer_version: str,
    variant: str,
    t_render_s: float,
    stages: dict,
) -> None:
    from renderers.sequence_io import read_png16

    spec = sc.spec
    write_model_file(work / MODEL_FILE, sc.model, spec.target.mockup, spec.target.params)
    truths = [sc.truth(i) for i in range(sc.n_frames)]
    write_parquet(work / "truth.parquet", truth_table(truths))
    write_parquet(work / "frames.parquet", pd.DataFrame(rows))
    # the calibration the system under test is given; the rig that rendered, where that differs
    atomic_write_json(work / "rig.json", sc.rig_given.to_dict())
    if spec.rig.calibration_error is not None:
        atomic_write_json(work / "rig_true.json", sc.rig.to_dict())
    idx = preview_indices(sc.n_frames)
    sheet = contact_sheet(
        [
            (
                read_png16(work / "left" / frame_name(i, "png"), spec.sensor.bit_depth),
                f"#{i} t={truths[i].t_s:.1f}s r={truths[i].range_m:.2f}m",
            )
            for i in idx
        ],
        spec.sensor.bit_depth,
    )
    write_contact_sheet(work / "preview.png", sheet)
    materials = sorted(set(sc.model.part_materials.values()))
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "kind": "sequence",
        "sequence_hash": keys.sequence_hash,
        "radiance_hash": keys.radiance_hash,
        "spec": keys.spec,
        "seed": spec.seed,
        "n_frames": sc.n_frames,
        "renderer": {
            "version": renderer_version,
            "variant": variant,
            "spp": spec.render.spp,
            "max_depth": spec.render.max_depth,
            "sensor_model": SENSOR_MODEL_VERSION,
        },
        "model": {"name": sc.model.name, "hash": keys.model_hash, "params": spec.target.params},
        "image": {"bit_depth": spec.sensor.bit_depth, "png_shift": 16 - spec.sensor.bit_depth, "convention": "opencv"},
        "mask_labels": ["sky", *materials, *(["earth"] if spec.lighting.earth_view is not None else [])],
        "render_time_s": round(t_render_s, 3),
        "stage_cpu_s": {k: round(v, 3) for k, v in stages["cpu_s"].items()},
        "stage_wall_s": {k: round(v, 3) for k, v in stages["wall_s"].items()},
        "tables": {n: parquet_hash(work / n) for n in ("truth.parquet", "frames.parquet")},
        "files": record_files(work, exclude=("manifest.json",)),
        "environment": environment(),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    manifest["manifest_sha256"] = manifest_digest(manifest)
    atomic_write_json(work / "manifest.json", manifest)
