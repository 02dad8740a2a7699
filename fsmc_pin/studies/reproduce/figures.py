"""The reproduction's figures and animations, from its saved runs.

:func:`draw` writes the figures of every robot (:func:`robot_figures`, on
the pool if there is one), the IAE bar chart and one HTML animation per
robot (FSMC and SMC side by side), each figure as a PNG at :data:`DPI` dpi
with an SVG of the same name beside it.

The drawing functions return a :class:`matplotlib.figure.Figure` (constrained
layout, every axis with its x label and units) and save nothing; they know
nothing of the study's robots and controllers beyond what they are given:

* :func:`joint_figure`: one joint of one robot, every controller overlaid:
  (a) desired and actual position, (b) tracking error, (c) applied torque,
  (d) a 50 ms zoom of the torque; the paper's Figures 4 and 5 (two-link,
  links 1 and 2) and the SCARA figures. A chattering torque is drawn thin,
  translucent and behind the others, the legend above the axes.
* :func:`kr_figure`: the reaching gain kr(t) of the FSMC's supervisor per
  joint, with its bounds k/9 and 8k/9.
* :func:`iae_bar_chart`: IAE per joint of every controller, both robots
  (a log scale when the values span more than
  :data:`~fsmc_pin.sim.plotting.DECADES`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import viz
from ...sim.plotting import (
    PALETTE,
    controller_colors,
    draw_overlay,
    is_prismatic,
    joint_unit,
    legend_handles,
    new_figure,
    save_figure,
    spans_decades,
)
from ...sim.result import load_result
from .experiment import CONTEXT_CONTROLLERS, LABELS, MAIN_CONTROLLERS, ROBOTS
from .runs import lookup

__all__ = [
    "draw",
    "html_job",
    "robot_figures",
    "joint_figure",
    "kr_figure",
    "iae_bar_chart",
    "iae_log_scale",
    "figure_names",
    "figure_captions",
    "DPI",
]


#: Resolution of the PNG files [dots per inch] (an SVG is written beside each).
DPI = 200


def _torque_word(joint_type) -> str:
    return "force" if is_prismatic(joint_type) else "torque"


def figure_names(key: str, n_joints: int) -> list[str]:
    """File names of the joint figures of robot ``key`` (Figures 4, 5 for the two-link)."""
    if key == "two_link":
        return [f"fig{4 + j}_two_link_joint{j + 1}.png" for j in range(n_joints)]
    return [f"fig_{key}_joint{j + 1}.png" for j in range(n_joints)]


def _figure_legend(fig, entries) -> None:
    fig.legend(
        handles=legend_handles(entries),
        loc="outside lower center",
        ncol=min(len(entries), 4),
        fontsize=8,
        frameon=False,
    )


def joint_figure(
    results: dict,
    joint: int,
    title: str,
    labels: dict | None = None,
    colors: dict | None = None,
):
    """Position, error and torque of one joint, every result overlaid; returns the Figure.

    Parameters
    ----------
    results : dict of label -> Result
        In order of importance: the first is drawn on top; the first
        result's reference is drawn as "desired". A chattering trace is
        drawn thin, translucent and behind (:func:`~fsmc_pin.sim.plotting.draw_overlay`).
    joint : int
        Joint index.
    title : str
        Figure title.
    labels : dict, optional
        label -> legend text.
    colors : dict, optional
        label -> colour; default :func:`controller_colors` in the order of ``results``.
    """
    labels = labels or {}
    colors = colors or controller_colors(results)
    first = next(iter(results.values()))
    jtype = (first.metadata.get("joint_types") or [None] * first.q.shape[1])[joint]
    pu, tu, word = joint_unit("position", jtype), joint_unit("torque", jtype), _torque_word(jtype)
    fig = new_figure((7.5, 10.0))
    axes = fig.subplots(4, 1, gridspec_kw={"height_ratios": [1, 1, 1.2, 0.9]})
    ax, zoom = axes[:3], axes[3]
    for a in ax[:2]:
        a.sharex(ax[2])
    # A 50 ms window in the middle of the run shows what the full-length torque
    # panel cannot: whether the torque switches from sample to sample.
    t_mid = 0.5 * (first.t[0] + first.t[-1])
    items = list(results.items())
    rough = set()
    for a, series in ((ax[0], "q"), (ax[1], "error"), (ax[2], "tau")):
        traces = [(r.t, getattr(r, series)[:, joint], colors[k], k) for k, r in items]
        rough.update(k for (k, _), f in zip(items, draw_overlay(a, traces)) if f and a is ax[2])
    ax[0].plot(first.t, first.qd[:, joint], "k--", lw=1.2, zorder=4)
    for label, r in items[::-1]:  # the first result on top
        w = (r.t >= t_mid) & (r.t <= t_mid + 0.05)
        zoom.step(r.t[w], r.tau[w, joint], where="post", color=colors[label], lw=0.9)
    ax[0].set_ylabel(f"position [{pu}]")
    ax[0].set_title("(a) desired and actual position", fontsize=10)
    ax[1].set_ylabel(f"error qd - q [{pu}]")
    ax[1].set_title("(b) tracking error", fontsize=10)
    ax[1].axhline(0.0, color="0.6", lw=0.6, zorder=0)
    ax[2].set_ylabel(f"{word} [{tu}]")
    ax[2].set_title(
        f"(c) applied {word}" + (" (chattering traces thin)" if rough else ""), fontsize=10
    )
    zoom.set_ylabel(f"{word} [{tu}]")
    zoom.set_title(f"(d) zoom: {t_mid:g} s to {t_mid + 0.05:g} s (held samples)", fontsize=10)
    for a in axes:
        a.set_xlabel("time [s]")
        a.grid(True, lw=0.4, alpha=0.6)
    entries = [("desired", "k", "--")] + [(labels.get(k, k), colors[k], "-") for k in results]
    _figure_legend(fig, entries)
    fig.suptitle(title, fontsize=11)
    return fig


def kr_figure(result, title: str, color: str = PALETTE[0]):
    """kr(t) of the adaptive FSMC per joint (in ``color``), with the bounds k/9 and 8k/9.

    Units N m, or N for a prismatic joint; returns the Figure.
    """
    kr = result.signals["kr"]
    n = kr.shape[1]
    params = (result.metadata.get("controller") or {}).get("params") or {}
    k = np.broadcast_to(np.asarray(params.get("k", np.nan), dtype=float), (n,))
    types = result.metadata.get("joint_types") or [None] * n
    names = result.joint_names
    fig = new_figure((7.5, 2.1 * n + 1.0))
    ax = fig.subplots(n, 1, sharex=True, squeeze=False)
    for j in range(n):
        a = ax[j, 0]
        a.plot(result.t, kr[:, j], color=color, lw=0.9)
        if np.isfinite(k[j]):
            a.axhline(k[j] / 9, color="0.4", ls=":", lw=1)
            a.axhline(8 * k[j] / 9, color="0.4", ls=":", lw=1)
        a.set_ylabel(f"kr [{joint_unit('torque', types[j])}]")
        a.set_xlabel("time [s]")
        a.tick_params(labelbottom=True)
        a.set_title(f"{names[j]}", fontsize=10)
        a.grid(True, lw=0.4, alpha=0.6)
    _figure_legend(fig, [("kr = k kf", color, "-"), ("k/9, 8k/9 (bounds)", "0.4", ":")])
    fig.suptitle(title, fontsize=11)
    return fig


def _iae_values(rob, controllers) -> list:
    return [v for c in controllers for v in (rob["controllers"].get(c, {}).get("iae") or [])]


def iae_log_scale(summary: dict, controllers=None) -> bool:
    """Whether :func:`iae_bar_chart` draws a log scale (the IAEs span decades)."""
    robots = summary["robots"]
    if controllers is None:
        controllers = [c for rob in robots.values() for c in rob["controllers"]]
    return spans_decades([v for rob in robots.values() for v in _iae_values(rob, controllers)])


def iae_bar_chart(summary: dict, *, controllers=None, labels: dict | None = None):
    """Grouped bars of IAE per joint and controller, one panel per robot; returns the Figure.

    Parameters
    ----------
    summary : dict
        ``summary["robots"][key]`` holds ``title``, ``joint_names``,
        ``joint_types`` and ``controllers`` (label -> metrics with ``iae``
        [rad s or m s]).
    controllers : sequence of str, optional
        The controllers drawn, in this order (which also assigns the colours);
        default: every controller of the summary, in its order.
    labels : dict, optional
        label -> legend text.
    """
    robots = summary["robots"]
    if controllers is None:
        controllers = [c for rob in robots.values() for c in rob["controllers"]]
    controllers = list(dict.fromkeys(controllers))
    colors = controller_colors(controllers)
    legend = labels or {}
    log = iae_log_scale(summary, controllers)
    fig = new_figure((10, 4.6))
    axes = fig.subplots(1, len(robots), squeeze=False)
    for a, (key, rob) in zip(axes[0], robots.items()):
        joints = rob["joint_names"] or []
        types = rob["joint_types"] or [None] * len(joints)
        width = 0.8 / len(controllers)
        x = np.arange(len(joints))
        for i, label in enumerate(controllers):
            iae = rob["controllers"].get(label, {}).get("iae")
            if iae is not None:
                offset = (i - (len(controllers) - 1) / 2) * width
                a.bar(x + offset, iae, width, color=colors[label])
        a.set_xticks(x)
        a.set_xticklabels([f"{n}\n[{joint_unit('iae', t)}]" for n, t in zip(joints, types)])
        a.set_xlabel("joint [unit of its IAE]")
        units = sorted({joint_unit("iae", t) for t in types})
        a.set_yscale("log" if log else "linear")
        a.set_ylabel(f"IAE [{' or '.join(units)}]" + (" (log scale)" if log else ""))
        a.set_title(rob.get("title", key), fontsize=10)
        a.grid(True, axis="y", which="both", lw=0.4, alpha=0.5)
    entries = [(legend.get(c, c), colors[c], "-") for c in controllers]
    fig.legend(
        handles=legend_handles(entries), loc="outside right upper", fontsize=7, frameon=False
    )
    fig.suptitle("IAE per joint (eq. 32), perturbed plant with disturbance", fontsize=11)
    return fig


def figure_captions(summary: dict) -> list[tuple[str, str]]:
    """(file name, caption) of every PNG figure, in reading order."""
    out = []
    for key, rob in summary["robots"].items():
        joints = rob["joint_names"] or []
        short = rob.get("title", key)
        for j, name in enumerate(figure_names(key, len(joints))):
            fig_no = f"Figure {4 + j} (rebuilt): " if key == "two_link" else ""
            out.append(
                (name, f"{fig_no}{short}, {joints[j]}: position, error, torque; FSMC and SMC")
            )
        out.append((f"fig_kr_{key}.png", f"{short}: kr(t) of the FSMC supervisor"))
    scale = " (log scale)" if iae_log_scale(summary) else ""
    out.append(("fig_iae.png", f"IAE per joint of every controller{scale}"))
    return [(n, c) for n, c in out if n in set(summary.get("figures", {}).get("png", [n]))]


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
    """``path`` (.png) at :data:`~.DPI` dpi, and the SVG beside it."""
    save_figure(fig, path, dpi=DPI, svg=True)


def _bar_chart(summary, out: Path) -> list[str]:
    fig = iae_bar_chart(summary, controllers=MAIN_CONTROLLERS + CONTEXT_CONTROLLERS, labels=LABELS)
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
    names = figure_names(key, n)
    out = Path(out)
    short = title.split(" (")[0]
    colors = controller_colors(results)
    for j in range(n):
        fig_no = f"Figure {4 + j}: " if key == "two_link" else ""
        fig = joint_figure(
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
        fig = kr_figure(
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
