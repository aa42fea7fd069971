"""Process pools for campaigns and studies."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

from threadpoolctl import threadpool_limits

from flightid.testbed.interruption import ignore_in_worker


def _worker_setup() -> None:
    # Each worker runs small (4 x 4 .. 12 x 12) matrices; a multi-threaded BLAS in every one of
    # W processes oversubscribes the cores and made a 2-worker campaign five times slower.
    threadpool_limits(limits=1)
    ignore_in_worker()


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes, each with a single-threaded BLAS; Ctrl-C and SIGTERM reach
    the parent only, which stops handing out runs (:mod:`flightid.testbed.interruption`)."""
    return ProcessPoolExecutor(max_workers=workers, initializer=_worker_setup)
