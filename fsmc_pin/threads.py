"""One thread per BLAS and OpenMP pool in the processes fsmc_pin runs (bottom layer).

An arm's matrices are small (a few to a few dozen rows), far below the size
where a second BLAS or OpenMP thread helps; yet OpenBLAS (numpy's, and
SciPy's that numba's compiled LAPACK calls use) and OpenMP start one thread
per core and keep them spinning between calls. Measured on 2 cores with
``python benchmarks/bench_sweep.py`` (no thread variables set), two runs
each: without this module the sequential loop ran 158-169 simulated s per
CPU s (a second core busy for one simulation) and 2 workers gave 0.67-0.68x
one worker; with it, 273-307 simulated s per CPU s and 2.01-2.03x.

:func:`limit_thread_pools` is called once in every process fsmc_pin starts or
owns: the command line's (:func:`fsmc_pin.cli.main`) and each worker of a
local pool (sweep, compare, reproduce, tuning). A Python program that calls
the library in its own process keeps its own pools: call
:func:`limit_thread_pools` there too, or set ``OMP_NUM_THREADS=1``. Dask
workers started by a nanny already run with one thread per pool
(``distributed.nanny.pre-spawn-environ``).
"""

from __future__ import annotations

import os

__all__ = ["THREAD_ENV", "limit_thread_pools"]

#: The variables a BLAS or OpenMP library reads when it loads; set to 1 so that a
#: library loaded later in the process, or in a process it starts, agrees.
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def limit_thread_pools() -> None:
    """Run every BLAS and OpenMP pool of this process on one thread, now and later.

    The libraries already loaded are limited through :mod:`threadpoolctl`
    (which reads their own controls, whichever wheel brought them); the
    environment variables of :data:`THREAD_ENV` are set to 1 for those
    loaded later and for child processes. Idempotent and cheap enough to
    call once per process (a few milliseconds).
    """
    for name in THREAD_ENV:
        os.environ[name] = "1"
    from threadpoolctl import threadpool_limits  # deferred: only processes that run work

    threadpool_limits(limits=1)
