"""The reproduction's figures and animations, from its saved runs.

:func:`draw` writes the figures of every robot (:func:`~.plots.robot_figures`,
on the pool if there is one), the IAE bar chart and one HTML animation per
robot (FSMC and SMC side by side).
"""

from __future__ import annotations

from pathlib import Path

from .. import viz
from ..sim.result import load_result
from . import plots
from .repro_experiment import CONTEXT_CONTROLLERS, LABELS, MAIN_CONTROLLERS, ROBOTS
from .repro_runs import lookup

__all__ = ["draw", "html_job"]


def _jobs(out: Path, records) -> list[tuple]:
    """(robot, title, label -> .npz path) of every robot whose main runs were all saved."""
    jobs = []
    for key, (_, title) in ROBOTS.items():
        files = {}
        for label in MAIN_CONTROLLERS:
            rec = lookup(records, key, label)
            if rec is not None and rec["file"]:
                files[label] = str(out / "runs" / rec["file"])
        if len(files) < len(MAIN_CONTROLLERS):
            continue
        jobs.append((key, title, files))
    return jobs


def _bar_chart(summary, out: Path) -> list[str]:
    return plots.iae_bar_chart(
        summary, str(out), controllers=MAIN_CONTROLLERS + CONTEXT_CONTROLLERS, labels=LABELS
    )


def draw(out: Path, records, summary, *, html: bool, pool) -> dict:
    """Write every figure (and animation if ``html``) into ``out``.

    Parameters
    ----------
    out : Path
        Output folder of the study (the runs are in ``out/runs``).
    records : dict
        spec -> record, from :func:`~fsmc_pin.studies.repro_runs.run_all`.
    summary : dict
        The study's summary (for the bar chart).
    html : bool
        Also write one HTML animation per robot.
    pool : Executor or None
        Where the per-robot figures and animations are drawn (None: here).

    Returns
    -------
    dict
        ``{"png": sorted file names, "html": file names}``.
    """
    png, html_files = [], []
    calls = []
    for key, title, files in _jobs(out, records):
        calls.append((plots.robot_figures, (key, title, files, str(out), LABELS)))
        if html:
            calls.append((html_job, (key, title, files, str(out))))
    if pool is None:
        results = [fn(*a) for fn, a in calls]
        png += _bar_chart(summary, out)
    else:
        futs = [pool.submit(fn, *a) for fn, a in calls]
        png += _bar_chart(summary, out)  # meanwhile, in this process
        results = [f.result() for f in futs]
    for kind, names in results:
        (png if kind == "png" else html_files).extend(names)
    return {"png": sorted(png), "html": html_files}


def html_job(key, title, files, out) -> tuple:
    """The HTML animation of FSMC and SMC on robot ``key``; returns ("html", [name]).

    Module-level so that a worker process can run it.
    """
    results = [load_result(files[label]) for label in MAIN_CONTROLLERS]
    name = f"{key}_animation.html"
    viz.write_html(
        results,
        Path(out) / name,
        labels=[LABELS[label] for label in MAIN_CONTROLLERS],
        title=f"{title}: FSMC and SMC",
    )
    return "html", [name]
