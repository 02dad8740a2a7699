"""Pool workers that die with the main process, and SIGTERM handled like an interrupt.

A pool worker blocks on a pipe that it holds both ends of, so it does not
notice on its own that the main process is gone: killed with SIGKILL, the
main process would leave its workers alive forever (and a sweep's workers
would hold the folder's lock, inherited through ``fork``). Every worker of
the sweep and of the reproduction therefore calls :func:`die_with` in its
initializer:

* on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the kernel kills the
  worker the moment its parent exits (a forkserver's workers: when the
  forkserver exits, which it does when the main process is gone);
* everywhere, a daemon thread that checks every :data:`WATCH_PERIOD` s that
  the *main* process (passed explicitly: a forkserver worker's parent is the
  forkserver) still runs, and ends the worker if not.

In the main process, the command line turns SIGTERM into a
``KeyboardInterrupt`` (exit status 143, Ctrl-C's is 130); the sweep's and the
reproduction's pools then end their workers at once with :func:`stop_pool`,
as on any exception, instead of waiting for the runs in progress.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

__all__ = ["WATCH_PERIOD", "die_with", "stop_pool"]

#: How often a worker checks that the main process still runs [s].
WATCH_PERIOD = 0.5
_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def _start_time(pid: int) -> str | None:
    """The start time of ``pid`` from /proc (None: no /proc, or no such process)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read()
    except OSError:
        return None
    # Field 2 (the command) may hold spaces and parentheses: split after its last ')'.
    fields = stat[stat.rfind(b")") + 2 :].split()
    if fields[0] in (b"Z", b"X"):  # a zombie has ended, whatever its parent does
        return None
    return fields[19].decode()


def _alive(pid: int, started: str | None) -> bool:
    """Whether the process ``pid`` (started at ``started``, if known) still runs."""
    if os.path.isdir("/proc"):
        return started is not None and _start_time(pid) == started
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - someone else's process: it exists
        return True
    return True


def _set_pdeathsig() -> None:
    """Linux: ask the kernel for SIGKILL when the parent exits (elsewhere: nothing)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog remains
        pass


def die_with(main_pid: int, period: float = WATCH_PERIOD) -> None:
    """Make this worker process end when the process ``main_pid`` ends.

    Call it first thing in a pool worker's initializer. The worker is ended
    (``os._exit(1)``, no clean-up: its results have no reader any more) at
    most ``period`` [s] after the main process, at once on Linux when its
    parent is the main process. SIGTERM and SIGINT get their default
    actions back (a forked worker inherits the main process's handlers).

    Parameters
    ----------
    main_pid : int
        PID of the main process (not necessarily the parent: a forkserver's
        workers are its children).
    period : float
        Seconds between two checks of the watchdog thread [s].
    """
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent = os.getppid()
    _set_pdeathsig()
    started = _start_time(main_pid) if os.path.isdir("/proc") else None
    if not _alive(main_pid, started):
        os._exit(1)  # the main process ended before this worker was set up

    def watch():
        while True:
            time.sleep(period)
            if os.getppid() != parent or not _alive(main_pid, started):
                os._exit(1)

    threading.Thread(target=watch, name="fsmc-pin-lifeline", daemon=True).start()


def stop_pool(pool, *, kill: bool) -> None:
    """Shut a ``ProcessPoolExecutor`` down; with ``kill``, end its workers first.

    ``kill`` is for an interrupt or an error: the samples being computed are
    dropped (a rerun computes them) instead of waited for.
    """
    if kill:
        # The executor has no public way to end running tasks (3.14 adds
        # terminate_workers()): signal its processes directly.
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            with contextlib.suppress(OSError, ValueError, AttributeError):
                proc.kill()
    pool.shutdown(wait=True, cancel_futures=True)
