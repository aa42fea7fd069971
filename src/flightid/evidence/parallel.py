"""Where the runs of a campaign, a study or the fault table are flown: this process, a pool of
local processes, or a Dask cluster."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed

from threadpoolctl import threadpool_limits

from flightid.errors import InputError
from flightid.testbed import interruption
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


def completed(function: Callable, items: Iterable, *, workers: int = 2, dask: str | None = None,
              **keywords) -> Iterator:
    """``function(item, **keywords)`` for every item, yielded in the order they finish.

    Parameters
    ----------
    workers : int
        Local worker processes; 1 flies every item in this process, in order. With ``dask =
        "local"``, the workers of the local Dask cluster started for the call.
    dask : str, optional
        A Dask scheduler's address (``tcp://host:8786``), or ``"local"`` for a
        ``dask.distributed.LocalCluster`` of ``workers`` single-threaded processes.

    Stops handing out items at a Ctrl-C or SIGTERM; the ones already running finish in a
    process pool, and the caller keeps what has been yielded.
    """
    items = list(items)
    if not items:
        return
    if dask:
        yield from _on_dask(function, items, address=dask, workers=workers, keywords=keywords)
        return
    if workers <= 1:
        for item in items:
            if interruption.requested():
                return
            yield function(item, **keywords)
        return
    with process_pool(workers) as pool:
        futures = {pool.submit(function, item, **keywords) for item in items}
        try:
            for future in as_completed(futures):
                futures.discard(future)               # its result is the caller's now: not held to the end
                yield future.result()
                if interruption.requested():          # the workers ignore the signal: the caller stops
                    return
        finally:                       # stopped early (Ctrl-C, an error): drop the items not started
            for future in futures:
                future.cancel()


def _on_dask(function: Callable, items: list, *, address: str, workers: int, keywords: dict) -> Iterator:
    try:  # Dask is an optional extra
        from dask.distributed import Client, LocalCluster
        from dask.distributed import as_completed as dask_completed
    except ImportError:
        raise InputError("--dask needs Dask: pip install 'flightid[dask]'") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None) if address == "local" else None
    try:
        client = Client(cluster if cluster is not None else address, timeout=10)
    except (OSError, ValueError, TypeError) as error:
        if cluster is not None:
            cluster.close()
        raise InputError(f"--dask {address}: no Dask scheduler answered ({error}); expected the address "
                         "of a running scheduler, e.g. tcp://host:8786, or 'local'") from None
    try:
        futures = client.map(function, items, pure=False, **keywords)
        for future in dask_completed(futures):
            yield future.result()
            if interruption.requested():
                break
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
