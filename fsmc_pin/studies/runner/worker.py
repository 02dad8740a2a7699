"""A pool worker's set-up: it dies with the main process, limits its threads, logs warnings.

:func:`init_worker` is the initializer of every local pool of the studies
(sweep, reproduction, tuning) and, with no main process, the warm-up of the
compiled loop in the caller's own process.
"""

from __future__ import annotations

import logging
import warnings

from ...threads import limit_thread_pools
from .lifeline import die_with

__all__ = ["init_worker"]


def _warnings_as_log_lines() -> None:
    """In a worker: each distinct warning once, as one log line (never Python's two lines).

    The main process of a command collects its warnings (:mod:`fsmc_pin.cli`);
    a worker's stderr is its own and Python would print each warning there as
    two lines in the middle of the progress. A worker logs them instead, once
    per message, to the logger ``fsmc_pin.worker``, which (as every logger of
    the library) has no handler unless the process configures one: a sample
    whose numbers overflowed is reported by its record (diverged), not by
    stderr. Deprecations are the dependencies' business and are dropped.
    """
    log = logging.getLogger("fsmc_pin.worker")
    warnings.simplefilter("once")
    warnings.simplefilter("ignore", DeprecationWarning)
    warnings.simplefilter("ignore", PendingDeprecationWarning)

    def show(message, category, filename, lineno, file=None, line=None):
        log.warning(
            "warning in a worker: %s: %s", category.__name__, " ".join(str(message).split())
        )

    warnings.showwarning = show


def init_worker(main_pid: int | None = None, warm: bool = True) -> None:
    """Set up a pool worker: die with ``main_pid``; load the compiled loop if ``warm``.

    The compiled loop is numba's, cached on disk. ``main_pid`` None (a call
    in the main process, as the benchmark makes) only warms up.
    """
    if main_pid is not None:  # a worker (None: the caller's own process, warming up)
        die_with(main_pid)
        # Only in the worker: the caller's warnings and thread pools stay its own.
        _warnings_as_log_lines()
        limit_thread_pools()
    if not warm:
        return
    try:
        from ...sim import compiled  # deferred on purpose: it imports numba (~0.4 s)
    except ImportError:  # pragma: no cover - numba is a dependency
        return
    compiled.warm_up()
