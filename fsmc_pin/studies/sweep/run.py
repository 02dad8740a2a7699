"""Monte Carlo sweeps over model error: durable, resumable, local pool or Dask.

A *sweep* draws ``samples`` perturbed plants from a scenario's nominal robot
(:meth:`fsmc_pin.model.robot.Robot.perturbed` with per-body factors drawn
uniformly in ``[1 - p, 1 + p]``), runs every chosen controller on each, and
records the metrics of every run. Sample ``i`` is reproducible on its own:
its plant seed is derived from ``(seed, i)`` only (:func:`sample_seed`), never
from the order in which samples happen to run.

Everything a sweep produces lives in one folder:

``manifest.json``
    The canonical parameters (:func:`sweep_params`) and their hash, written
    atomically before the first sample runs. A later sweep into the same
    folder must have the same parameters or it is refused
    (:func:`open_store`), with a message naming what differs.
``samples.jsonl``
    One JSON line per finished sample, appended and fsync'd by the one
    process that owns the folder (an exclusive ``flock`` on ``.lock``).
    A killed sweep leaves at most a torn last line; it is cut off and that
    sample recomputed when the sweep is run again.
``summary.json``, ``summary.md``, ``boxplots.png``, ``histograms.png``
    Statistics per controller and metric, computed from the store sorted by
    sample index, so they do not depend on the order samples finished in or
    on interruptions.

A sample whose simulation raises :class:`~fsmc_pin.errors.SimulationDiverged`
is recorded as diverged (with the reason) and never retried. Any other
exception is a bug or bad input: it stops the sweep, the sample is not
recorded, and a rerun tries it again.

Samples run in a local process pool (:class:`concurrent.futures.
ProcessPoolExecutor`) or, given a scheduler address, on an existing
``dask.distributed`` cluster. The worker function :func:`run_sample` is a
plain module-level function of ``(params, index)``: picklable; dask and
matplotlib are imported only when a sweep uses them.

:func:`run_sweep` ties the parts together; each part is a module of this
package: :mod:`.params` (parameters, hash, seeds), :mod:`.inputs` (checks
before any work, fingerprints of the URDF, meshes, robot and controller
files), :mod:`.targets` (a command's inputs against its outputs),
:mod:`.worker` (one sample), :mod:`.store` (the folder) and :mod:`.report`
(summary, Markdown, figures). Where the samples run (local pool, Dask,
progress bar, workers that die with the main process) is
:mod:`fsmc_pin.studies.runner`, which the reproduction and the tuning studies
share.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping

from ...errors import InputError
from ...files import check_output_dir
from ...limits import is_whole
from ...log import progress_wanted
from ..runner import Progress, check_scheduler, dask_client, default_workers, run_dask, run_local
from .params import params_hash
from .report import summarize, write_reports
from .store import open_store
from .worker import run_sample, warm_kernels

__all__ = ["run_sweep", "check_workers", "MAX_WORKERS_PER_CORE"]

#: At most this many local worker processes per core (more only oversubscribes).
MAX_WORKERS_PER_CORE = 8


def run_sweep(
    params: Mapping,
    out,
    *,
    workers: int | None = None,
    scheduler=None,
    runner: Callable[[Mapping, int], dict] | None = None,
    progress: bool | None = None,
    stream=None,
    figures: bool = True,
) -> dict:
    """Run the samples missing from ``out``, then write the reports.

    Parameters
    ----------
    params : dict
        From :func:`sweep_params` (with the controller list resolved).
    out : path
        The sweep folder (created if missing).
    workers : int, optional
        Local process pool size (default :func:`default_workers`: the usable cores); 1 runs in this
        process.
    scheduler : str or dask.distributed.Client, optional
        Run on this Dask cluster instead of the local pool.
    runner : callable, optional
        ``runner(params, index) -> record``, a picklable module-level
        function; default :func:`run_sample`.
    progress : bool, optional
        Show progress: a bar redrawn on ``stream`` (default stderr) when it
        is a terminal, else lines to the ``fsmc_pin.progress`` logger
        (:mod:`fsmc_pin.log`). Default: only on a terminal.
    stream : file, optional
        The terminal of the bar (default ``sys.stderr``).
    figures : bool
        Also draw ``boxplots.png`` and ``histograms.png`` (default True).

    Returns
    -------
    dict
        The summary (:func:`summarize`) of all N samples.
    """
    runner = runner or run_sample
    if scheduler is not None and workers is not None:
        raise InputError("give either --workers or --scheduler, not both")
    if scheduler is None:
        workers = check_workers(default_workers() if workers is None else workers)
    elif isinstance(scheduler, str):
        check_scheduler(scheduler)
    check_output_dir(out)
    n = params["samples"]
    # A scheduler is connected to before the folder is touched: an address
    # that answers nothing leaves no manifest behind.
    client, own = dask_client(scheduler) if scheduler is not None else (None, False)
    try:
        with open_store(out, params) as store:
            done = store.records()
            missing = [i for i in range(n) if i not in done]
            _collect(store, done, missing, runner, params, workers, client, progress, stream)
            records = [done[i] for i in range(n)]
    finally:
        if own:
            client.close()
    summary = summarize(records, params)
    write_reports(out, summary, records, figures=figures)
    return summary


def check_workers(workers) -> int:
    """``workers`` as a pool size: an integer from 1 to :data:`MAX_WORKERS_PER_CORE` per core.

    Raises
    ------
    InputError
        Naming ``--workers`` and the value.
    """
    cores = os.cpu_count() or 1
    if isinstance(workers, bool) or not is_whole(workers) or workers < 1:
        raise InputError(f"--workers {workers}: must be a positive integer")
    if workers > MAX_WORKERS_PER_CORE * cores:
        raise InputError(
            f"--workers {workers}: more than {MAX_WORKERS_PER_CORE} processes per core "
            f"({cores} cores) only slows the sweep down"
        )
    return int(workers)


def _collect(store, done, missing, runner, params, workers, client, progress, stream) -> None:
    """Run the ``missing`` samples, appending each record to ``store`` and ``done``."""
    stream = sys.stderr if stream is None else stream
    bar = Progress(
        params["samples"],
        params["samples"] - len(missing),
        stream=stream,
        enabled=progress_wanted(progress, stream),
    )
    results = None
    try:
        if not missing:
            return
        if client is not None:
            results = run_dask(runner, params, missing, client, tag=params_hash(params)[:12])
        else:
            warm = warm_kernels if runner is run_sample else None
            results = run_local(runner, params, missing, min(workers, len(missing)), warm)
        for rec in results:
            store.append(rec)
            done.setdefault(int(rec["index"]), rec)
            bar.step()
    finally:
        if results is not None:
            results.close()  # an interrupt here ends the pool's workers at once
        bar.close()
