"""The calibration's thread pool: frames and pairs mapped in order, with cancel checks and progress."""

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor


def worker_count() -> int:
    """Return how many threads the calibration uses."""
    # OpenCV's SIFT, corner and flow calls release the GIL, so frames and pairs run well on threads. The CPUs
    # this process may run on (a container's or taskset's share), not the machine's: each thread holds frames.
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(4, usable or 1))


def map_ordered(pool: ThreadPoolExecutor, fn, items: list, report: Callable[[int], None],
                 check_cancel: Callable[[], None]) -> list:
    """Map fn over items on the pool, keeping their order; check for a cancel and report each completion."""
    futures = [pool.submit(fn, item) for item in items]
    out = []
    try:
        for n, fut in enumerate(futures):
            out.append(fut.result())
            check_cancel()
            report(n)
    except BaseException:
        for fut in futures:  # a cancel (raised by check_cancel or report) must not wait for the remaining frames
            fut.cancel()
        raise
    return out
