"""A BOP scene as a proxbench truth source: ``proxbench import-bop SCENE --out SEQ``.

The scene's ``scene_gt.json`` and ``scene_camera.json`` (and the object's model) become a truth-only
sequence folder (manifest with hashes, rig.json, truth.parquet, frames.parquet, model.npz; no
images), which ``proxbench score`` scores estimates against like any sequence:

- frame k is the scene's k-th image id in increasing order (``manifest.bop.im_ids`` keeps them;
  BOP19 results name images by im_id and are mapped back); ``t_s = im_id / fps``;
- ``T_left_target`` = (cam_R_m2c, cam_t_m2c / 1000) of the object (its first instance per image);
  the rig is one camera (K of the first image; every image must share it), the right eye a copy;
- ``range_m`` (and the centre / interface ranges) = |cam_t_m2c| / 1000: the distance to the model's
  origin (BOP models are centred on their bounding box);
- model: ``models/obj_ID.ply`` (mm) for the mesh; ADD / ADD-S average over
  ``models_eval/obj_ID.ply`` vertices when it exists (as in bop_toolkit), else 2000 points sampled
  on the mesh with seed 0.
"""

from __future__ import annotations

import io
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd

from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.errors import UsageError
from harness.core.fileio import atomic_write_bytes, atomic_write_json, atomic_write_parquet, parquet_hash, record_files
from harness.core.seqlayout import MODEL_FILE, SCHEMA_VERSION, manifest_digest
from harness.interop.bop import read_scene

N_SCORING_POINTS = 2000


def import_bop_scene(scene_dir: Path, out: Path, obj_id: int = 1, fps: float = 1.0, image_size=None) -> Path:
    """Write the truth-only sequence of a BOP scene folder (``.../test/000001``) into ``out``."""
    scene_dir, out = Path(scene_dir), Path(out)
    if out.exists():
        raise UsageError(f"import-bop: {out} exists")
    sc = read_scene(scene_dir, obj_id)
    K = sc["K"]
    if not np.allclose(K, K[0], rtol=0, atol=1e-9):
        raise UsageError(f"{scene_dir}: the images have different K; a proxbench sequence has one camera")
    w, h = image_size or _image_size(scene_dir)
    cam = CameraIntrinsics(w, h, K[0][0, 0], K[0][1, 1], K[0][0, 2], K[0][1, 2])
    rig = StereoRig(cam, cam, np.eye(4))
    models = _models_dir(scene_dir)
    out.mkdir(parents=True)
    atomic_write_json(out / "rig.json", rig.to_dict())
    T = sc["T_cam_model"]
    t_s = sc["im_ids"] / float(fps)
    atomic_write_parquet(out / "truth.parquet", _truth(T, t_s))
    frames = pd.DataFrame({"frame": np.arange(len(T)), "t_s": t_s, "exposure_ms": np.nan})
    atomic_write_parquet(out / "frames.parquet", frames)
    atomic_write_bytes(out / MODEL_FILE, _model_npz(models, obj_id))
    _manifest(out, scene_dir, sc["im_ids"], obj_id, fps)
    return out


def _truth(T: np.ndarray, t_s: np.ndarray) -> pd.DataFrame:
    r = np.linalg.norm(T[:, :3, 3], axis=1)
    n = len(T)
    nan3 = [[np.nan] * 3] * n
    return pd.DataFrame(
        {
            "frame": np.arange(n),
            "t_s": t_s,
            "T_left_target": [x.ravel().tolist() for x in T],
            "T_right_target": [x.ravel().tolist() for x in T],
            "range_m": r,
            "range_centre_m": r,
            "range_interface_m": r,
            "sun_dir_left": nan3,
            "earth_dir_left": nan3,
            "sun_fraction": np.nan,
            "eclipse": False,
            "sun_phase_deg": np.nan,
            "dots_visible_left": [[]] * n,
            "dots_visible_right": [[]] * n,
        }
    )


def _models_dir(scene_dir: Path) -> Path:
    for d in (scene_dir.parent.parent, scene_dir.parent.parent.parent):
        if (d / "models").is_dir():
            return d
    raise UsageError(f"{scene_dir}: no models/ folder in the dataset above it")


def _model_npz(root: Path, obj_id: int) -> bytes:
    import trimesh

    name = f"obj_{obj_id:06d}.ply"
    mesh = trimesh.load(root / "models" / name, process=False, force="mesh")
    V, F = np.asarray(mesh.vertices, float) / 1000.0, np.asarray(mesh.faces, np.int64)
    eval_ply = root / "models_eval" / name
    if eval_ply.is_file():
        pts = np.asarray(trimesh.load(eval_ply, process=False).vertices, float) / 1000.0
    else:
        pts = trimesh.sample.sample_surface(trimesh.Trimesh(V, F, process=False), N_SCORING_POINTS, seed=0)[0]
    buf = io.BytesIO()
    np.savez(buf, vertices_m=V, faces=F, edges=np.zeros((0, 2), np.int64), scoring_points_m=np.asarray(pts, float))
    return buf.getvalue()


def _image_size(scene_dir: Path) -> tuple[int, int]:
    import cv2

    for sub in ("gray", "rgb"):
        files = sorted((scene_dir / sub).glob("*.png")) + sorted((scene_dir / sub).glob("*.jpg"))
        if files:
            img = cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED)
            return int(img.shape[1]), int(img.shape[0])
    raise UsageError(f"{scene_dir}: no gray/ or rgb/ image to take the size from: give --image-size WxH")


def _manifest(out: Path, scene_dir: Path, im_ids: np.ndarray, obj_id: int, fps: float) -> None:
    spec = {"name": f"bop-{scene_dir.parent.name}-{scene_dir.name}", "source": "bop"}
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "kind": "sequence",
        "sequence_hash": None,
        "spec": spec,
        "seed": None,
        "n_frames": len(im_ids),
        "images": False,
        "bop": {"scene": str(scene_dir.resolve()), "obj_id": obj_id, "im_ids": [int(i) for i in im_ids], "fps": fps},
        "image": {"bit_depth": 16, "png_shift": 0, "convention": "opencv"},
        "tables": {n: parquet_hash(out / n) for n in ("truth.parquet", "frames.parquet")},
        "files": record_files(out, exclude=("manifest.json",)),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    manifest["manifest_sha256"] = manifest_digest(manifest)
    atomic_write_json(out / "manifest.json", manifest)
