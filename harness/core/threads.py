"""Helper threads' CPU priority: the thread a result waits for keeps the cores it needs.

On a 2-core machine an untimed run has the pipeline's main thread, the lookahead worker (the next
frame's stereo) and two frame readers runnable at once. The worker and the readers finish well
before the main thread needs their results, so they run at a lower priority (``HELPER_NICE``):
make demo's pipeline, three interleaved pairs in one process (scratch script, the same estimates),
nice 0 / nice 10: 30.0 / 30.1, 32.2 / 29.0 and 30.3 / 28.1 s (medians 30.3 and 29.0 s: 0.957x);
five pairs at nice 8 gave 0.95x on average (0.84-1.07). A small effect beside this machine's drift.
"""

from __future__ import annotations

import contextlib
import os
import threading

HELPER_NICE = 10  # the niceness of the pipeline's helper threads (lookahead, frame readers)


def lower_this_thread(nice: int = HELPER_NICE) -> None:
    """Run the calling thread at ``nice`` (Linux: ``setpriority`` on a thread id acts on that
    thread alone; 0 leaves it as it is; elsewhere, or where not permitted, nothing changes)."""
    if nice == 0 or not hasattr(os, "setpriority") or not hasattr(threading, "get_native_id"):
        return
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)


PIPELINE_BLAS_THREADS = 1  # BLAS threads while a pipeline runs; see blas_threads for the measurement


@contextlib.contextmanager
def blas_threads(n: int = PIPELINE_BLAS_THREADS):
    """BLAS (OpenBLAS, MKL, BLIS) limited to ``n`` threads inside the block, restored after
    (``threadpoolctl``; the limit is the library's, so it holds for every thread of the process).

    The pipeline's BLAS calls are small (ICP's 17 x N Gram matrices, 6 x 6 solves), and its
    parallelism is its own threads (lookahead, frame readers). With OpenBLAS's default of one
    thread per core, its workers spin while they wait for work and take the core those threads
    need: make demo's command, the same estimates (sha256), 2-core machine, two interleaved
    pairs with ``OPENBLAS_NUM_THREADS=1`` against the default: 25.8 and 26.7 CPU s against 35.1
    and 33.4; wall 20.6 and 21.6 s against 25.1 and 21.6 s. Through this block instead of the
    variable, two runs after: 24.1 and 23.8 CPU s, wall 17.6 and 17.0 s (issue 15's note)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=n, user_api="blas"):
        yield


PIPELINE_OPENCV_THREADS = 1  # OpenCV's worker threads while a pipeline runs


@contextlib.contextmanager
def opencv_threads(n: int = PIPELINE_OPENCV_THREADS):
    """OpenCV's own thread pool set to ``n`` threads inside the block, restored after
    (``cv2.setNumThreads``: process-wide).

    Its parallel loops (Canny, the blurs, remap, the distance transform) split each call over a
    pool of one thread per core that runs at the caller's priority, beside the pipeline's own
    threads and above the lowered helpers; on one thread each call runs on its caller. make demo's
    pipeline (the same estimates), 2-core AMD EPYC, two interleaved pairs in one process: 26.8
    and 26.1 CPU s against 27.5 and 27.5 with OpenCV's default; loop wall 17.2 and 16.4 s against
    17.2 and 17.5 s (issue 15's note)."""
    import cv2

    before = cv2.getNumThreads()
    cv2.setNumThreads(n)
    try:
        yield
    finally:
        cv2.setNumThreads(before)
