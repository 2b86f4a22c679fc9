"""numba threads: the threading layer (OpenMP first) and the thread count of a task.

On these machines an empty ``prange`` launch costs about 2 µs under OpenMP, 97 µs under
workqueue and 225 µs under TBB (shared/NOTES.md), so OpenMP goes first when it is available.
An explicit ``NUMBA_THREADING_LAYER`` / ``NUMBA_THREADING_LAYER_PRIORITY`` from the user wins.
"""

import os

import numba
from numba.np.ufunc import parallel

if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]


def use_threads(n: int) -> int:
    """Run this process's kernels on ``n`` numba threads (at most the pool's size); returns the count used.

    A Dask worker sets its environment (``NUMBA_NUM_THREADS``) after it has imported numba, and numba
    re-reads its environment at every compilation; once its thread pool exists, a pool size read anew
    that differs from the pool's raises "Cannot set NUMBA_NUM_THREADS ... once the threads have been
    launched". So the environment is read now, before the pool starts; and where a pool exists already,
    the environment is made to agree with it.
    """
    if parallel._is_initialized:  # numba's own flag: the pool has been launched
        os.environ["NUMBA_NUM_THREADS"] = str(numba.config.NUMBA_NUM_THREADS)
    numba.config.reload_config()
    used = max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(used)
    return used
