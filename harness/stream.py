"""A sequence that is not cached yet, run as it renders: the pipeline steps on each frame as soon as
the render has written it, instead of waiting for the whole sequence (``proxbench run``).

The render runs on a producer thread (``mi.render`` releases the GIL; Dr.Jit keeps its own
threads), its sensor and PNG writes on the render's writer thread (``renderers.frame_writer``),
and the pipeline in the caller's thread. Frame i reaches the pipeline as the DN images the writer
has just put in its PNGs, with the exposure and time of its ``frames.parquet`` row, so the
estimates are those of the same run on the cached sequence (``tests/test_stream.py`` compares the
two ``estimates.parquet`` hashes).

Memory stays flat and the render never waits for the pipeline: at most ``memory_frames`` frames
are held; a frame the pipeline has fallen further behind on is read back from its PNG when the
pipeline gets to it (from the render's working folder, or from the finished sequence, verified,
once the render is done). An error in the render is raised at the first frame the render did not
write; a consumer that stops (an error, Ctrl-C) cancels the render before its next frame, and
the radiance already rendered stays in the cache for the next try.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from harness.core.seqlayout import SequenceReader, decode_png16, image_relpath
from harness.core.types import StereoFrame

MEMORY_FRAMES = 4  # frames held for a pipeline that lags the render (then read back from the PNGs)


class RenderFailedError(RuntimeError):
    """The render behind a streamed run failed; the frames before it were run."""


class LiveSequence:
    """The frames of a scenario's sequence while it renders (``len``, ``frame(i)``, ``stream``).

    ``root`` is the folder the finished sequence will be; ``manifest`` holds what a run folder
    records of it up front (its hash and seed); ``finish()`` waits for the render and returns its
    ``RenderResult``."""

    def __init__(self, sc, cache_root: Path, threads: int | None = None, memory_frames: int = MEMORY_FRAMES):
        from harness import render_job
        from renderers.mitsuba.version import RENDERER_VERSION
        from renderers.sequence import RenderHooks, sequence_keys

        keys = sequence_keys(sc, RENDERER_VERSION, render_job.DEFAULT_VARIANT)
        self.root = Path(cache_root) / "sequences" / keys.sequence_hash
        # what a run folder records of its sequence up front; the spec lets a run resume whose render did not end
        self.manifest = {"sequence_hash": keys.sequence_hash, "seed": sc.spec.seed, "spec": keys.spec}
        self.n_frames, self.memory_frames = sc.n_frames, max(0, int(memory_frames))
        self._shape = (sc.spec.rig.height_px, sc.spec.rig.width_px)
        self._bit_depth = sc.spec.sensor.bit_depth
        self._cond = threading.Condition()
        self._written = 0  # frames 0 .. written - 1 are on disk
        self._rows: dict[int, tuple[float, float]] = {}  # frame -> (t_s, exposure_ms)
        self._held: dict[int, StereoFrame] = {}
        self._work: Path | None = None
        self._reader: SequenceReader | None = None  # the finished sequence, opened once
        self._done, self._error, self._result = False, None, None
        self._cancel = threading.Event()
        hooks = RenderHooks(on_start=self._on_start, on_written=self._on_written, cancel=self._cancel.is_set)
        args = (sc, Path(cache_root), hooks, threads)
        self._thread = threading.Thread(target=self._render, args=args, name="proxbench-render", daemon=True)
        self._thread.start()

    # ---- the render's side --------------------------------------------------------------------
    def _render(self, sc, cache_root: Path, hooks, threads) -> None:
        from harness import render_job

        try:
            result = render_job.render(sc, cache_root, None, progress=False, threads=threads, hooks=hooks)
        except BaseException as e:  # handed to the consumer at the first frame it lacks
            with self._cond:
                self._error, self._done = e, True
                self._cond.notify_all()
            return
        with self._cond:
            self._result, self._done = result, True
            self._cond.notify_all()

    def _on_start(self, work: Path, final: Path) -> None:
        self._work = Path(work)

    def _on_written(self, i: int, row: dict, dn: dict[str, np.ndarray]) -> None:
        frame = StereoFrame(
            index=i,
            t_s=float(row["t_s"]),
            left=dn["left"].astype(np.uint16, copy=False),
            right=dn["right"].astype(np.uint16, copy=False),
            exposure_ms=float(row["exposure_ms"]),
            bit_depth=self._bit_depth,
        )
        with self._cond:
            self._rows[i] = (frame.t_s, frame.exposure_ms)
            self._held[i] = frame
            while len(self._held) > self.memory_frames:  # the oldest goes: read back from its PNG
                del self._held[min(self._held)]
            self._written = max(self._written, i + 1)
            self._cond.notify_all()

    # ---- the pipeline's side ------------------------------------------------------------------
    def __len__(self) -> int:
        return self.n_frames

    def frame(self, i: int) -> StereoFrame:
        """Frame i once the render has written it (blocks until then)."""
        with self._cond:
            self._cond.wait_for(lambda: self._written > i or self._done)
            if i in self._held:
                return self._held.pop(i)
            if self._written <= i and self._error is not None:
                raise RenderFailedError(f"frame {i}: the render stopped: {type(self._error).__name__}: {self._error}")
            finished = self._result is not None
            row = self._rows.get(i)
        if finished:  # the finished sequence, every file verified
            self._reader = self._reader or SequenceReader(self._result.path)
            return self._reader.frame(i)
        return self._read_back(i, row)

    def _read_back(self, i: int, row: tuple[float, float]) -> StereoFrame:
        """Frame i from the render's working folder (or from the final one, should the render have
        finished and moved it in the meantime)."""
        imgs = {}
        for eye in ("left", "right"):
            rel = image_relpath(eye, i)
            for folder in (f for f in (self._work, self.root) if f is not None):
                try:
                    data = (folder / rel).read_bytes()
                    break
                except FileNotFoundError:
                    continue
            else:
                raise FileNotFoundError(f"frame {i}: {rel} is in neither {self._work} nor {self.root}")
            imgs[eye] = decode_png16(data, self._bit_depth, self._shape, folder / rel)
        return StereoFrame(i, row[0], imgs["left"], imgs["right"], row[1], self._bit_depth)

    def stream(self, indices: list[int]) -> Iterator[StereoFrame]:
        """The frames in order as they are rendered; a consumer that stops early cancels the render."""
        complete = False
        try:
            for i in indices:
                yield self.frame(i)
            complete = True
        finally:
            if not complete:
                self.cancel()

    def finish(self):
        """Wait for the render to end; its ``RenderResult`` (raises ``RenderFailedError`` if it failed)."""
        self._thread.join()
        if self._error is not None:
            raise RenderFailedError(f"the render failed: {type(self._error).__name__}: {self._error}") from self._error
        return self._result

    def cancel(self) -> None:
        """Stop the render before its next frame and wait for it (the radiance so far stays cached)."""
        self._cancel.set()
        self._thread.join()
