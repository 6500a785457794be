"""Storage formats of a sequence's images and of the radiance cache: bytes, write and read time.

On rendered frames (``medium_approach`` at 1024x768, 4 spp, frames spread over the approach: a
small target, then one that fills the view), one thread, best of 5 per frame, medians over frames:

- 16-bit DN images (what the pipeline reads): PNG at zlib levels 0 / 1 / 3 / 6 with OpenCV's
  adaptive row filters, level 0 unfiltered, and level 1 with Huffman-only coding and the 'up'
  filter or none (the format ``renderers.sequence_io.write_png16`` writes), read with OpenCV and
  with the sequence reader's own decoder (``harness.core.png16``, for the kinds it reads);
- radiance (the render cache, float32 H x W): ``.npy`` float32 (the cache's format), ``.npy``
  float16, zlib level 1 of the float32 bytes, OpenEXR (the ``openexr`` package, when installed).
  For the lossy float16 the largest change of the sensor output (DN, same noise draws) is printed.

    .venv/bin/python benchmarks/storage.py [--frames 6] [--cache DIR]
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import time
import zlib
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness import render_job
from harness.core.png16 import decode_gray16
from renderers import sensor as sm
from renderers.sequence import load_radiance
from renderers.sequence_io import PNG_FLAGS


def best_ms(fn, *args, n: int = 5) -> float:
    t = np.inf
    for _ in range(n):
        t0 = time.perf_counter()
        fn(*args)
        t = min(t, time.perf_counter() - t0)
    return 1e3 * t


def png_formats() -> dict[str, list[int]]:
    out = {f"PNG level {lv}, adaptive filters": [cv2.IMWRITE_PNG_COMPRESSION, lv] for lv in (0, 1, 3, 6)}
    none = [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
    out["PNG level 0, no filter"] = [cv2.IMWRITE_PNG_COMPRESSION, 0, *none]
    for name, f in (("'up' filter", cv2.IMWRITE_PNG_FILTER_UP), ("no filter", cv2.IMWRITE_PNG_FILTER_NONE)):
        flags = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY]
        out[f"PNG level 1, Huffman only, {name}"] = [*flags, cv2.IMWRITE_PNG_FILTER, f]
    return {k + (" (used)" if v == PNG_FLAGS else ""): v for k, v in out.items()}


def npy_bytes(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def radiance_formats() -> dict:
    """name -> (encode(rad) -> bytes, decode(bytes) -> rad)."""
    f = {
        "npy float32 (used)": (lambda r: npy_bytes(r.astype(np.float32)), lambda b: np.load(io.BytesIO(b))),
        "npy float16": (lambda r: npy_bytes(r.astype(np.float16)), lambda b: np.load(io.BytesIO(b)).astype(np.float32)),
        "zlib level 1 of float32": (
            lambda r: zlib.compress(npy_bytes(r.astype(np.float32)), 1),
            lambda b: np.load(io.BytesIO(zlib.decompress(b))),
        ),
    }
    try:
        import OpenEXR  # noqa: F401

        f["OpenEXR ZIP float32"] = (_exr_write, _exr_read)
    except ImportError:
        pass
    return f


def _exr_write(r: np.ndarray) -> bytes:
    import OpenEXR

    path = Path(tempfile.mkdtemp()) / "x.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"Y": r.astype(np.float32)}) as f:
        f.write(str(path))
    return path.read_bytes()


def _exr_read(b: bytes) -> np.ndarray:
    import OpenEXR

    path = Path(tempfile.mkdtemp()) / "x.exr"
    path.write_bytes(b)
    with OpenEXR.File(str(path)) as f:
        return f.channels()["Y"].pixels


def frames(n: int, cache: Path) -> list[np.ndarray]:
    sc = render_job.prepare(
        "medium_approach", {"frames": 40, "rig": {"width_px": 1024, "height_px": 768}, "render": {"spp": 4}}
    )
    seq = render_job.render(sc, cache, progress=False)
    from renderers.mitsuba.version import RENDERER_VERSION
    from renderers.sequence import sequence_keys

    rad_dir = cache / "radiance" / sequence_keys(sc, RENDERER_VERSION, "llvm_ad_rgb").radiance_hash
    idx = np.linspace(0, seq.n_frames - 1, n).round().astype(int)
    return [load_radiance(rad_dir / "left" / f"{i:06d}.npy") for i in idx], sc.spec.sensor


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "proxbench-bench-cache")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    rads, sensor = frames(args.frames, args.cache)
    dns = [sm.expose(r, sm.auto_exposure_ms(r, sensor), sensor, sm.sensor_rng(0, i, 0)) for i, r in enumerate(rads)]
    print(f"# {len(rads)} rendered frames, 1024x768, one eye each; medians over frames of the best of 5")
    print(f"{'16-bit DN image':<48} {'KB':>7} {'write ms':>9} {'read ms':>8} {'proxbench read ms':>18}")
    for name, flags in png_formats().items():
        rows = []
        for dn in dns:
            img = dn << 4
            buf = cv2.imencode(".png", img, flags)[1]
            assert np.array_equal(cv2.imdecode(buf, cv2.IMREAD_UNCHANGED), img)  # lossless
            fast = decode_gray16(buf.tobytes())  # the sequence reader's own decoder, where it reads the kind
            assert fast is None or np.array_equal(fast, img)
            rows.append(
                (
                    len(buf) / 1024,
                    best_ms(cv2.imencode, ".png", img, flags),
                    best_ms(cv2.imdecode, buf, cv2.IMREAD_UNCHANGED),
                    np.nan if fast is None else best_ms(decode_gray16, buf.tobytes()),
                )
            )
        kb, w, r, f = np.median(rows, axis=0)
        fast_col = "(OpenCV's)" if np.isnan(f) else f"{f:.1f}"
        print(f"{name:<48} {kb:7.0f} {w:9.1f} {r:8.1f} {fast_col:>18}")
    print(f"\n{'radiance (float32 H x W)':<48} {'KB':>7} {'write ms':>9} {'read ms':>8}  max DN change")
    for name, (enc, dec) in radiance_formats().items():
        rows, dmax = [], 0
        for i, rad in enumerate(rads):
            b = enc(rad)
            back = dec(b)
            with np.errstate(over="ignore"):
                dn2 = sm.expose(back, sm.auto_exposure_ms(rad, sensor), sensor, sm.sensor_rng(0, i, 0))
            dmax = max(dmax, int(np.abs(dn2.astype(int) - dns[i].astype(int)).max()))
            rows.append((len(b) / 1024, best_ms(enc, rad), best_ms(dec, b)))
        kb, w, r = np.median(rows, axis=0)
        print(f"{name:<48} {kb:7.0f} {w:9.1f} {r:8.1f}  {dmax}")


if __name__ == "__main__":
    main()
