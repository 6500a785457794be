"""The fast 16-bit PNG reader against OpenCV's, on every filter and compression setting."""

import zlib

import cv2
import numpy as np
import pytest

from harness.core import png16
from harness.core.fileio import DamagedFileError
from harness.core.seqlayout import decode_png16

FILTERS = {
    "none": cv2.IMWRITE_PNG_FILTER_NONE,
    "sub": cv2.IMWRITE_PNG_FILTER_SUB,
    "up": cv2.IMWRITE_PNG_FILTER_UP,
    "avg": cv2.IMWRITE_PNG_FILTER_AVG,
    "paeth": cv2.IMWRITE_PNG_FILTER_PAETH,
    "adaptive": cv2.IMWRITE_PNG_ALL_FILTERS,
}
READ_FAST = {"none", "sub", "up"}  # the filters the fast reader undoes itself


def _image(rng: np.random.Generator, h: int = 37, w: int = 53) -> np.ndarray:
    """A 12-bit image in the top bits, as the sequences hold: a smooth gradient, noise and a bright disc."""
    y, x = np.mgrid[:h, :w]
    dn = 400 + 30 * x + 11 * y + rng.integers(0, 40, (h, w))
    dn[(y - h / 2) ** 2 + (x - w / 3) ** 2 < 40] = 4095
    return (np.clip(dn, 0, 4095).astype(np.uint16) << 4).astype(np.uint16)


def _png(img: np.ndarray, filt: str, level: int, huffman_only: bool) -> bytes:
    flags = [cv2.IMWRITE_PNG_COMPRESSION, level, cv2.IMWRITE_PNG_FILTER, FILTERS[filt]]
    if huffman_only:
        flags += [cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY]
    ok, buf = cv2.imencode(".png", img, flags)
    assert ok
    return buf.tobytes()


@pytest.mark.parametrize("filt", sorted(FILTERS))
@pytest.mark.parametrize("level,huffman_only", [(0, False), (1, True), (1, False), (6, False), (9, False)])
def test_equals_opencv(filt, level, huffman_only):
    rng = np.random.default_rng(7)
    for _ in range(3):
        img = _image(rng)
        data = _png(img, filt, level, huffman_only)
        fast = png16.decode_gray16(data)
        if filt in READ_FAST:
            assert fast is not None and fast.dtype == np.uint16
            np.testing.assert_array_equal(fast, cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED))
        elif fast is not None:  # adaptive filtering may happen to pick only none, sub and up
            np.testing.assert_array_equal(fast, img)
        np.testing.assert_array_equal(decode_png16(data, 12, img.shape, None), img >> 4)  # either way, exact


def test_other_kinds_go_to_opencv():
    rng = np.random.default_rng(3)
    img8 = (_image(rng) >> 8).astype(np.uint8)
    _, buf = cv2.imencode(".png", img8)
    assert png16.decode_gray16(buf.tobytes()) is None  # 8-bit
    _, buf = cv2.imencode(".png", np.dstack([_image(rng)] * 3))
    assert png16.decode_gray16(buf.tobytes()) is None  # colour
    assert png16.decode_gray16(b"not a png at all") is None


def test_damaged_image_data_is_a_damaged_file(tmp_path):
    img = _image(np.random.default_rng(5))
    data = bytearray(_png(img, "up", 1, True))
    start = bytes(data).index(b"IDAT") + 4
    data[start + 20 : start + 30] = bytes(10)  # inside the zlib stream: its Adler-32 no longer matches
    with pytest.raises(ValueError):
        png16.decode_gray16(bytes(data))
    with pytest.raises(DamagedFileError, match="damaged image data"):
        decode_png16(bytes(data), 12, img.shape, tmp_path / "000000.png")
    truncated = _png(img, "none", 1, True)[:-40]
    with pytest.raises(DamagedFileError):
        decode_png16(truncated, 12, img.shape, tmp_path / "000001.png")


def test_falls_back_to_zlib_without_isal(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_isal(name, *args, **kwargs):
        if name.startswith("isal"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    calls, real_decompress = [], zlib.decompress

    def spy(data):
        calls.append(len(data))
        return real_decompress(data)

    img = _image(np.random.default_rng(9))
    data = _png(img, "up", 1, True)
    monkeypatch.setattr(builtins, "__import__", no_isal)
    monkeypatch.setattr(png16.zlib, "decompress", spy)
    np.testing.assert_array_equal(png16.decode_gray16(data), img)
    assert len(calls) == 1  # the standard library's inflate did the work
