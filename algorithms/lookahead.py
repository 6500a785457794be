"""The next frame's stereo on a worker thread while this frame is tracked: the same clouds, sooner.

Sparse stereo (``EdgeStereo``) carries state from frame to frame (its Canny threshold and
disparity window) but nothing from tracking, so the cloud of frame k+1 depends only on the images
and on the stereo's state after frame k. ``StereoLookahead`` starts that computation on a copy of
the stereo as soon as frame k's cloud is out (``ahead``), with pure image work the frame will need
(the crease scorer's distance map, ``also``); the chain's ``compute(frame k+1)`` then takes the
copy's cloud and state. Whenever the state may differ (a ``reset`` since, or a frame that was not
the one looked ahead to: a frame skipped by the supervisor), the copy is dropped and the cloud
computed in turn: the clouds are bit-for-bit those of a run without lookahead.

Only untimed runs look ahead (the runner hands the next frame on); the time the worker spent on a
frame is reported as ``ahead_ms`` so that the frame's latency still counts it.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

from harness.core.estimates import SparseCloud
from harness.core.threads import lower_this_thread
from harness.core.types import StereoFrame


@dataclass
class _Pending:
    frame: StereoFrame
    generation: int
    future: Future  # -> (cloud, the stereo's copy after it, worker ms)


class StereoLookahead:
    """Wraps a stereo component (``compute(frame)``, ``reset()``); other attributes pass through."""

    def __init__(self, stereo):
        self.stereo = stereo
        self._generation = 0  # bumped by every reset: a copy taken before it is stale
        self._pending: _Pending | None = None
        self._pool: ThreadPoolExecutor | None = None
        self.ahead_ms = 0.0  # the worker's ms for the last cloud taken from it (0: computed in turn)

    def __getattr__(self, name: str):
        if name == "stereo":  # not set yet (during unpickling)
            raise AttributeError(name)
        return getattr(self.stereo, name)

    def __getstate__(self) -> dict:  # checkpoints hold the stereo's committed state, no thread
        return {"stereo": self.stereo}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["stereo"])

    def compute(self, frame: StereoFrame) -> SparseCloud:
        """The cloud of ``frame``: the worker's, where it looked ahead to this frame from the
        current state; otherwise computed now."""
        p, self._pending = self._pending, None
        if p is not None and p.frame is frame and p.generation == self._generation:
            cloud, self.stereo, self.ahead_ms = p.future.result()
            return cloud
        if p is not None:
            p.future.result()  # a stale copy: let it finish (its error, if any, is raised here)
        self.ahead_ms = 0.0
        return self.stereo.compute(frame)

    def ahead(self, frame: StereoFrame, also: Callable[[StereoFrame], None] | None = None) -> None:
        """Start ``frame``'s cloud on the worker from the stereo's state now, then ``also(frame)``
        (pure image work for that frame; its results are the callee's to keep)."""
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, "proxbench-stereo-ahead", initializer=lower_this_thread)
        stereo = copy.copy(self.stereo)  # compute() rebinds its state, so a shallow copy is enough

        def job():
            t0 = time.perf_counter()
            cloud = stereo.compute(frame)
            if also is not None:
                also(frame)
            return cloud, stereo, (time.perf_counter() - t0) * 1e3

        self._pending = _Pending(frame, self._generation, self._pool.submit(job))

    def reset(self) -> None:
        self._generation += 1
        self.stereo.reset()
