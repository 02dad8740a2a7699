"""Where a study's runs execute: this process, a local process pool, or Dask.

What the sweep, the reproduction and the tuning studies share: the default
worker count (:func:`default_workers`), the pool's start method and worker
set-up (:func:`pool_context`, :func:`init_worker`: each worker limits its
own thread pools and dies with the main process, :mod:`.lifeline`), a
bounded stream of results (:func:`run_local`, :func:`run_dask`), the
progress bar (:class:`Progress`) and compiling a scenario's controller
kernels once before the runs (:func:`compile_scenario_kernels`). Nothing here
knows what a run computes: a runner is any picklable ``runner(params, i)``.
"""

from .kernels import compile_scenario_kernels
from .lifeline import WATCH_PERIOD, die_with, stop_pool
from .pool import (
    Progress,
    check_scheduler,
    dask_client,
    default_workers,
    init_worker,
    pool_context,
    run_dask,
    run_local,
)

__all__ = [
    "default_workers",
    "Progress",
    "pool_context",
    "init_worker",
    "run_local",
    "run_dask",
    "dask_client",
    "check_scheduler",
    "die_with",
    "stop_pool",
    "WATCH_PERIOD",
    "compile_scenario_kernels",
]
