"""Sequences on disk (ARCHITECTURE section 6): layout, atomic writes, and the reader.

<root>/manifest.json  resolved spec, hashes, versions, seed (written last)
<root>/rig.json       OpenCV intrinsics and extrinsics
<root>/truth.parquet  per-frame ground truth (one row per frame)
<root>/frames.parquet per-frame capture data: exposure, render seeds, saturation
<root>/model.npz      the target's mesh, feature edges and the surface points scoring uses
<root>/left|right/NNNNNN.png   16-bit PNG; DN = value >> (16 - bit_depth)
<root>/depth/left|right/NNNNNN.npy  float32 z-depth in metres (optional)
<root>/mask/left|right/NNNNNN.png   uint8 material index + 1, 0 = sky (optional)
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from harness.core.camera import StereoRig
from harness.core.fileio import (  # noqa: F401 (the writers are re-exported)
    DamagedFileError,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_parquet,
    check_bytes,
    check_sizes,
)
from harness.core.seqlayout import EYES, MODEL_FILE, frame_name, image_relpath  # noqa: F401 (re-exported)
from harness.core.types import FrameTruth, StereoFrame

SCHEMA_VERSION = 3
# EYES, MODEL_FILE, frame_name: harness.core.seqlayout (re-exported here)


def manifest_digest(manifest: dict) -> str:
    """sha256 of a manifest's canonical JSON without its own ``manifest_sha256`` field (so that an
    edited manifest is caught like any other damaged file)."""
    import hashlib

    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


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
    atomic_write_parquet(path, df)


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
    """Reads a finished sequence directory; yields (StereoFrame, FrameTruth) per frame.

    Integrity on open: the manifest lists every file with its size and sha256; all sizes are
    checked, and rig.json, truth.parquet and frames.parquet are hashed. Each image is hashed as it
    is read (the bytes are read once anyway) and must decode to the rig's size. A mismatch raises
    ``DamagedFileError`` naming the file."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        mpath = self.root / "manifest.json"
        if not mpath.is_file():
            raise FileNotFoundError(f"{self.root} is not a finished sequence (no manifest.json)")
        try:
            self.manifest = json.loads(mpath.read_text())
        except (ValueError, UnicodeDecodeError):
            raise DamagedFileError(mpath, "not valid JSON") from None
        if not isinstance(self.manifest, dict) or self.manifest.get("kind") != "sequence":
            raise DamagedFileError(mpath, "not a sequence manifest")
        if self.manifest.get("manifest_sha256") != manifest_digest(self.manifest):
            raise DamagedFileError(mpath, "edited: its own sha256 does not match")
        if self.manifest.get("schema_version") != SCHEMA_VERSION:
            raise ValueError(
                f"{self.root}: schema version {self.manifest.get('schema_version')}, this reader knows {SCHEMA_VERSION}"
            )
        self.files: dict = self.manifest.get("files") or {}
        check_sizes(self.root, self.files)
        self.rig = StereoRig.from_dict(json.loads(self._read("rig.json")))
        self.truth_df = self._table("truth.parquet")
        self.frames_df = self._table("frames.parquet")
        self.bit_depth = int(self.manifest["image"]["bit_depth"])

    def _read(self, rel: str) -> bytes:
        path = self.root / rel
        try:
            data = path.read_bytes()
        except OSError:
            raise DamagedFileError(path, "missing or unreadable") from None
        if rel not in self.files:
            raise DamagedFileError(path, "not listed in the manifest")
        check_bytes(path, data, self.files[rel])
        return data

    def _table(self, rel: str) -> pd.DataFrame:
        import io

        return pd.read_parquet(io.BytesIO(self._read(rel)))

    def _image(self, rel: str) -> np.ndarray:
        buf = np.frombuffer(self._read(rel), np.uint8)
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
        shape = (self.rig.left.height_px, self.rig.left.width_px)
        if img is None or img.dtype != np.uint16 or img.shape != shape:
            raise DamagedFileError(self.root / rel, f"not a 16-bit {shape[1]}x{shape[0]} image")
        return (img >> (16 - self.bit_depth)).astype(np.uint16)

    def __len__(self) -> int:
        return len(self.truth_df)

    def model_bytes(self) -> bytes:
        """The verified bytes of ``model.npz`` (mesh, feature edges, scoring points)."""
        return self._read(MODEL_FILE)

    def model(self) -> dict[str, np.ndarray]:
        """``vertices_m`` (V, 3), ``faces`` (F, 3), ``edges`` (E, 2) and ``scoring_points_m`` (2000, 3),
        target frame, metres."""
        import io

        with np.load(io.BytesIO(self.model_bytes()), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}

    def frame(self, i: int) -> StereoFrame:
        row = self.frames_df.iloc[i]
        return StereoFrame(
            index=i,
            t_s=float(row["t_s"]),
            left=self._image(image_relpath("left", i)),
            right=self._image(image_relpath("right", i)),
            exposure_ms=float(row["exposure_ms"]),
            bit_depth=self.bit_depth,
        )

    def truth(self, i: int) -> FrameTruth:
        return truth_from_row(self.truth_df.iloc[i])

    def depth(self, i: int, eye: str = "left") -> np.ndarray:
        import io

        return np.load(io.BytesIO(self._read(f"depth/{eye}/{frame_name(i, 'npy')}")), allow_pickle=False)

    def mask(self, i: int, eye: str = "left") -> np.ndarray:
        buf = np.frombuffer(self._read(f"mask/{eye}/{frame_name(i, 'png')}"), np.uint8)
        return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)

    def __iter__(self) -> Iterator[tuple[StereoFrame, FrameTruth]]:
        for i in range(len(self)):
            yield self.frame(i), self.truth(i)
