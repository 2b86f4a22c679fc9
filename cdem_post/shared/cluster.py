"""Dask clients for work spread over processes or a cluster (engine sweeps, batch post-processing).

A LocalCluster gets ``cores / threads_per_run`` single-threaded worker processes whose numba uses
``threads_per_run`` threads each, so runs do not oversubscribe the cores; a scheduler address
connects to an existing cluster instead. Needs ``dask[distributed]`` (the ``sweep`` extra).
"""

from __future__ import annotations

import logging
import os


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
