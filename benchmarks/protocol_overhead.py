"""Per-frame overhead of the external-estimator protocol (``harness/interop/protocol.py``).

An echo estimator (a Python process that parses each line and answers ``no_estimate`` at once)
stands in for the estimator, so that the time of a ``step`` is the protocol's alone: JSON out,
the pipe, the estimator's read and parse, JSON back, the reader thread and the queue. Frames are
1024x768 stereo pairs named by path: the pixels never cross the pipe, so the figure does not
depend on the image size (the estimator reads the images itself, as it would from a camera).
Printed: p50, p95 and max ms per frame over ``--frames`` frames after ``--warmup``, and how many
frames took over 2 ms.

    .venv/bin/python benchmarks/protocol_overhead.py [--frames 2000]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.interop.protocol import ExternalProcessPipeline  # noqa: E402

ECHO = textwrap.dedent("""
    import json, sys
    for line in sys.stdin:
        m = json.loads(line)
        print(json.dumps({"frame": m["frame"], "status": "no_estimate", "reason": "echo"}), flush=True)
""")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=50)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        echo = Path(tmp) / "echo.py"
        echo.write_text(ECHO)
        p = ExternalProcessPipeline(f"{sys.executable} {echo}", timeout_s=10)
        p.bind(Path(tmp), {"mockup": "radarsat", "params": {}})
        ms = []
        for i in range(args.warmup + args.frames):
            frame = SimpleNamespace(index=i, t_s=0.1 * i, bit_depth=12, exposure_ms=2.0, shape=(768, 1024))
            t0 = time.perf_counter()
            est = p.step(frame)
            ms.append((time.perf_counter() - t0) * 1e3)
            assert est.reason == "echo", est.reason
        p.close()
    x = np.array(ms[args.warmup :])
    print(f"protocol overhead per frame ({len(x)} frames, echo estimator, 1024x768 by path):")
    print(f"  p50 {np.median(x):.3f} ms   p95 {np.percentile(x, 95):.3f} ms   max {x.max():.3f} ms   (target < 2 ms)")
    print(f"  frames over 2 ms: {int((x > 2.0).sum())} of {len(x)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
