"""SPEED+ / Kelvins (Park et al. 2022; ESA's speed-utils): camera.json, per-frame labels, submissions.

SPEED's ``q_vbs2tango`` (scalar first) and ``r_Vo2To_vbs`` (metres) place the Tango (target) frame in
the VBS (camera) frame. speed-utils projects a target point as ``K (quat2dcm(q)^T p + r)``, and its
``quat2dcm(q)`` is the transpose of the Hamilton rotation matrix of q, so R_cam_target = R(q):
q_vbs2tango is the Hamilton quaternion of R_cam_target and r_Vo2To_vbs is t_cam_target, with the
VBS frame the OpenCV camera frame (x right, y down, z along the boresight). Left camera only, as
SPEED+ is monocular.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from harness.core import se3
from harness.core.seqlayout import SequenceReader, image_relpath
from harness.interop.estimates_io import kelvins_filename


def labels(frames, T_cam_target: np.ndarray) -> list[dict]:
    return [
        {
            "filename": kelvins_filename(f),
            "q_vbs2tango_true": se3.rotmat_to_quat(T[:3, :3]).tolist(),
            "r_Vo2To_vbs_true": T[:3, 3].tolist(),
        }
        for f, T in zip(frames, T_cam_target, strict=True)
    ]


def export_speedplus(seq: SequenceReader, out: Path) -> Path:
    out = Path(out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    cam = seq.rig.left
    camera = {
        "Nu": cam.width_px,
        "Nv": cam.height_px,
        "fx_px": cam.fx_px,
        "fy_px": cam.fy_px,
        "ccx": cam.cx_px,
        "ccy": cam.cy_px,
        "cameraMatrix": cam.K.tolist(),
        "distCoeffs": list(cam.dist),
    }
    (out / "camera.json").write_text(json.dumps(camera, indent=1))
    T = seq.poses("left")
    frames = seq.truth_df["frame"].to_numpy()
    for f in frames:
        shutil.copyfile(seq.root / image_relpath("left", int(f)), out / "images" / kelvins_filename(f))
    (out / "test.json").write_text(json.dumps(labels(frames, T), indent=1))
    return out


def write_submission(path: Path, frames, T_cam_target: np.ndarray) -> Path:
    """A Kelvins submission: ``filename, q0..q3, x, y, z`` per frame with a pose (no header)."""
    rows = []
    for f, T in zip(frames, T_cam_target, strict=True):
        vals = [*se3.rotmat_to_quat(T[:3, :3]), *T[:3, 3]]
        rows.append(",".join([kelvins_filename(f), *(f"{v:.17g}" for v in vals)]))
    Path(path).write_text("\n".join(rows) + "\n")
    return Path(path)
