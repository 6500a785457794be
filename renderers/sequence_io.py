"""Sequences on disk, write side: image and table writers (ARCHITECTURE section 6). The layout and
the verified reader are in ``harness/core/seqlayout.py`` (re-exported here)."""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from harness.core.fileio import (  # noqa: F401 (the writers are re-exported)
    DamagedFileError,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_parquet,
    check_bytes,
    check_sizes,
    sha256_bytes,
)
from harness.core.seqlayout import (  # noqa: F401 (the reader and the names are re-exported)
    EYES,
    MODEL_FILE,
    SCHEMA_VERSION,
    SequenceReader,
    frame_name,
    image_relpath,
    manifest_digest,
    truth_from_row,
)
from harness.core.types import FrameTruth

# EYES, MODEL_FILE, frame_name: harness.core.seqlayout (re-exported here)


# zlib level 1, Huffman coding only, no PNG row filter: on rendered 1024x768 frames
# (benchmarks/storage.py, one thread, best of 5) 450 KB an image, 24.0 ms to write and 10.1 ms to read,
# against 466 KB, 24.5 and 11.6 ms with the 'up' filter on every row (the setting before), 580 KB, 44.7
# and 12.7 ms with adaptive filters, and 1539 KB, 3.0 and 2.7 ms stored (level 0, no filter: 3.4x the disk)
PNG_FLAGS = [
    cv2.IMWRITE_PNG_COMPRESSION,
    1,
    cv2.IMWRITE_PNG_STRATEGY,
    cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
    cv2.IMWRITE_PNG_FILTER,
    cv2.IMWRITE_PNG_FILTER_NONE,
]


def write_png16(path: Path, dn: np.ndarray, bit_depth: int) -> None:
    """A 16-bit PNG of ``dn`` (H, W) shifted to the top bits (``PNG_FLAGS``), written atomically."""
    ok, buf = cv2.imencode(".png", (dn.astype(np.uint16) << (16 - bit_depth)), PNG_FLAGS)
    if not ok:
        raise OSError(f"PNG encoding failed for {path}")
    atomic_write_bytes(path, buf.tobytes())


def read_png16(path: Path, bit_depth: int) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FileNotFoundError(path)
    return (img >> (16 - bit_depth)).astype(np.uint16)


def save_radiance(path: Path, radiance: np.ndarray) -> dict:
    """The render cache's radiance file: uncompressed float32 .npy, 0.7 ms a 1024x768 image to
    encode (zlib level 1: 35 ms, OpenEXR ZIP: 20 ms, float16 changes the sensor output by 2 DN;
    ``benchmarks/storage.py``). Returns the file's record (size, sha256)."""
    buf = io.BytesIO()
    np.save(buf, radiance.astype(np.float32))
    data = buf.getvalue()
    atomic_write_bytes(path, data)
    return {"bytes": len(data), "sha256": sha256_bytes(data)}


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
