"""proxbench's built-in pipeline as an external estimator: the reference client of the protocol in
``harness/interop/protocol.py``. Run it as ``proxbench run SCENARIO --estimator
"python examples/builtin_client.py --variant default"``; any program that reads and writes these
lines can take its place (a C++ flight build, a ROS 2 bridge, a network)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np


def build(first: dict, variant_name: str, cache: Path):
    """The built-in pipeline for the rig and target named on the first line."""
    from harness.core.camera import StereoRig
    from harness.experiment import build_pipeline, load_variant_or_fail
    from renderers.assets.mockups import build_target_model

    rig = StereoRig.from_dict(json.loads(Path(first["rig"]).read_text()))
    model = build_target_model(first["target"]["mockup"], first["target"].get("params"))
    return build_pipeline(load_variant_or_fail(variant_name), model, rig, cache)


def image(path: str, bit_depth: int) -> np.ndarray:
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint16:
        raise ValueError(f"{path}: not a 16-bit image")
    return (img >> (16 - bit_depth)).astype(np.uint16)


def reply(est) -> dict:
    out = {"frame": est.index, "status": est.status.value, "mode": str(est.mode), "reason": est.reason}
    out |= {"confidence": est.confidence, "stage_ms": est.stage_ms}
    if est.T_cam_target is not None:
        out["T_cam_target"] = np.asarray(est.T_cam_target, float).ravel().tolist()
    return out


def main() -> int:
    from harness.core.types import StereoFrame

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--variant", default="default")
    ap.add_argument("--cache", type=Path, default=Path("cache"), help="the model cache (closest-point grid)")
    args = ap.parse_args()
    pipeline = None
    for line in sys.stdin:
        msg = json.loads(line)
        if pipeline is None:
            pipeline = build(msg, args.variant, args.cache)
        bits = int(msg["bit_depth"])
        frame = StereoFrame(
            index=int(msg["frame"]),
            t_s=float(msg["t_s"]),
            left=image(msg["left"], bits),
            right=image(msg["right"], bits),
            exposure_ms=float(msg["exposure_ms"]),
            bit_depth=bits,
        )
        print(json.dumps(reply(pipeline.step(frame))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
