"""The reproduction's figures and animations, from its saved runs.

:func:`draw` writes the figures of every robot (:func:`robot_figures`, on
the pool if there is one), the IAE bar chart and one HTML animation per
robot (FSMC and SMC side by side). The figures are drawn by
:mod:`~fsmc_pin.studies.plots` and saved here, each as a PNG at
:data:`~fsmc_pin.studies.plots.DPI` dpi with an SVG of the same name beside it.
"""

from __future__ import annotations

from pathlib import Path

from ... import viz
from ...sim.plotting import save_figure
from ...sim.result import load_result
from .. import plots
from .experiment import CONTEXT_CONTROLLERS, LABELS, MAIN_CONTROLLERS, ROBOTS
from .runs import lookup

__all__ = ["draw", "html_job", "robot_figures"]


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


def _save(fig, path) -> None:
    """``path`` (.png) at :data:`~.plots.DPI` dpi, and the SVG beside it."""
    save_figure(fig, path, dpi=plots.DPI, svg=True)


def _bar_chart(summary, out: Path) -> list[str]:
    fig = plots.iae_bar_chart(
        summary, controllers=MAIN_CONTROLLERS + CONTEXT_CONTROLLERS, labels=LABELS
    )
    _save(fig, out / "fig_iae.png")
    return ["fig_iae.png"]


def robot_figures(key: str, title: str, files: dict, out, labels: dict | None = None) -> tuple:
    """All figures of one robot from its saved runs (label -> .npz); returns ("png", names).

    Module-level so that a worker process can run it. ``labels`` maps a
    controller label to its legend text; colours follow the order of
    ``files``. Each PNG has its SVG beside it (same name, ``.svg``).
    """
    results = {label: load_result(path) for label, path in files.items()}
    first = next(iter(results.values()))
    n = first.q.shape[1]
    names = plots.figure_names(key, n)
    out = Path(out)
    short = title.split(" (")[0]
    colors = plots.controller_colors(results)
    for j in range(n):
        fig_no = f"Figure {4 + j}: " if key == "two_link" else ""
        fig = plots.joint_figure(
            results,
            j,
            f"{fig_no}{short}, {first.joint_names[j]}: FSMC vs SMC",
            labels=labels,
            colors=colors,
        )
        _save(fig, out / names[j])
    written = list(names)
    if "fsmc" in results and "kr" in results["fsmc"].signals:
        name = f"fig_kr_{key}.png"
        fig = plots.kr_figure(
            results["fsmc"],
            f"{short}: reaching gain kr(t) of the FSMC supervisor",
            color=colors["fsmc"],
        )
        _save(fig, out / name)
        written.append(name)
    return "png", written


def draw(out: Path, records, summary, *, html: bool, pool) -> dict:
    """Write every figure (and animation if ``html``) into ``out``.

    Parameters
    ----------
    out : Path
        Output folder of the study (the runs are in ``out/runs``).
    records : dict
        spec -> record, from :func:`~fsmc_pin.studies.reproduce.runs.run_all`.
    summary : dict
        The study's summary (for the bar chart).
    html : bool
        Also write one HTML animation per robot.
    pool : Executor or None
        Where the per-robot figures and animations are drawn (None: here).

    Returns
    -------
    dict
        ``{"png": sorted file names, "svg": the SVG beside each, "html": file names}``.
    """
    png, html_files = [], []
    calls = []
    for key, title, files in _jobs(out, records):
        calls.append((robot_figures, (key, title, files, str(out), LABELS)))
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
    png = sorted(png)
    return {"png": png, "svg": [p[: -len(".png")] + ".svg" for p in png], "html": html_files}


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
