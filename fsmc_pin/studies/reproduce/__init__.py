"""Reproduce the paper's Sec. 5 end to end: Table 3, Figures 4-5, a verdict on every claim.

:func:`reproduce` is the one entry point (``fsmc-pin reproduce``); see
:mod:`.pipeline` for what it writes. The parts: :mod:`.experiment` (robots,
controllers, claims, thresholds, variants), :mod:`.runs` (one run and its
metrics, all of them on a pool), :mod:`.claims`, :mod:`.summary`,
:mod:`.tables`, :mod:`.report`, :mod:`.beyond` and :mod:`.figures`.
"""

from .claims import compare_boundary_layer, evaluate_claims
from .experiment import (
    CLAIM_THRESHOLDS,
    CLAIMS,
    CONTEXT_CONTROLLERS,
    FAST_CONTROLLERS,
    FAST_DT,
    LABELS,
    MAIN_CONTROLLERS,
    QUICK_DURATION,
    QUICK_T_START,
    ROBOTS,
    STORE_DT,
    RunSpec,
    fast_substeps,
    plan_runs,
    sensitivity_variants,
    thresholds,
)
from .pipeline import reproduce
from .report import discussion, render_report
from .runs import execute_run, run_metrics, settling_time
from .summary import assumptions
from .tables import (
    render_claims,
    render_context,
    render_sensitivity,
    render_table3,
    render_vs_boundary_layer,
)

__all__ = [
    "reproduce",
    "plan_runs",
    "RunSpec",
    "execute_run",
    "run_metrics",
    "settling_time",
    "evaluate_claims",
    "ROBOTS",
    "MAIN_CONTROLLERS",
    "CONTEXT_CONTROLLERS",
    "CLAIMS",
    "CLAIM_THRESHOLDS",
    "QUICK_DURATION",
    "thresholds",
    "LABELS",
    "QUICK_T_START",
    "FAST_DT",
    "STORE_DT",
    "FAST_CONTROLLERS",
    "fast_substeps",
    "sensitivity_variants",
    "compare_boundary_layer",
    "assumptions",
    "render_table3",
    "render_context",
    "render_claims",
    "render_vs_boundary_layer",
    "render_sensitivity",
    "render_report",
    "discussion",
]
