"""Where the samples of a sweep run: this process, a local process pool, or Dask.

Each runner yields the records of the given sample indices as they finish
(in completion order, not index order); :func:`fsmc_pin.studies.sweep.run_sweep`
appends them to the store. :class:`Progress` is the progress bar it draws.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import sys
import threading
import time
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from ...errors import InputError
from ...log import PROGRESS
from .lifeline import stop_pool
from .worker import init_worker

__all__ = [
    "default_workers",
    "Progress",
    "pool_context",
    "run_local",
    "run_dask",
    "dask_client",
    "check_scheduler",
]


class Progress:
    """Progress of a pool's runs: done/total, rate, time left.

    On a terminal ``stream`` a one-line bar redrawn in place (at most 10
    times a second); otherwise a line every 2 s to the
    :data:`fsmc_pin.log.PROGRESS` logger, so that a log file stays readable.
    """

    def __init__(self, total: int, done: int, stream=None, enabled: bool = True):
        self.total = total
        self.start_done = done
        self.done = done
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.t0 = time.monotonic()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = 0.0
        self.draw(force=True)

    def _line(self) -> str:
        elapsed = time.monotonic() - self.t0
        new = self.done - self.start_done
        rate = new / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 30
        fill = int(width * self.done / self.total) if self.total else width
        eta = "--:--" if not math.isfinite(left) else _hms(left)
        return (
            f"[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} samples  "
            f"{rate:.2f}/s  elapsed {_hms(elapsed)}  left {eta}"
        )

    def draw(self, force: bool = False) -> None:
        """Redraw the bar, at most every 0.1 s on a terminal and 2 s in a log (unless ``force``)."""
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < (0.1 if self.tty else 2.0):
            return
        self._last = now
        if self.tty:
            self.stream.write(self._line() + "\r")
            self.stream.flush()
        else:
            PROGRESS.info("%s", self._line())

    def step(self) -> None:
        """Count one finished sample."""
        self.done += 1
        self.draw(force=self.done == self.total)

    def close(self) -> None:
        """End the bar's line on a terminal."""
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def default_workers() -> int:
    """The default number of worker processes of every command: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _hms(seconds: float) -> str:
    """``seconds`` [s] as ``MM:SS`` or ``H:MM:SS``."""
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def pool_context(params, warm=None):
    """The multiprocessing context of the local pool, and whether workers warm up themselves.

    A single-threaded caller (the command line) forks its workers after
    loading the scenario and the simulator's compiled loop itself: every
    worker starts with both in memory, in milliseconds. Forking a process
    that runs threads (a Dask client, an application) can deadlock, so then
    the workers come from a forkserver, a clean single-threaded process that
    imports the heavy modules once; each worker loads the compiled loop from
    numba's disk cache in its initializer. ``warm(params)``, if given, runs
    here before a fork, so that the workers inherit what it compiled (a
    sweep's controller kernels).

    Returns
    -------
    (context, bool)
        The context, and True if each worker must load the compiled loop.
    """
    methods = mp.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        init_worker()
        if warm is not None:
            warm(params)
        return mp.get_context("fork"), False
    if "forkserver" not in methods:
        return mp.get_context("spawn"), True
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(
        [
            "fsmc_pin.sim.simulate",
            "fsmc_pin.studies.scenarios",
            "fsmc_pin.sim.metrics",
            "fsmc_pin.sim.compiled",
        ]
    )
    return ctx, True


def run_local(runner, params, indices, workers, warm=None) -> Iterable[dict]:
    """Records of ``indices`` from ``workers`` local processes (1: in this process).

    ``runner(params, i)`` is a picklable module-level function; ``warm`` is
    passed to :func:`pool_context`. The workers end with this process, however
    it ends (:func:`.lifeline.die_with`);
    an exception or an interrupt here (or the generator closed early) ends
    them at once, dropping the samples in progress.
    """
    if workers == 1:
        for i in indices:
            yield runner(params, i)
        return
    mp_context, warm_up = pool_context(params, warm)
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp_context,
        initializer=init_worker,
        initargs=(os.getpid(), warm_up),
    )
    # Keep a bounded number of tasks in flight so that an interrupt does
    # not leave thousands of pickled tasks behind, and results stream back.
    pending = set()
    it = iter(indices)
    try:
        for i in it:
            pending.add(pool.submit(runner, params, i))
            if len(pending) >= 4 * workers:
                break
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(pool.submit(runner, params, nxt))
    except BaseException:  # an interrupt, an error, or the consumer stopped early
        stop_pool(pool, kill=True)
        raise
    stop_pool(pool, kill=False)


_SCHEMES = ("tcp", "tls", "ucx", "inproc", "ws", "wss")


def check_scheduler(address: str) -> str:
    """``address`` if it looks like a Dask scheduler address (``[scheme://]host:port``).

    Raises
    ------
    InputError
        Naming the address and the expected form.
    """
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    host, colon, port = rest.rpartition(":")
    if scheme == "inproc":
        ok = bool(rest) and not any(c.isspace() for c in rest)
    else:
        ok = (
            scheme in _SCHEMES
            and bool(host)
            and colon == ":"
            and port.isdigit()
            and 0 < int(port) < 65536
            and not any(c.isspace() or c in "/?#@" for c in host)
        )
    if not ok:
        raise InputError(
            f"--scheduler {address!r}: not a scheduler address; expected "
            "[scheme://]host:port, e.g. tcp://10.0.0.5:8786 (schemes: " + ", ".join(_SCHEMES) + ")"
        )
    return text


def dask_client(scheduler):
    """(client, own): ``scheduler`` itself if it is a Client, else a new client connected to it."""
    try:
        # dask is optional (the [dask] extra) and slow to import: only for --scheduler.
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - dask is an optional dependency
        raise InputError(
            "--scheduler needs dask.distributed: pip install 'fsmc-pin[dask]'"
        ) from None
    if not isinstance(scheduler, str):
        return scheduler, False
    address = check_scheduler(scheduler)
    try:
        return Client(address, timeout="10s"), True
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None


def run_dask(runner, params, indices, client, tag: str = "") -> Iterable[dict]:
    """Records of ``indices`` from the Dask cluster of ``client``, as they finish.

    ``tag`` names the tasks (``fsmc-sweep-TAG-INDEX``), so that two runs on one
    cluster never share a key.
    """
    from dask.distributed import as_completed  # optional, see dask_client

    futures = [
        client.submit(runner, dict(params), i, key=f"fsmc-sweep-{tag}-{i}", pure=False)
        for i in indices
    ]
    try:
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.cancel(futures)
