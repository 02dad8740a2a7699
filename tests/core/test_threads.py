"""The processes fsmc_pin runs: one thread per BLAS/OpenMP pool, warnings kept in the worker.

Every pool worker (sweep and compare, reproduce, tuning) and the command
line's own process run each BLAS and OpenMP pool on one thread
(:mod:`fsmc_pin.threads`): on small matrices a second thread only spins, and
N workers on N cores then give far less than N times one. A worker's
warnings become log lines; the caller's process keeps its own warnings
display and filters.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import warnings

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from fsmc_pin.studies.reproduce import runs as repro_runs
from fsmc_pin.studies.runner import run_local
from fsmc_pin.studies.sweep import resolve_params, run_sweep
from fsmc_pin.studies.tuning import common as tuning_common
from fsmc_pin.threads import THREAD_ENV


@pytest.fixture
def unlimited(monkeypatch):
    """This process with two threads per pool and no thread variables, as a user's may be.

    A forked worker inherits this state and a spawned one starts from this
    environment, so a worker that does not limit its own pools shows it
    (an earlier test's ``main()`` may have limited this process).
    """
    for name in THREAD_ENV:
        monkeypatch.delenv(name, raising=False)
    with threadpool_limits(limits=2):
        yield


def _pool_report(*_args) -> dict:
    """In a worker: its pools' thread counts, and what its warnings become."""
    seen = []

    class Keep(logging.Handler):
        def emit(self, record):
            seen.append(record.getMessage())

    log = logging.getLogger("fsmc_pin.worker")
    handler = Keep()
    log.addHandler(handler)
    try:
        for _ in range(3):
            warnings.warn("overflow in a test worker", RuntimeWarning, stacklevel=1)
    finally:
        log.removeHandler(handler)
    return {
        "pid": os.getpid(),
        "threads": sorted({i["num_threads"] for i in threadpool_info()}),
        "pools": len(threadpool_info()),
        "logged": seen,
    }


def test_a_sweep_worker_runs_one_thread_per_pool_and_logs_its_warnings_once(unlimited):
    params = {"samples": 2}
    reports = list(run_local(_pool_report, params, [0, 1], workers=2))
    assert len(reports) == 2
    logged = {}
    for r in reports:
        assert r["pools"] >= 1  # numpy's BLAS at least: the check is not empty
        assert r["threads"] == [1], r
        logged.setdefault(r["pid"], []).extend(r["logged"])
    # Once per worker process (one worker may have run both tasks), however often warned.
    line = "warning in a worker: RuntimeWarning: overflow in a test worker"
    assert all(lines == [line] for lines in logged.values()), logged


def test_a_reproduce_worker_runs_one_thread_per_pool(unlimited):
    pool = repro_runs.make_pool(2)
    try:
        reports = [f.result() for f in [pool.submit(_pool_report) for _ in range(2)]]
    finally:
        pool.shutdown()
    assert all(r["pools"] >= 1 and r["threads"] == [1] for r in reports), reports


def test_a_tuning_worker_runs_one_thread_per_pool(unlimited, monkeypatch):
    # The tuning pool forks (the default on Linux): its workers run the patched task.
    if sys.platform != "linux":  # pragma: no cover
        pytest.skip("the patched task reaches the workers by fork")
    monkeypatch.setattr(tuning_common, "run_one", _pool_report)
    reports = tuning_common.map_tasks([{}, {}], jobs=2)
    assert all(r["pools"] >= 1 and r["threads"] == [1] for r in reports), reports


@pytest.mark.subprocess
def test_the_command_line_limits_its_own_pools():
    code = (
        "import json, numpy\n"
        "from threadpoolctl import threadpool_info\n"
        "from fsmc_pin.cli import main\n"
        "assert main(['-q', 'controllers']) == 0\n"
        "print(json.dumps(sorted({i['num_threads'] for i in threadpool_info()})))\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in THREAD_ENV}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    ).stdout
    assert json.loads(out.splitlines()[-1]) == [1]


def test_a_sweep_leaves_the_callers_warnings_alone(tmp_path):
    params = resolve_params("paper_two_link", samples=2, controllers=["pd"], seed=0, duration=0.1)
    before_show, before_filters = warnings.showwarning, list(warnings.filters)
    run_sweep(params, tmp_path / "s", workers=2, progress=False)
    assert warnings.showwarning is before_show
    assert list(warnings.filters) == before_filters
