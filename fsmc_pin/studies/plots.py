"""Matplotlib figures of the studies: the reproduction's and a sweep's.

Every function returns a :class:`matplotlib.figure.Figure` (constrained
layout, every axis with its x label and units) and saves nothing: the
callers (:mod:`~fsmc_pin.studies.reproduce.figures`,
:mod:`~fsmc_pin.studies.sweep.report`) write them with
:func:`~fsmc_pin.sim.plotting.save_figure`.

* :func:`joint_figure`: one joint of one robot, every controller overlaid:
  (a) desired and actual position, (b) tracking error, (c) applied torque,
  (d) a 50 ms zoom of the torque; the paper's Figures 4 and 5 (two-link,
  links 1 and 2) and the SCARA figures. A chattering torque is drawn thin,
  translucent and behind the others, the legend above the axes.
* :func:`kr_figure`: the reaching gain kr(t) of the FSMC's supervisor per
  joint, with its bounds k/9 and 8k/9.
* :func:`iae_bar_chart`: IAE per joint of every controller, both robots.
* :func:`sweep_boxplots`, :func:`sweep_histograms`: the distribution of each
  metric over a sweep's plants, per controller.

A metric whose values span more than :data:`DECADES` (max/min) is drawn on a
log scale. Controllers get their colours from :data:`PALETTE` in the order
they are drawn (:func:`controller_colors`). The module knows nothing of the
study's robots and controllers beyond what it is given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..sim.plotting import (
    PALETTE,
    controller_colors,
    draw_overlay,
    is_prismatic,
    joint_unit,
    legend_handles,
    new_figure,
)

__all__ = [
    "PALETTE",
    "controller_colors",
    "joint_figure",
    "kr_figure",
    "iae_bar_chart",
    "iae_log_scale",
    "sweep_boxplots",
    "sweep_histograms",
    "spans_decades",
    "figure_names",
    "figure_captions",
    "DPI",
    "DECADES",
]

#: Resolution of the PNG files [dots per inch] (an SVG is written beside each).
DPI = 200

#: A metric is drawn on a log scale when its largest positive value exceeds
#: its smallest by more than this factor.
DECADES = 100.0


def spans_decades(values, factor: float = DECADES) -> bool:
    """True if the finite ``values`` are all > 0 and max/min exceeds ``factor``."""
    arr = np.asarray([v for v in np.ravel(values) if v is not None], dtype=float)
    arr = arr[np.isfinite(arr)]
    return arr.size > 1 and bool(np.all(arr > 0)) and arr.max() > factor * arr.min()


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


# -- sweeps ------------------------------------------------------------------------


def _sweep_series(records, name: str, key: str) -> list[float]:
    vals = []
    for rec in records:
        run = rec["runs"].get(name)
        if run and not run["diverged"] and run["metrics"].get(key) is not None:
            vals.append(float(run["metrics"][key]))
    return vals


def _sweep_grid(summary: Mapping, keys, width: float = 4.4, height: float = 3.6):
    ncol = min(3, len(keys))
    nrow = math.ceil(len(keys) / ncol)
    fig = new_figure((width * ncol, height * nrow + 0.6))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    p = summary["params"]
    fig.suptitle(f"{p['scenario']}: {p['samples']} plants", fontsize=11)
    return fig, list(axes.flat)[: len(keys)]


def _axis_label(key: str, units: Mapping) -> str:
    unit = units.get(key)
    return f"{key} [{unit}]" if unit else key


def sweep_boxplots(summary: Mapping, records: Sequence[Mapping], keys: Sequence[str]):
    """One box plot per metric of ``keys`` (controllers side by side); None if no keys.

    Units come from ``summary["units"]`` (metric -> unit); a metric that
    spans decades gets a log scale; long controller names are rotated.
    """
    if not keys:
        return None
    names = list(summary["controllers"])
    units = summary.get("units") or {}
    colors = controller_colors(names)
    fig, axes = _sweep_grid(summary, keys)
    rotate = len(names) > 3 or sum(len(n) for n in names) > 18
    for ax, key in zip(axes, keys):
        data = [_sweep_series(records, n, key) for n in names]
        box = ax.boxplot([d if d else [np.nan] for d in data], patch_artist=True)
        for patch, n in zip(box["boxes"], names):
            patch.set(facecolor=colors[n], alpha=0.45)
        ax.set_xticks(range(1, len(names) + 1))
        ax.set_xticklabels(names, rotation=30 if rotate else 0, ha="right" if rotate else "center")
        if spans_decades([v for d in data for v in d]):
            ax.set_yscale("log")
        ax.set_title(key, fontsize=10)
        ax.set_xlabel("controller")
        ax.set_ylabel(_axis_label(key, units) + (" (log)" if ax.get_yscale() == "log" else ""))
        ax.grid(True, alpha=0.3)
    return fig


def sweep_histograms(summary: Mapping, records: Sequence[Mapping], keys: Sequence[str]):
    """One histogram per metric of ``keys`` (controllers overlaid, shared bins); None if no keys.

    The x axis is the metric with its unit (log scale, log-spaced bins, when
    the values span decades), the y axis the number of samples.
    """
    if not keys:
        return None
    names = list(summary["controllers"])
    units = summary.get("units") or {}
    colors = controller_colors(names)
    fig, axes = _sweep_grid(summary, keys)
    for ax, key in zip(axes, keys):
        data = {n: _sweep_series(records, n, key) for n in names}
        every = [v for d in data.values() for v in d if math.isfinite(v)]
        log = spans_decades(every)
        count = min(30, max(5, len(every) // (4 * max(1, len(names)))))
        if not every:
            bins = count
        elif log:
            bins = np.geomspace(min(every), max(every), count + 1)
        else:
            bins = np.histogram_bin_edges(every, bins=count)
        for n, d in data.items():
            d = [v for v in d if math.isfinite(v)]
            if d:
                ax.hist(d, bins=bins, alpha=0.5, label=n, color=colors[n])
        if log:
            ax.set_xscale("log")
        ax.set_title(key, fontsize=10)
        ax.set_xlabel(_axis_label(key, units) + (" (log)" if log else ""))
        ax.set_ylabel("samples")
        ax.tick_params(axis="x", labelrotation=20)
        if any(data.values()):
            ax.legend(fontsize=8)
    return fig
