"""A fast reader for the PNGs a sequence is stored in: 16-bit grayscale, no interlace, rows filtered
by none, 'sub' or 'up' (what ``renderers.sequence_io.write_png16`` writes, now and before).

Reading a frame is most of the frame readers' CPU. OpenCV's ``imdecode`` took 13.0 ms for one
rendered 1024x768 eye (zlib level 1, Huffman only, 'up' filter; AMD EPYC, one thread), of which
zlib's inflate is 7.7 ms; ISA-L's inflate (``isal``, where installed) takes 3.2 ms of it. Anything
else (another bit depth, colour, interlace, the 'average' or 'Paeth' filters) gives None, and the
caller decodes it the general way (``harness.core.seqlayout.decode_png16``); the tests hold this
reader to OpenCV's on every filter and compression setting.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"
FILTER_NONE, FILTER_SUB, FILTER_UP = 0, 1, 2
BYTES_PER_PIXEL = 2


def _inflate(data: bytes) -> bytes:
    """The zlib stream's bytes (its Adler-32 checked); ValueError when it does not inflate."""
    try:
        from isal import isal_zlib
    except ImportError:  # the standard library's zlib: slower, the same bytes
        isal_zlib = None
    try:
        return zlib.decompress(data) if isal_zlib is None else isal_zlib.decompress(data)
    except (zlib.error, getattr(isal_zlib, "error", zlib.error)) as e:
        raise ValueError(f"image data does not inflate ({e})") from None


def _chunks(data: bytes) -> tuple[tuple[int, ...] | None, list[bytes]]:
    """(the IHDR fields, the IDAT payloads) of a PNG's bytes; ValueError where a chunk runs past the end."""
    pos, header, idat = len(SIGNATURE), None, []
    while pos + 8 <= len(data):
        n, kind = struct.unpack_from(">I4s", data, pos)
        end = pos + 8 + n + 4
        if end > len(data):
            raise ValueError("a chunk runs past the end of the file")
        if kind == b"IHDR":
            header = struct.unpack_from(">IIBBBBB", data, pos + 8)
        elif kind == b"IDAT":
            idat.append(data[pos + 8 : pos + 8 + n])
        elif kind == b"IEND":
            break
        pos = end
    return header, idat


def decode_gray16(data: bytes) -> np.ndarray | None:
    """The image (H, W) uint16 of a 16-bit grayscale PNG's bytes, or None where the PNG is of
    another kind (see the module's docstring). ValueError when it is damaged:
    a truncated chunk, image data that does not inflate or inflates to the wrong size."""
    if data[: len(SIGNATURE)] != SIGNATURE:
        return None
    header, idat = _chunks(data)
    if header is None or not idat:
        return None
    w, h, depth, colour, compression, filtering, interlace = header
    if (depth, colour, compression, filtering, interlace) != (16, 0, 0, 0, 0):
        return None
    raw = np.frombuffer(_inflate(b"".join(idat)), np.uint8)
    stride = 1 + BYTES_PER_PIXEL * w
    if raw.size != h * stride:
        raise ValueError(f"image data inflates to {raw.size} bytes, not {h * stride}")
    raw = raw.reshape(h, stride)
    filters = raw[:, 0]
    if np.any(filters > FILTER_UP):
        return None
    rows = raw[:, 1:]
    if np.any(filters):
        rows = _unfilter(rows.copy(), filters)
    return rows.view(">u2").astype(np.uint16)


def _unfilter(rows: np.ndarray, filters: np.ndarray) -> np.ndarray:
    """Undo the 'sub' and 'up' filters in place, row by row in order (each row's 'up' needs the
    row above it decoded; bytes add modulo 256)."""
    for r in np.flatnonzero(filters):
        if filters[r] == FILTER_UP:
            if r:
                np.add(rows[r], rows[r - 1], out=rows[r])
        else:  # sub: each byte plus the byte one pixel to its left, along each of the two byte lanes
            lanes = rows[r].reshape(-1, BYTES_PER_PIXEL)
            np.cumsum(lanes, axis=0, dtype=np.uint8, out=lanes)
    return rows
