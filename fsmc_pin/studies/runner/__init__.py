"""Where a study's runs execute: this process, a local process pool, or Dask.

What the sweep, the reproduction and the tuning studies share: the default
worker count (:func:`default_workers`), the pool's start method and worker
set-up (:func:`pool_context`; :func:`init_worker` in :mod:`.worker`: each
worker limits its own thread pools and dies with the main process,
:mod:`.lifeline`), a
bounded stream of results (:func:`run_local`, :func:`run_dask`), the
progress bar (:class:`Progress`), compiling a scenario's controller
kernels once before the runs (:func:`compile_scenario_kernels`), and the
durable store a run resumes from (:mod:`.store`: :class:`FolderLock`,
:class:`RecordLog`). Nothing here
knows what a run computes: a runner is any picklable ``runner(params, i)``.
"""

from .kernels import compile_scenario_kernels
from .lifeline import WATCH_PERIOD, die_with, stop_pool
from .pool import (
    Progress,
    check_scheduler,
    dask_client,
    default_workers,
    pool_context,
    run_dask,
    run_local,
)
from .store import FolderLock, RecordLog
from .worker import init_worker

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
    "FolderLock",
    "RecordLog",
]
