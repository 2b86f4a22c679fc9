"""Dask clients for work spread over processes or a cluster (engine sweeps, batch post-processing).

A LocalCluster gets ``cores / threads_per_run`` single-threaded worker processes whose numba uses
``threads_per_run`` threads each, so runs do not oversubscribe the cores; a scheduler address
connects to an existing cluster instead. Needs ``dask[distributed]`` (the ``sweep`` extra).

On a cold numba cache (a fresh install) the work is compiled in one process before the workers start.
Processes that compile the same cached functions at once can write cache entries that do not fit
together, and a process that loads them dies of a segmentation fault (numba issues #4807 and #10128; a
fresh clone's test suite lost four engine runs to it). :func:`compiled_on_disk` tells a cold cache;
:func:`completed` runs the first task in this process then, and the engine's sweeps compile with a
small run (:mod:`cdem_engine.compiled`).
"""

from __future__ import annotations

import logging
import os


def compiled_on_disk(*dispatchers) -> bool:
    """Whether numba's disk cache holds a compiled version of each of these ``njit(cache=True)`` functions
    for their source as it is now (an index that is missing or older than the source holds none). Where
    numba's cache cannot be read this way, True: nothing is done about it."""
    for dispatcher in dispatchers:
        try:
            if not dispatcher._cache._cache_file._load_index():
                return False
        except Exception:  # another numba's cache: leave it to numba
            continue
    return True


def completed(client, fn, jobs, first_here: bool = False):
    """``(job, fn(*job))`` for each job (a tuple of arguments), as the client's workers complete them. With
    ``first_here``, the first job runs in this process before the others are submitted: on a cold numba
    cache it compiles the kernels every task needs, once, and the workers load them (module docstring)."""
    import numba
    from dask.distributed import as_completed

    jobs = list(jobs)
    if first_here and jobs:
        threads = numba.get_num_threads()
        try:
            first = fn(*jobs[0])
        finally:
            numba.set_num_threads(threads)  # a task may set this process's threads for itself
        yield jobs[0], first
        jobs = jobs[1:]
    futures = {client.submit(fn, *job, pure=False): job for job in jobs}
    for fut in as_completed(futures):
        yield futures[fut], fut.result()


def make_client(scheduler: str | None, workers: int | None, threads_per_run: int):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler)
    n = workers or max(1, (os.cpu_count() or 1) // max(threads_per_run, 1))
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR,  # not a worker's "still alive after 4 s, killing" at close
                           env={"NUMBA_NUM_THREADS": str(max(threads_per_run, 1)), "OMP_NUM_THREADS": "1"})
    return Client(cluster)


def close_client(client) -> None:
    """Close a client made by :func:`make_client`, and its LocalCluster if it has one."""
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()
