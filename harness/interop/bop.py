"""The BOP format (Hodan et al., ECCV 2018; bop_toolkit ``docs/bop_datasets_format.md``), both ways.

Export: one BOP dataset per sequence, one split per camera (``test_left``, ``test_right``), one scene
(``000000``) each, image ids = frame numbers. The model is the target (``obj_id`` 1), in the target
frame (proxbench's: not re-centred on its bounding box, so that poses stay ``T_cam_target``):

- ``models/obj_000001.ply`` (ASCII, mm, vertex normals) and ``models/models_info.json`` (diameter,
  bounding box, no symmetries: the mockups have none); ``models_eval/obj_000001.ply``: the points
  proxbench's ADD averages over (mm), so that bop_toolkit's errors on them equal ours;
- ``scene_camera.json``: ``cam_K`` (row-major), ``depth_scale`` (mm per depth unit);
  ``scene_gt.json``: ``cam_R_m2c`` (row-major) and ``cam_t_m2c`` (mm) = T_eye_target;
- ``scene_gt_info.json``: ``bbox_obj`` from the projected model vertices (it may leave the image,
  as in bop_toolkit), and, where the sequence has masks, ``bbox_visib``, ``px_count_all`` (mask
  pixels: nothing occludes the target), ``px_count_valid`` (with depth), ``px_count_visib`` and
  ``visib_fract``;
- ``gray/``: the sequence's 16-bit PNGs, byte for byte (DN << (16 - bit_depth));
  ``depth/``: uint16 PNG, depth_mm = value * depth_scale, 0 = none; ``mask/`` and ``mask_visib/``.

``read_scene`` loads a scene folder back (any BOP scene with these files) as a truth source.
Results: ``write_results_csv`` writes the BOP19 CSV (``scene_id,im_id,obj_id,score,R,t,time``).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from harness.core.seqlayout import EYES, SequenceReader, frame_name, image_relpath

OBJ_ID = 1
SCENE = "000000"
DEPTH_SCALES = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0)  # mm per unit: the finest that fits uint16


def split_dir(out: Path, eye: str) -> Path:
    return Path(out) / f"test_{eye}" / SCENE


def export_bop(seq: SequenceReader, out: Path) -> Path:
    out = Path(out)
    model = seq.model()
    _write_models(out / "models", model["vertices_m"], model["faces"])
    _write_eval_points(out / "models_eval", model["scoring_points_m"])
    for eye in EYES:
        _write_split(seq, eye, split_dir(out, eye), model["vertices_m"])
    (out / "dataset_info.md").write_text(_INFO.format(name=seq.root.name, bits=seq.bit_depth))
    return out


def depth_scale_for(depth_m: np.ndarray) -> float:
    """The finest ``DEPTH_SCALES`` step (mm per unit) at which the frame's farthest depth fits uint16."""
    d = depth_m[np.isfinite(depth_m) & (depth_m > 0)]
    far_mm = float(d.max()) * 1000.0 if len(d) else 0.0
    return next((s for s in DEPTH_SCALES if far_mm / s <= 65535), DEPTH_SCALES[-1])


def depth_png(depth_m: np.ndarray, scale: float) -> np.ndarray:
    """uint16 depth units (depth_mm = value * scale), rounded from float64; 0 where there is none."""
    depth_m = np.asarray(depth_m, np.float64)
    ok = np.isfinite(depth_m) & (depth_m > 0)
    return np.where(ok, np.rint(np.where(ok, depth_m, 0) * 1000.0 / scale), 0).clip(0, 65535).astype(np.uint16)


def _write_split(seq: SequenceReader, eye: str, d: Path, verts_m: np.ndarray) -> None:
    import cv2

    cam = seq.rig_true.left if eye == "left" else seq.rig_true.right  # ground truth: the rendering rig
    has_depth = all(f"depth/{eye}/{frame_name(i, 'npy')}" in seq.files for i in range(len(seq)))
    has_mask = all(f"mask/{eye}/{frame_name(i, 'png')}" in seq.files for i in range(len(seq)))
    for sub in ("gray", *(["depth"] if has_depth else []), *(["mask", "mask_visib"] if has_mask else [])):
        (d / sub).mkdir(parents=True, exist_ok=True)
    scene_cam, scene_gt, gt_info = {}, {}, {}
    for i in range(len(seq)):
        key = str(i)
        shutil.copyfile(seq.root / image_relpath(eye, i), d / "gray" / frame_name(i, "png"))
        T = np.asarray(seq.truth_df.iloc[i][f"T_{eye}_target"], float).reshape(4, 4)
        scale = 1.0
        depth = seq.depth(i, eye) if has_depth else None
        if depth is not None:
            scale = depth_scale_for(depth)
            cv2.imwrite(str(d / "depth" / frame_name(i, "png")), depth_png(depth, scale))
        scene_cam[key] = {"cam_K": cam.K.ravel().tolist(), "depth_scale": scale}
        scene_gt[key] = [
            {"cam_R_m2c": T[:3, :3].ravel().tolist(), "cam_t_m2c": (T[:3, 3] * 1000.0).tolist(), "obj_id": OBJ_ID}
        ]
        p_cam = verts_m @ T[:3, :3].T + T[:3, 3]
        info = {"bbox_obj": _bbox(cam.project(p_cam[p_cam[:, 2] > 1e-6]))}
        if has_mask:
            m = seq.mask(i, eye) > 0
            for sub in ("mask", "mask_visib"):
                cv2.imwrite(str(d / sub / f"{i:06d}_000000.png"), m.astype(np.uint8) * 255)
            info |= _pixel_counts(m, depth)
        gt_info[key] = [info]
    for name, obj in (("scene_camera", scene_cam), ("scene_gt", scene_gt), ("scene_gt_info", gt_info)):
        (d / f"{name}.json").write_text(json.dumps(obj, indent=1))
    (d.parent.parent / f"camera_{eye}.json").write_text(
        json.dumps(
            {
                "cx": cam.cx_px,
                "cy": cam.cy_px,
                "depth_scale": 1.0,
                "fx": cam.fx_px,
                "fy": cam.fy_px,
                "height": cam.height_px,
                "width": cam.width_px,
            },
            indent=1,
        )
    )


def _bbox(uv: np.ndarray) -> list[int]:
    """(x, y, width, height) of pixel positions, as bop_toolkit's ``misc.calc_2d_bbox``."""
    if len(uv) == 0:
        return [-1, -1, -1, -1]
    lo, hi = np.floor(uv.min(axis=0)), np.floor(uv.max(axis=0))
    return [int(lo[0]), int(lo[1]), int(hi[0] - lo[0]), int(hi[1] - lo[1])]


def _pixel_counts(mask: np.ndarray, depth: np.ndarray | None) -> dict:
    n = int(mask.sum())
    ys, xs = np.nonzero(mask)
    box = [int(xs.min()), int(ys.min()), int(xs.max() - xs.min()), int(ys.max() - ys.min())] if n else [-1, -1, -1, -1]
    valid = n if depth is None else int((mask & np.isfinite(depth) & (depth > 0)).sum())
    return {
        "bbox_visib": box,
        "px_count_all": n,
        "px_count_valid": valid,
        "px_count_visib": n,
        "visib_fract": 1.0 if n else 0.0,
    }


def _write_models(d: Path, verts_m: np.ndarray, faces: np.ndarray) -> None:
    import trimesh

    d.mkdir(parents=True, exist_ok=True)
    mesh = trimesh.Trimesh(verts_m * 1000.0, faces, process=False)
    (d / f"obj_{OBJ_ID:06d}.ply").write_bytes(mesh.export(file_type="ply", encoding="ascii", vertex_normal=True))
    v = mesh.vertices
    hull = mesh.convex_hull.vertices if len(v) > 3 else v
    diam = float(np.max(np.linalg.norm(hull[:, None] - hull[None], axis=-1)))
    lo, size = v.min(axis=0), v.max(axis=0) - v.min(axis=0)
    info = {
        "diameter": diam,
        **{f"min_{a}": float(lo[k]) for k, a in enumerate("xyz")},
        **{f"size_{a}": float(size[k]) for k, a in enumerate("xyz")},
    }
    (d / "models_info.json").write_text(json.dumps({str(OBJ_ID): info}, indent=1))


def _write_eval_points(d: Path, points_m: np.ndarray) -> None:
    """``models_eval/``: the points proxbench's ADD / ADD-S average over, as a vertex-only PLY (mm),
    so that bop_toolkit's ``pose_error.add(R_e, t_e, R_g, t_g, pts)`` on them is our ``add`` x 1000."""
    d.mkdir(parents=True, exist_ok=True)
    pts = np.asarray(points_m, float) * 1000.0
    props = "".join(f"property double {a}\n" for a in "xyz")
    head = f"ply\nformat ascii 1.0\nelement vertex {len(pts)}\n{props}end_header\n"
    body = "\n".join(" ".join(f"{v:.17g}" for v in p) for p in pts)
    (d / f"obj_{OBJ_ID:06d}.ply").write_text(head + body + "\n")


def read_scene(scene_dir: Path, obj_id: int = OBJ_ID) -> dict[str, np.ndarray]:
    """A BOP scene folder as arrays: ``im_ids`` (N,), ``K`` (N, 3, 3), ``depth_scale`` (N,) and
    ``T_cam_model`` (N, 4, 4) in metres for ``obj_id`` (its first instance per image)."""
    d = Path(scene_dir)
    cams = json.loads((d / "scene_camera.json").read_text())
    gts = json.loads((d / "scene_gt.json").read_text())
    ids = sorted(int(k) for k in gts)
    K, scale, T = [], [], []
    for i in ids:
        c = cams[str(i)]
        g = next((g for g in gts[str(i)] if int(g["obj_id"]) == obj_id), None)
        if g is None:
            raise ValueError(f"{d}: image {i} has no instance of object {obj_id}")
        K.append(np.array(c["cam_K"], float).reshape(3, 3))
        scale.append(float(c.get("depth_scale", 1.0)))
        M = np.eye(4)
        M[:3, :3] = np.array(g["cam_R_m2c"], float).reshape(3, 3)
        M[:3, 3] = np.array(g["cam_t_m2c"], float) / 1000.0
        T.append(M)
    return {"im_ids": np.array(ids), "K": np.array(K), "depth_scale": np.array(scale), "T_cam_model": np.array(T)}


def write_results_csv(path: Path, frames, T_cam_target: np.ndarray, score=None, time_s=None) -> Path:
    """BOP19 results, one line per frame with a pose: R row-major, t in mm, time in s (-1: unknown)."""
    lines = ["scene_id,im_id,obj_id,score,R,t,time"]
    for k, f in enumerate(frames):
        T = T_cam_target[k]
        R = " ".join(f"{v:.17g}" for v in T[:3, :3].ravel())
        t = " ".join(f"{v:.17g}" for v in T[:3, 3] * 1000.0)
        s = 1.0 if score is None else float(score[k])
        ts = -1.0 if time_s is None or not np.isfinite(time_s[k]) else float(time_s[k])
        lines.append(f"{int(SCENE)},{int(f)},{OBJ_ID},{s:.17g},{R},{t},{ts:.17g}")
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


_INFO = """# proxbench export of sequence {name}

One BOP dataset, one split per camera of the stereo rig (`test_left`, `test_right`), one scene
(`000000`); image id = proxbench frame number. Object 1 is the target, in proxbench's target frame
(not re-centred on its bounding box), so `cam_R_m2c`, `cam_t_m2c` (mm) are T_eye_target.
Camera frame: OpenCV (x right, y down, z forward). Units: mm (models, translations, depth x
depth_scale). `gray/` holds 16-bit PNGs whose top {bits} bits are the sensor's DN.
"""
