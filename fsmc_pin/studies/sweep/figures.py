"""The figures of a sweep: the distribution of each metric over the plants, per controller.

Each function returns a :class:`matplotlib.figure.Figure` and saves nothing
(:func:`fsmc_pin.studies.sweep.report.write_figures` saves them with
:func:`~fsmc_pin.sim.plotting.save_figure`). A metric whose values span more
than :data:`~fsmc_pin.sim.plotting.DECADES` is drawn on a log scale.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ...sim.plotting import controller_colors, new_figure, spans_decades
from .store import metric_series

__all__ = ["sweep_boxplots", "sweep_histograms"]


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
        data = [metric_series(records, n, key) for n in names]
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
        data = {n: metric_series(records, n, key) for n in names}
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
