"""The sequence folder, read side: its names and the verified ``SequenceReader``. The writers live
in ``renderers/sequence_io.py``; scoring and reports read sequences through this module without
importing ``renderers``. numpy at import; OpenCV and pandas inside the methods that need them.

<root>/manifest.json  resolved spec, every file's size and sha256, versions, seed (written last)
<root>/rig.json       OpenCV intrinsics and extrinsics: the calibration the system under test is given
<root>/rig_true.json  the rig that rendered the images, where the scenario sets a calibration error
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

import numpy as np

from harness.core.camera import StereoRig
from harness.core.fileio import DamagedFileError, check_bytes, check_sizes
from harness.core.png16 import decode_gray16
from harness.core.types import FrameTruth, StereoFrame

SCHEMA_VERSION = 3

EYES = ("left", "right")
MANIFEST = "manifest.json"
RIG = "rig.json"
TRUTH = "truth.parquet"
FRAMES = "frames.parquet"
MODEL_FILE = "model.npz"


def frame_name(i: int, ext: str) -> str:
    """``000042.png``: the file of frame ``i``."""
    return f"{int(i):06d}.{ext}"


def image_relpath(eye: str, i: int) -> str:
    """The 16-bit image of frame ``i`` for ``eye`` (left or right), relative to the sequence."""
    return f"{eye}/{frame_name(i, 'png')}"


def manifest_digest(manifest: dict) -> str:
    """sha256 of a manifest's canonical JSON without its own ``manifest_sha256`` field (so that an
    edited manifest is caught like any other damaged file)."""
    import hashlib

    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def truth_from_row(row) -> FrameTruth:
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


def decode_png16(data: bytes, bit_depth: int, shape: tuple[int, int], path: Path) -> np.ndarray:
    """DN image (H, W) uint16 from a sequence's 16-bit PNG bytes (DN = value >> (16 - bit_depth));
    DamagedFileError naming ``path`` when it is not a 16-bit image of ``shape``."""
    try:
        img = decode_gray16(data)  # the sequence writer's kind of PNG, read fast
    except ValueError:
        raise DamagedFileError(path, f"not a 16-bit {shape[1]}x{shape[0]} image (damaged image data)") from None
    if img is None:  # any other PNG: OpenCV's reader
        import cv2

        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint16 or img.shape != tuple(shape):
        raise DamagedFileError(path, f"not a 16-bit {shape[1]}x{shape[0]} image")
    return np.right_shift(img, 16 - bit_depth, out=img)


class SequenceReader:
    """Reads a finished sequence directory; yields (StereoFrame, FrameTruth) per frame.

    Integrity on open: the manifest lists every file with its size and sha256; all sizes are
    checked, and rig.json, truth.parquet and frames.parquet are hashed. Each image is hashed as it
    is read (the bytes are read once anyway) and must decode to the rig's size; with ``verified``
    (every file hashed by the caller just before) only the sizes are checked again. A mismatch
    raises ``DamagedFileError`` naming the file."""

    def __init__(self, root: str | Path, verified: bool = False):
        self.root = Path(root)
        # the caller has just hashed every file (``verify_sequence``, or the render that wrote them):
        # reads then check sizes only, instead of hashing each image a second time
        self.verified = verified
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
        self.rig = StereoRig.from_dict(json.loads(self._read("rig.json")))  # the calibration a system is given
        # the rig that rendered the images: the same, unless the scenario gives a calibration error
        true = "rig_true.json" in self.files
        self.rig_true = StereoRig.from_dict(json.loads(self._read("rig_true.json"))) if true else self.rig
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
        if not self.verified:
            check_bytes(path, data, self.files[rel])
        elif len(data) != self.files[rel]["bytes"]:
            raise DamagedFileError(path, "contents differ from the manifest (size)")
        return data

    def _table(self, rel: str):
        import io

        import pandas as pd

        return pd.read_parquet(io.BytesIO(self._read(rel)))

    def _image(self, rel: str) -> np.ndarray:
        shape = (self.rig.left.height_px, self.rig.left.width_px)
        return decode_png16(self._read(rel), self.bit_depth, shape, self.root / rel)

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

    def poses(self, eye: str = "left") -> np.ndarray:
        """The truth ``T_<eye>_target`` of every frame, (N, 4, 4), metres."""
        col = self.truth_df[f"T_{eye}_target"]
        return np.stack([np.asarray(v, float).reshape(4, 4) for v in col]) if len(col) else np.zeros((0, 4, 4))

    def truth(self, i: int) -> FrameTruth:
        return truth_from_row(self.truth_df.iloc[i])

    def depth(self, i: int, eye: str = "left") -> np.ndarray:
        import io

        return np.load(io.BytesIO(self._read(f"depth/{eye}/{frame_name(i, 'npy')}")), allow_pickle=False)

    def mask(self, i: int, eye: str = "left") -> np.ndarray:
        import cv2

        buf = np.frombuffer(self._read(f"mask/{eye}/{frame_name(i, 'png')}"), np.uint8)
        return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)

    def __iter__(self) -> Iterator[tuple[StereoFrame, FrameTruth]]:
        for i in range(len(self)):
            yield self.frame(i), self.truth(i)
