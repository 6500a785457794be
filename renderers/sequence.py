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

from harness.core.provenance import content_hash, environment, file_sha256
from harness.core.types import TargetModel
from renderers import sensor as sm
from renderers.base import Renderer
from renderers.preview import contact_sheet, preview_indices, write_contact_sheet
from renderers.sequence_io import (
    EYES,
    SCHEMA_VERSION,
    atomic_write_bytes,
    atomic_write_json,
    frame_name,
    truth_table,
    write_parquet,
    write_png16,
)
from scenarios.scenario import Scenario

SENSOR_MODEL_VERSION = "sensor-1"


def model_hash(model: TargetModel) -> str:
    h = hashlib.sha256()
    for a in (model.vertices_m.astype(np.float64), model.faces.astype(np.int64), model.part_of_face.astype(np.int64)):
        h.update(a.tobytes())
    h.update(json.dumps(model.part_materials, sort_keys=True).encode())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class SequenceKeys:
    radiance_hash: str
    sequence_hash: str
    spec: dict
    model_hash: str


def sequence_keys(sc: Scenario, renderer_version: str, variant: str) -> SequenceKeys:
    spec = sc.spec.model_dump(mode="json")
    mh = model_hash(sc.model)
    radiance_key = {k: v for k, v in spec.items() if k != "sensor"}
    rhash = content_hash({"spec": radiance_key, "renderer": renderer_version, "variant": variant, "model": mh})
    shash = content_hash(
        {"radiance": rhash, "sensor": spec["sensor"], "sensor_model": SENSOR_MODEL_VERSION, "schema": SCHEMA_VERSION}
    )
    return SequenceKeys(rhash, shash, spec, mh)


def save_radiance(path: Path, radiance: np.ndarray) -> None:
    """Uncompressed float32 .npy (about 1 ms; zlib would cost 40-50 ms a 1024x768 image)."""
    import io

    buf = io.BytesIO()
    np.save(buf, radiance.astype(np.float32))
    atomic_write_bytes(path, buf.getvalue())


def load_radiance(path: Path) -> np.ndarray | None:
    try:
        return np.load(path)
    except (OSError, ValueError, EOFError):
        return None  # missing or truncated: render again


def _is_sequence(root: Path) -> bool:
    try:
        return json.loads((root / "manifest.json").read_text()).get("kind") == "sequence"
    except (OSError, ValueError, AttributeError):
        return False


def manifest_matches(root: Path, keys: SequenceKeys) -> bool:
    try:
        m = json.loads((root / "manifest.json").read_text())
    except (OSError, ValueError):
        return False
    return (
        m.get("schema_version") == SCHEMA_VERSION
        and m.get("sequence_hash") == keys.sequence_hash
        and m.get("spec") == keys.spec
        and m.get("model", {}).get("hash") == keys.model_hash
    )


def render_sequence(
    sc: Scenario,
    cache_root: Path,
    make_renderer: Callable[[], Renderer],
    renderer_version: str,
    variant: str,
    progress: bool = True,
    out_dir: Path | None = None,
) -> tuple[Path, bool]:
    """Render (or re-use) the sequence of a scenario. Returns (directory, reused)."""
    keys = sequence_keys(sc, renderer_version, variant)
    final = Path(out_dir) if out_dir else cache_root / "sequences" / keys.sequence_hash
    if final.exists():
        if manifest_matches(final, keys):
            return final, True
        if not _is_sequence(final):  # never delete a folder that proxbench did not write
            raise FileExistsError(f"out: {final} exists and is not a proxbench sequence")
        print(f"warning: {final} does not match this spec; rendering it again", file=sys.stderr)
        shutil.rmtree(final)
    rad_final = cache_root / "radiance" / keys.radiance_hash
    rad_dir = rad_final if rad_final.exists() else cache_root / "radiance" / (keys.radiance_hash + ".partial")
    work = final.with_name(final.name + ".partial")
    for eye in EYES:
        (work / eye).mkdir(parents=True, exist_ok=True)
        (rad_dir / eye).mkdir(parents=True, exist_ok=True)
    spec = sc.spec
    renderer = None
    rows = []
    bar = progress_bar(sc.n_frames, progress, f"render {spec.name}")
    t_render = 0.0
    for i in range(sc.n_frames):
        rad = {eye: load_radiance(rad_dir / eye / frame_name(i, "npy")) for eye in EYES}
        seeds = {eye: sm.render_seed(spec.seed, i, k) for k, eye in enumerate(EYES)}
        if any(r is None for r in rad.values()):
            renderer = renderer or make_renderer()
            t0 = time.perf_counter()
            renderer.set_frame(i)
            for eye in EYES:
                if rad[eye] is None:
                    rad[eye] = renderer.render(eye, seeds[eye])
                    save_radiance(rad_dir / eye / frame_name(i, "npy"), rad[eye])
            t_render += time.perf_counter() - t0
        exposure = sm.auto_exposure_ms(rad["left"], spec.sensor)
        row = {"frame": i, "t_s": float(sc.t_s[i]), "exposure_ms": exposure}
        for k, eye in enumerate(EYES):
            dn = sm.expose(rad[eye], exposure, spec.sensor, sm.sensor_rng(spec.seed, i, k))
            write_png16(work / eye / frame_name(i, "png"), dn, spec.sensor.bit_depth)
            row[f"render_seed_{eye}"] = seeds[eye]
            row[f"saturated_fraction_{eye}"] = float(np.mean(dn == (1 << spec.sensor.bit_depth) - 1))
        if spec.render.depth or spec.render.mask:
            renderer = renderer or make_renderer()
            _write_aovs(renderer, work, i, spec.render.depth, spec.render.mask)
        rows.append(row)
        bar.update(1)
    bar.close()
    if rad_dir != rad_final:
        atomic_write_json(
            rad_dir / "manifest.json",
            {"radiance_hash": keys.radiance_hash, "spec": keys.spec, "renderer": renderer_version, "variant": variant},
        )
        rad_dir.rename(rad_final)
    _finish(sc, keys, work, rows, renderer_version, variant, t_render)
    if final.exists():  # another process finished first: keep theirs
        shutil.rmtree(work)
    else:
        work.rename(final)
    return final, False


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
) -> None:
    from renderers.sequence_io import read_png16

    spec = sc.spec
    truths = [sc.truth(i) for i in range(sc.n_frames)]
    write_parquet(work / "truth.parquet", truth_table(truths))
    write_parquet(work / "frames.parquet", pd.DataFrame(rows))
    atomic_write_json(work / "rig.json", sc.rig.to_dict())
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
        "mask_labels": ["sky", *materials],
        "render_time_s": round(t_render_s, 3),
        "files": {n: file_sha256(work / n) for n in ("truth.parquet", "frames.parquet", "rig.json")},
        "environment": environment(),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    atomic_write_json(work / "manifest.json", manifest)


class _NoBar:
    def update(self, n: int) -> None: ...
    def close(self) -> None: ...


def progress_bar(total: int, enabled: bool, desc: str):
    """A tqdm bar on stderr, or a silent stand-in."""
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame", file=sys.stderr, dynamic_ncols=True)
