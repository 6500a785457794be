"""Geometric accuracy of rendered sequences: dot centroids against cv2.projectPoints and depth
against the truth, printed per frame and eye (the figures behind tests/test_render_geometry.py).

    .venv/bin/python benchmarks/geometry.py
    .venv/bin/python benchmarks/geometry.py --distortion -0.25 0.08 0.001 -0.001 0 --boresight-deg 12 8
      (a distorting lens in both cameras, the target off-centre where the distortion is strong)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness.core import se3
from renderers.assets import build_target_model
from tests.render_helpers import dot_centroid, projected_dots, render
from tests.test_render_geometry import SPEC


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--distortion", type=float, nargs=5, metavar=("K1", "K2", "P1", "P2", "K3"))
    ap.add_argument("--boresight-deg", type=float, nargs=2, metavar=("YAW", "PITCH"), default=(0.0, 0.0))
    args = ap.parse_args()
    spec = {**SPEC, "rig": dict(SPEC["rig"])}
    spec["rig"]["boresight_yaw_deg"], spec["rig"]["boresight_pitch_deg"] = args.boresight_deg
    if args.distortion:
        spec["rig"]["distortion_left"] = spec["rig"]["distortion_right"] = tuple(args.distortion)
    seq = render("short_capture", spec, Path(tempfile.mkdtemp()))
    print(f"distortion {args.distortion or 'none'}, boresight {args.boresight_deg} deg")
    model = build_target_model("radarsat")
    print("frame  range_m  eye    centroid RMS px  max px  depth max err mm")
    for i in range(len(seq)):
        t = seq.truth(i)
        for eye in ("left", "right"):
            img = getattr(seq.frame(i), eye)
            uv, r_px = projected_dots(seq, i, eye, model)
            inside = (seq.rig.left if eye == "left" else seq.rig.right).in_image(uv, margin_px=r_px.max() + 6)
            if not inside.all():
                print(f"{i:5d}  {'':7s}  {eye:5s}  {(~inside).sum()} of {len(uv)} dots off the image: skipped")
                if not inside.any():
                    continue
            uv, r_px = uv[inside], r_px[inside]
            found = np.array([dot_centroid(img, p, r) for p, r in zip(uv, r_px, strict=True)])
            err = np.linalg.norm(found - uv, axis=1)
            T = t.T_left_target if eye == "left" else t.T_right_target
            intr = seq.rig.left if eye == "left" else seq.rig.right
            depth = seq.depth(i, eye)
            n_cam = T[:3, :3] @ model.visual_target.normal_target
            derr = []
            for p_t, (u, v) in zip(model.visual_target.dots_target_m[inside], uv, strict=True):
                px = np.array([round(u), round(v)], dtype=float)
                ray = intr.rays(px[None])[0]
                c = se3.transform_points(T, p_t[None])[0]
                derr.append(abs(depth[int(px[1]), int(px[0])] - ray[2] * np.dot(n_cam, c) / np.dot(n_cam, ray)))
            print(
                f"{i:5d}  {t.range_m:7.2f}  {eye:5s}  {np.sqrt(np.mean(err**2)):15.3f}  {err.max():6.3f}"
                f"  {1000 * max(derr):16.4f}"
            )


if __name__ == "__main__":
    main()
