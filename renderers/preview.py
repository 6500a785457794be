"""Contact-sheet preview: every k-th left frame, tone-mapped and labelled with its range."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def tone_map(dn: np.ndarray, bit_depth: int) -> np.ndarray:
    """8-bit display image (gamma 2.2) of digital numbers."""
    x = dn.astype(np.float32) / ((1 << bit_depth) - 1)
    return np.clip(255.0 * np.power(x, 1 / 2.2) + 0.5, 0, 255).astype(np.uint8)


def contact_sheet(
    frames: list[tuple[np.ndarray, str]], bit_depth: int, thumb_w: int = 320, cols: int = 4
) -> np.ndarray:
    """Grid of labelled thumbnails from (DN image, label) pairs."""
    thumbs = []
    for dn, label in frames:
        img = tone_map(dn, bit_depth)
        h = round(img.shape[0] * thumb_w / img.shape[1])
        t = cv2.resize(img, (thumb_w, h), interpolation=cv2.INTER_AREA)
        t = cv2.cvtColor(t, cv2.COLOR_GRAY2BGR)
        cv2.rectangle(t, (0, 0), (thumb_w, 20), (0, 0, 0), -1)
        cv2.putText(t, label, (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (80, 255, 80), 1, cv2.LINE_AA)
        thumbs.append(t)
    rows = -(-len(thumbs) // cols)
    h = thumbs[0].shape[0]
    sheet = np.full((rows * (h + 4), cols * (thumb_w + 4), 3), 40, np.uint8)
    for k, t in enumerate(thumbs):
        r, c = divmod(k, cols)
        sheet[r * (h + 4) : r * (h + 4) + h, c * (thumb_w + 4) : c * (thumb_w + 4) + thumb_w] = t
    return sheet


def preview_indices(n_frames: int, max_thumbs: int = 16) -> list[int]:
    """Every k-th frame (k chosen for at most ``max_thumbs``), always including the last."""
    k = max(1, -(-n_frames // max_thumbs))
    idx = list(range(0, n_frames, k))
    if idx[-1] != n_frames - 1 and len(idx) < max_thumbs:
        idx.append(n_frames - 1)
    return idx


def write_contact_sheet(path: Path, sheet: np.ndarray) -> None:
    ok, buf = cv2.imencode(".png", sheet)
    if not ok:
        raise OSError(f"could not encode {path}")
    from renderers.sequence_io import atomic_write_bytes

    atomic_write_bytes(path, buf.tobytes())
