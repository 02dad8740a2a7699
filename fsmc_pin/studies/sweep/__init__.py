"""Monte Carlo sweeps over model error: durable, resumable, local pool or Dask.

:func:`run_sweep` runs the samples of :func:`sweep_params` missing from a
folder, then writes the reports; see :mod:`.run` for the folder's layout
and the rules a sweep keeps. The parts: :mod:`.params` (parameters, hash,
seeds), :mod:`.inputs` (checks and fingerprints before any work),
:mod:`.targets` (a command's inputs against its outputs), :mod:`.worker`
(one sample), :mod:`.store` (the folder), :mod:`.report` (summary,
Markdown, figures). The pool itself is :mod:`fsmc_pin.studies.runner`.
"""

from ..runner import FolderLock, check_scheduler
from .figures import sweep_boxplots, sweep_histograms
from .inputs import (
    builtin_fingerprint,
    controller_changes,
    controller_fingerprint,
    robot_fingerprint,
)
from .params import (
    DEFAULT_PERTURB,
    FORMAT,
    PERTURB_KEYS,
    apply_robot_options,
    canonical_conditions,
    canonical_locks,
    canonical_robot_options,
    params_hash,
    resolve_params,
    sample_seed,
    sweep_params,
)
from .report import REPORT_FILES, summarize, summary_markdown, write_reports
from .run import MAX_WORKERS_PER_CORE, check_workers, run_sweep
from .store import (
    LOCK,
    MANIFEST,
    SAMPLES,
    SweepStore,
    check_store,
    load_records,
    metric_series,
    open_store,
)
from .targets import read_scenario_inputs, scenario_inputs, sweep_targets
from .worker import run_sample, warm_kernels

__all__ = [
    "FORMAT",
    "DEFAULT_PERTURB",
    "PERTURB_KEYS",
    "sweep_params",
    "resolve_params",
    "params_hash",
    "sample_seed",
    "run_sample",
    "SweepStore",
    "open_store",
    "run_sweep",
    "summarize",
    "summary_markdown",
    "write_reports",
    "sweep_boxplots",
    "sweep_histograms",
    "load_records",
    "metric_series",
    "check_workers",
    "check_scheduler",
    "MAX_WORKERS_PER_CORE",
    # The parts other studies (compare) and commands build on.
    "REPORT_FILES",
    "LOCK",
    "MANIFEST",
    "SAMPLES",
    "FolderLock",
    "check_store",
    "apply_robot_options",
    "canonical_conditions",
    "canonical_locks",
    "canonical_robot_options",
    "builtin_fingerprint",
    "controller_changes",
    "controller_fingerprint",
    "robot_fingerprint",
    "read_scenario_inputs",
    "scenario_inputs",
    "sweep_targets",
    "warm_kernels",
]
