"""Reproduce the paper's Sec. 5 end to end: Table 3, Figures 4-5, a verdict on every claim.

:func:`reproduce` runs both experiments of the paper (the two-link arm with
payload, Sec. 5.1, and the three-link SCARA, Sec. 5.2, as the bundled
scenarios ``paper_two_link`` and ``paper_scara``) with every controller of
the registry, then the runs a verdict needs (the same controllers on the
*unperturbed* plant, for robustness) and the runs of a sensitivity study
over what the paper does not print (payload mass, the SCARA Coulomb
coefficient, the FSMC normalization factors and the s' filter, the control
rate: 10 kHz instead of 1 kHz for FSMC and SMC). Runs are
independent and go to a process pool. Everything lands in one folder:

=======================  ====================================================
``table3.md/.json``      IAE per joint of FSMC and SMC, chattering index and
                         effort beside it (the paper's Table 3, rebuilt)
``context.md/.json``     the same metrics for smc_bl, fuzzy_smc, pd,
                         pd_gravity, ctc
``claims.md/.json``      each claim of the paper, our number, a verdict
``sensitivity.md/.json`` the claims' outcome under each varied assumption
``fig*.png``             Figures 4-5 (two-link), the SCARA figures, kr(t),
                         the IAE bar chart
``*_animation.html``     one self-contained animation per robot (FSMC, SMC)
``runs/*.npz``           every run (:meth:`fsmc_pin.sim.result.Result.load`), so
                         every number can be recomputed
``report.md``            all of the above as one page
``summary.json``         every run's metrics, the assumptions, the timings
=======================  ====================================================

How each claim is made measurable (the thresholds are assumptions too and
are listed with the others, :data:`CLAIM_THRESHOLDS`):

* **smaller IAE**: FSMC's IAE (eq. 32) is below SMC's on every joint.
* **faster response**: the settling time, the time after which ``|e|``
  stays below ``band`` for the rest of the run, is no later for FSMC than
  for SMC on every joint and earlier on at least one.
* **same effort except at the start**: ``int tau^2 dt`` over
  ``[t_start, T]`` differs from SMC's by at most ``effort_tol`` (relative) on
  every joint.
* **no chattering**: the share of FSMC's torque power above 10 Hz
  (:func:`fsmc_pin.sim.metrics.high_frequency_share`) over ``[t_start, T]`` is
  below ``hf_max`` on every joint.
* **robust to the parameter change**: FSMC's IAE (summed over the joints)
  on the perturbed plant is at most ``robust_max`` times the one on the
  nominal plant (same disturbance, same reference).

A claim is made for both robots: it holds if it holds on each. It is
*confirmed* if it holds at the baseline assumptions and under every varied
assumption (one variation at a time, the other robot at its baseline),
*refuted* if it fails at the baseline and under every variation, and
*depends on* the named assumptions whose variation changes the outcome
otherwise.

This module is the study's entry point; the study itself is split by
concept: :mod:`~fsmc_pin.studies.reproduce.experiment` (robots, controllers,
claims, thresholds, the variants and the run plan),
:mod:`~fsmc_pin.studies.reproduce.runs` (one run, its metrics, the pool),
:mod:`~fsmc_pin.studies.reproduce.claims` (claims and verdicts),
:mod:`~fsmc_pin.studies.reproduce.summary` (``summary.json``, assumptions),
:mod:`~fsmc_pin.studies.reproduce.tables` and
:mod:`~fsmc_pin.studies.reproduce.report` (Markdown), and
:mod:`~fsmc_pin.studies.reproduce.figures` (figures, animations).
"""

from __future__ import annotations

import math
import os
import shutil
import time
from pathlib import Path

from ...errors import InputError
from ...files import check_output_dir, check_output_file, write_atomic, write_json
from ..runner import default_workers, stop_pool
from .beyond import beyond_answer, beyond_rows
from .experiment import (
    CONTEXT_CONTROLLERS,
    MAIN_CONTROLLERS,
    plan_runs,
    thresholds,
)
from .figures import draw
from .report import render_report
from .runs import (
    Progress,
    compile_kernels,
    make_pool,
    run_all,
)
from .summary import summarize, table_json
from .tables import (
    render_claims,
    render_context,
    render_sensitivity,
    render_table3,
    render_vs_boundary_layer,
)

__all__ = ["reproduce", "MAX_WORKERS_PER_CORE", "MIN_DURATION"]


#: At most this many worker processes per core (more only oversubscribes).
MAX_WORKERS_PER_CORE = 8
#: The shortest run [s]: a few control periods of the slowest rate (1 kHz).
MIN_DURATION = 0.01


def _check_options(out, workers, duration, doc) -> tuple[Path, Path | None]:
    """Check every option before any work; returns ``out`` and ``doc`` as paths.

    Raises
    ------
    InputError
        Naming the option: workers not an integer in [1, 8 per core], a
        duration not a finite time >= :data:`MIN_DURATION` [s], an output
        folder or file that cannot be written.
    """
    cores = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"--workers {workers!r}: must be an integer >= 1")
    if workers > MAX_WORKERS_PER_CORE * cores:
        raise InputError(
            f"--workers {workers}: more than {MAX_WORKERS_PER_CORE} processes per core "
            f"({cores} cores) only slows the study down"
        )
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, (int, float)):
            raise InputError(f"--duration {duration!r}: not a number [s]")
        if not (math.isfinite(duration) and duration >= MIN_DURATION):
            raise InputError(f"--duration {duration!r}: must be a finite time >= {MIN_DURATION} s")
    out = check_output_dir(out)
    check_output_dir(out / "runs")
    if doc is not None:
        doc = check_output_file(doc, "--doc")
        check_output_dir(doc.parent / "img", "--doc")
        if _written_by_study(doc, out):
            raise InputError(
                f"--doc {doc}: is where the study writes one of its own files in --out {out}"
            )
    return out, doc


#: The files the study writes to its folder (besides figures, animations and runs).
_OWN_FILES = (
    "report.md",
    "summary.json",
    "table3.md",
    "context.md",
    "claims.md",
    "sensitivity.md",
    "vs_boundary_layer.md",
)


def _written_by_study(path: Path, out: Path) -> bool:
    """True if the study writes ``path`` itself: its reports and JSON, a figure, an
    animation, anything under ``runs/`` (the names of figures and runs depend on the
    plan, so a pattern covers them), or the folder itself."""
    target, root = Path(path).resolve(), Path(out).resolve()
    if target == root:
        return True
    if root not in target.parents:
        return False
    rel = target.relative_to(root)
    if rel.parts[0] == "runs":
        return True
    name = rel.name
    own = {*_OWN_FILES, *(n[: -len(".md")] + ".json" for n in _OWN_FILES)}
    return len(rel.parts) == 1 and (
        name in own
        or name.startswith("fig")
        and name.endswith((".png", ".svg"))
        or name.endswith("_animation.html")
    )


def _run_and_draw(specs, out: Path, progress: Progress, pool, *, quick, workers, html, t_begin):
    """Run every spec, summarize, draw; returns (records, summary) with ``timing`` set."""
    records = run_all(specs, out / "runs", pool, progress, thresholds(quick))
    t_runs = time.perf_counter() - t_begin
    summary = summarize(records, quick=quick, workers=workers)
    progress.say("figures" + (" and animations" if html else ""))
    t_fig = time.perf_counter()
    summary["figures"] = draw(out, records, summary, html=html, pool=pool)
    t_fig = time.perf_counter() - t_fig
    summary["timing"] = {
        "runs_s": t_runs,
        "figures_s": t_fig,
        "run_cpu_s": sum(r["wall_s"] for r in records.values()),
    }
    return records, summary


def _study(out: Path, progress: Progress, *, quick, workers, html, duration, t_begin) -> dict:
    """Compile, plan (the pilot runs), run and draw, on one pool ended however this ends."""
    pool = make_pool(workers)
    try:
        compile_kernels(progress, pool)
        progress.say("planning the runs (pilot runs of the s' variant)")
        specs = plan_runs(quick=quick, duration=duration)
        progress.total = len(specs)
        progress.say(f"{len(specs)} runs on {workers} worker(s)")
        _, summary = _run_and_draw(
            specs, out, progress, pool, quick=quick, workers=workers, html=html, t_begin=t_begin
        )
    except BaseException:  # an error or an interrupt (Ctrl-C, SIGTERM): end the workers now
        if pool is not None:
            stop_pool(pool, kill=True)
        raise
    if pool is not None:
        stop_pool(pool, kill=False)
    return summary


def _write_tables(out: Path, summary: dict) -> dict:
    """Write the Markdown and JSON tables; returns the Markdown ones by name."""
    md = {
        "table3": render_table3(summary),
        "context": render_context(summary),
        "claims": render_claims(summary),
        "sensitivity": render_sensitivity(summary),
        "vs_boundary_layer": render_vs_boundary_layer(summary),
    }
    for name, text in md.items():
        write_atomic(out / f"{name}.md", text)
    write_json(out / "table3.json", table_json(summary, MAIN_CONTROLLERS))
    write_json(out / "context.json", table_json(summary, CONTEXT_CONTROLLERS))
    write_json(
        out / "claims.json", {"claims": summary["claims"], "thresholds": summary["thresholds"]}
    )
    write_json(out / "sensitivity.json", {"sensitivity": summary["sensitivity"]})
    write_json(out / "vs_boundary_layer.json", {"vs_boundary_layer": summary["vs_boundary_layer"]})
    return md


def _write_doc(doc, out: Path, summary: dict, md: dict) -> None:
    """The report as ``doc``, its figures copied beside it as ``img/repro_*.png``."""
    doc = Path(doc)
    img = doc.parent / "img"
    img.mkdir(parents=True, exist_ok=True)
    for f in summary["figures"]["png"]:
        shutil.copyfile(out / f, img / f"repro_{f}")
    write_atomic(doc, render_report(summary, fig_dir="img/repro_", md=md, for_doc=True))


def reproduce(
    out="reproduction",
    *,
    quick: bool = False,
    workers: int | None = None,
    doc=None,
    html: bool = True,
    duration: float | None = None,
) -> dict:
    """Run the whole study and write its tables, figures, runs and report to ``out``.

    Parameters
    ----------
    out : path
        Output folder (created).
    quick : bool
        Smoke run: :data:`QUICK_DURATION` s per run and fewer sensitivity points.
    workers : int
        Processes for the independent runs (1: in this process).
    doc : path, optional
        Also write the report as this Markdown file (``docs/reproduction.md``),
        with its figures copied beside it as ``img/repro_*.png``.
    html : bool
        Write one HTML animation per robot (FSMC and SMC side by side).
    duration : float, optional
        Simulated time of every run [s] (overrides the scenarios' and quick's).

    Returns
    -------
    dict
        The summary also written as ``summary.json``.

    Notes
    -----
    Progress goes to the ``fsmc_pin.progress`` logger at INFO
    (:mod:`fsmc_pin.log`); ``fsmc-pin reproduce`` shows it on a terminal.
    """
    workers = default_workers() if workers is None else workers
    out, doc = _check_options(out, workers, duration, doc)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    t_begin = time.perf_counter()
    progress = Progress(total=0)
    progress.say(f"reproducing the paper's experiments -> {out}/")
    summary = _study(
        out, progress, quick=quick, workers=workers, html=html, duration=duration, t_begin=t_begin
    )
    rows = beyond_rows(summary)
    summary["beyond_the_paper"] = {"rows": rows, "answer": beyond_answer(rows)}
    md = _write_tables(out, summary)
    summary["timing"]["total_s"] = time.perf_counter() - t_begin
    write_json(out / "summary.json", summary)
    write_atomic(out / "report.md", render_report(summary, fig_dir="", md=md))
    if doc is not None:
        _write_doc(doc, out, summary, md)
    progress.say(f"done in {summary['timing']['total_s']:.1f} s")
    return summary
