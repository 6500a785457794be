"""The sensor step and the writes of a render, on a worker thread beside the renderer.

``FrameWriter.submit(i, radiance, save)`` hands one frame's radiance (both eyes) to a single worker
thread that writes the freshly rendered radiance to the cache (``save``: eye -> path), meters the
exposure, applies the sensor model, encodes the 16-bit PNGs and writes them, while the calling
thread goes on to render the next frame: the renderer's thread does nothing but render. The queue is bounded
(``depth`` frames waiting), so memory stays flat whatever the renderer's pace: ``submit`` blocks
when the worker is behind. An exception in the worker stops the render: the next ``submit`` (or
``close``) raises ``FrameWriteError`` naming the frame, and nothing queued after it is written.
When the render fails instead, the frames already handed over are written before its error
propagates.

The work is the same as the serial path's, frame by frame and with the same seeded generators
(``renderers.sensor.sensor_rng``), so the images are byte-identical whatever the threading;
``depth=0`` runs it inline in the caller, the serial reference the tests compare against.
``mi.render`` releases the GIL (measured: a Python thread keeps running during it), so the worker
can run beside Dr.Jit's threads; on two cores the overlap is not always won (threaded 0.94-1.41x the
renderer step over the single passes of four ``benchmarks/render_pipeline.py`` runs on one day; the
benchmark's figure is the best of 3).
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from harness.core.seqlayout import EYES, frame_name
from harness.core.threads import lower_this_thread
from renderers import sensor as sm
from renderers.sequence_io import save_radiance, write_png16
from scenarios.spec import SensorSpec

STAGES = ("radiance_write", "sensor", "encode_write")


class FrameWriteError(RuntimeError):
    """The worker failed on a frame; the render stops there."""

    def __init__(self, frame: int, cause: BaseException):
        super().__init__(f"frame {frame}: sensor or image write failed: {type(cause).__name__}: {cause}")
        self.frame = frame


class FrameWriter:
    """Sensor + PNG writes of each submitted frame, in frame order, on one worker thread.

    ``rows[i]`` is frame i's row of ``frames.parquet`` (exposure, render seeds, saturation);
    ``radiance_records[path]`` the record (bytes, sha256) of each radiance file written;
    ``cpu_s[stage]`` and ``wall_s[stage]`` total the worker's thread CPU and wall time per stage."""

    def __init__(
        self,
        work: Path,
        sensor: SensorSpec,
        scenario_seed: int,
        row_of: Callable[[int], dict],
        depth: int = 2,
        on_written: Callable[[int, dict, dict[str, np.ndarray]], None] | None = None,
    ):
        self.work, self.sensor, self.seed, self.row_of = Path(work), sensor, scenario_seed, row_of
        self.on_written = on_written  # (i, row, eye -> DN image) once frame i's files are written
        self.rows: dict[int, dict] = {}
        self.radiance_records: dict[Path, dict] = {}
        self.cpu_s = dict.fromkeys(STAGES, 0.0)
        self.wall_s = dict.fromkeys(STAGES, 0.0)
        self.meter = sm.ExposureMeter(sensor)  # the worker meets the frames in order: the loop's state
        self._error: FrameWriteError | None = None
        self._q: queue.Queue | None = queue.Queue(maxsize=depth) if depth > 0 else None
        self._thread = None
        if self._q is not None:
            self._thread = threading.Thread(target=self._loop, name="proxbench-frame-writer", daemon=True)
            self._thread.start()

    # ---- the caller's side --------------------------------------------------------------------
    def thread_cpu_s(self) -> float:
        """CPU seconds the worker thread has used so far (0 inline, or where the platform cannot
        read another thread's clock): the renderer's share of process CPU is the rest."""
        t = self._thread
        if t is None or t.ident is None or not hasattr(time, "pthread_getcpuclockid"):
            return 0.0
        try:
            return time.clock_gettime(time.pthread_getcpuclockid(t.ident))
        except (OSError, ProcessLookupError):
            return 0.0

    def submit(self, i: int, radiance: dict[str, np.ndarray], save: dict[str, Path] | None = None) -> None:
        """Queue frame i (blocks while ``depth`` frames wait), with the radiance files to write
        (``save``: eye -> path); raises the worker's error, if any."""
        self._raise()
        item = (i, radiance, save or {})
        if self._q is None:
            self._guarded(*item)
            self._raise()
            return
        while True:
            try:
                self._q.put(item, timeout=0.2)
                return
            except queue.Full:
                self._raise()  # the worker died while the queue was full: do not wait forever

    def close(self) -> None:
        """Wait for every queued frame; raises the worker's error, if any."""
        if self._q is not None and self._thread is not None:
            self._q.put(None)
            self._thread.join()
            self._thread = None
        self._raise()

    def __enter__(self) -> FrameWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
            return
        # the render failed: the frames it finished are still written (a rerun re-uses their
        # radiance, a streamed run gets their images); the render's own error is the one raised
        with contextlib.suppress(FrameWriteError):
            self.close()

    def _raise(self) -> None:
        if self._error is not None and self._error.frame >= 0:
            raise self._error

    # ---- the worker's side --------------------------------------------------------------------
    def _loop(self) -> None:
        _set_worker_priority()
        while True:
            item = self._q.get()
            if item is None:
                return
            if self._error is None:
                self._guarded(*item)

    def _guarded(self, i: int, radiance: dict[str, np.ndarray], save: dict[str, Path]) -> None:
        try:
            with _Stage(self, "radiance_write"):
                for eye, path in save.items():
                    self.radiance_records[path] = save_radiance(path, radiance[eye])
            self.rows[i], dn = self._frame(i, radiance)
            if self.on_written is not None:
                self.on_written(i, self.rows[i], dn)
        except Exception as e:  # every failure stops the render, named by its frame
            self._error = FrameWriteError(i, e)

    def _frame(self, i: int, radiance: dict[str, np.ndarray]) -> tuple[dict, dict[str, np.ndarray]]:
        spec = self.sensor
        with _Stage(self, "sensor"):
            exposure = self.meter.exposure_for(i, radiance["left"])
            dn = {
                eye: sm.expose(radiance[eye], exposure, spec, sm.sensor_rng(self.seed, i, k), eye=k)
                for k, eye in enumerate(EYES)
            }
            self.meter.observe(i, exposure, dn["left"])
        base = self.row_of(i)  # frame, t_s and the render seed of each eye
        row = {"frame": base["frame"], "t_s": base["t_s"], "exposure_ms": exposure}
        row |= {k: v for k, v in base.items() if k.startswith("blur_")}
        full = (1 << spec.bit_depth) - 1
        with _Stage(self, "encode_write"):
            for eye in EYES:
                write_png16(self.work / eye / frame_name(i, "png"), dn[eye], spec.bit_depth)
                row[f"render_seed_{eye}"] = base[f"render_seed_{eye}"]
                row[f"saturated_fraction_{eye}"] = float(np.mean(dn[eye] == full))
        return row, dn


WORKER_NICE = 0  # the worker's CPU priority (nice); see _set_worker_priority for the measurement


def _set_worker_priority() -> None:
    """The calling thread at ``WORKER_NICE`` (``harness.core.threads.lower_this_thread``). Nice 19
    was tried, to favour Dr.Jit's two threads on two cores: against nice 0, interleaved in one run
    (scratch script, 640x480 and 1024x768 at 4 spp, three pairs each), threaded/step was 1.16 1.15
    1.12 against 1.09 1.10 1.08, and 1.27 1.17 1.08 against 1.11 1.07 1.17: at the lowest priority
    the worker's sensor and PNG work waits for the render's idle moments and then holds up the next
    frame's handover."""
    lower_this_thread(WORKER_NICE)


class _Stage:
    """Adds a block's thread CPU time and wall time to the writer's totals."""

    def __init__(self, w: FrameWriter, name: str):
        self.w, self.name = w, name

    def __enter__(self):
        self.c0, self.t0 = time.thread_time(), time.perf_counter()

    def __exit__(self, *exc):
        self.w.cpu_s[self.name] += time.thread_time() - self.c0
        self.w.wall_s[self.name] += time.perf_counter() - self.t0
