"""Sequences on disk (ARCHITECTURE section 6): layout, atomic writes, and the reader.

<root>/manifest.json  resolved spec, hashes, versions, seed (written last)
<root>/rig.json       OpenCV intrinsics and extrinsics
<root>/truth.parquet  per-frame ground truth (one row per frame)
<root>/frames.parquet per-frame capture data: exposure, render seeds, saturation
<root>/left|right/NNNNNN.png   16-bit PNG; DN = value >> (16 - bit_depth)
<root>/depth/left|right/NNNNNN.npy  float32 z-depth in metres (optional)
<root>/mask/left|right/NNNNNN.png   uint8 material index + 1, 0 = sky (optional)
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from harness.core.camera import StereoRig
from harness.core.types import FrameTruth, StereoFrame

SCHEMA_VERSION = 1
EYES = ("left", "right")


def frame_name(i: int, ext: str) -> str:
    return f"{i:06d}.{ext}"


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file in the same folder, then rename over ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_json(path: Path, obj: object) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True, default=_jsonable) + "\n").encode())


def _jsonable(o: object) -> object:
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(type(o).__name__)


def write_png16(path: Path, dn: np.ndarray, bit_depth: int) -> None:
    ok, buf = cv2.imencode(".png", (dn.astype(np.uint16) << (16 - bit_depth)), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise OSError(f"PNG encoding failed for {path}")
    atomic_write_bytes(path, buf.tobytes())


def read_png16(path: Path, bit_depth: int) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FileNotFoundError(path)
    return (img >> (16 - bit_depth)).astype(np.uint16)


def write_parquet(path: Path, df: pd.DataFrame) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        df.to_parquet(tmp, index=False)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def truth_table(truths: list[FrameTruth]) -> pd.DataFrame:
    """One row per frame; 4x4 transforms as 16-element row-major lists."""
    return pd.DataFrame(
        {
            "frame": [t.index for t in truths],
            "t_s": [t.t_s for t in truths],
            "T_left_target": [t.T_left_target.ravel().tolist() for t in truths],
            "T_right_target": [t.T_right_target.ravel().tolist() for t in truths],
            "range_m": [t.range_m for t in truths],
            "range_centre_m": [t.range_centre_m for t in truths],
            "range_interface_m": [t.range_interface_m for t in truths],
            "sun_dir_left": [t.sun_dir_left.tolist() for t in truths],
            "earth_dir_left": [t.earth_dir_left.tolist() for t in truths],
            "sun_fraction": [t.sun_fraction for t in truths],
            "eclipse": [t.eclipse for t in truths],
            "sun_phase_deg": [t.sun_phase_deg for t in truths],
            "dots_visible_left": [t.dots_visible_left.tolist() for t in truths],
            "dots_visible_right": [t.dots_visible_right.tolist() for t in truths],
        }
    )


def truth_from_row(row: pd.Series) -> FrameTruth:
    return FrameTruth(
        index=int(row["frame"]),
        t_s=float(row["t_s"]),
        T_left_target=np.asarray(row["T_left_target"], dtype=float).reshape(4, 4),
        T_right_target=np.asarray(row["T_right_target"], dtype=float).reshape(4, 4),
        range_m=float(row["range_m"]),
        range_centre_m=float(row["range_centre_m"]),
        range_interface_m=float(row["range_interface_m"]),
        sun_dir_left=np.asarray(row["sun_dir_left"], dtype=float),
        earth_dir_left=np.asarray(row["earth_dir_left"], dtype=float),
        sun_fraction=float(row["sun_fraction"]),
        sun_phase_deg=float(row["sun_phase_deg"]),
        dots_visible_left=np.asarray(row["dots_visible_left"], dtype=bool),
        dots_visible_right=np.asarray(row["dots_visible_right"], dtype=bool),
    )


class SequenceReader:
    """Reads a finished sequence directory; yields (StereoFrame, FrameTruth) per frame."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        mpath = self.root / "manifest.json"
        if not mpath.is_file():
            raise FileNotFoundError(f"{self.root} is not a finished sequence (no manifest.json)")
        self.manifest = json.loads(mpath.read_text())
        if self.manifest.get("schema_version") != SCHEMA_VERSION:
            raise ValueError(
                f"{self.root}: schema version {self.manifest.get('schema_version')}, this reader knows {SCHEMA_VERSION}"
            )
        self.rig = StereoRig.from_dict(json.loads((self.root / "rig.json").read_text()))
        self.truth_df = pd.read_parquet(self.root / "truth.parquet")
        self.frames_df = pd.read_parquet(self.root / "frames.parquet")
        self.bit_depth = int(self.manifest["image"]["bit_depth"])

    def __len__(self) -> int:
        return len(self.truth_df)

    def frame(self, i: int) -> StereoFrame:
        row = self.frames_df.iloc[i]
        return StereoFrame(
            index=i,
            t_s=float(row["t_s"]),
            left=read_png16(self.root / "left" / frame_name(i, "png"), self.bit_depth),
            right=read_png16(self.root / "right" / frame_name(i, "png"), self.bit_depth),
            exposure_ms=float(row["exposure_ms"]),
            bit_depth=self.bit_depth,
        )

    def truth(self, i: int) -> FrameTruth:
        return truth_from_row(self.truth_df.iloc[i])

    def depth(self, i: int, eye: str = "left") -> np.ndarray:
        return np.load(self.root / "depth" / eye / frame_name(i, "npy"))

    def mask(self, i: int, eye: str = "left") -> np.ndarray:
        return cv2.imread(str(self.root / "mask" / eye / frame_name(i, "png")), cv2.IMREAD_UNCHANGED)

    def __iter__(self) -> Iterator[tuple[StereoFrame, FrameTruth]]:
        for i in range(len(self)):
            yield self.frame(i), self.truth(i)
