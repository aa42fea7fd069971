"""Process pools for campaigns and studies."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor


def _single_threaded_blas() -> None:
    # Each worker runs small (4 x 4 .. 12 x 12) matrices; a multi-threaded BLAS in every one of
    # W processes oversubscribes the cores and made a 2-worker campaign five times slower.
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes, each with a single-threaded BLAS."""
    return ProcessPoolExecutor(max_workers=workers, initializer=_single_threaded_blas)
