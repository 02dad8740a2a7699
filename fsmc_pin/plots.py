"""The figures of fsmc_pin, in one place: every function returns a matplotlib Figure.

Nothing here saves or shows a figure unless asked: :func:`save_figure` writes
one atomically (PNG, SVG or PDF by the suffix, optionally the SVG beside a
PNG); a notebook displays a returned figure; ``fig=plt.figure()`` makes one
that ``plt.show()`` opens. matplotlib is imported only when a figure is drawn
(``import fsmc_pin.plots`` does not import it). docs/plotting.md has examples.

Results (:mod:`fsmc_pin.sim.plotting`)
    :func:`plot_result` (also ``Result.plot``), :func:`plot_results` (several
    results overlaid, or ``layout="panels"``).
Reproduction (:mod:`fsmc_pin.studies.reproduce.figures`)
    :func:`joint_figure`, :func:`kr_figure`, :func:`iae_bar_chart`.
Sweeps (:mod:`fsmc_pin.studies.sweep.figures`)
    :func:`sweep_boxplots`, :func:`sweep_histograms`.
Tuning (:mod:`fsmc_pin.studies.tuning.figures`)
    :func:`tuning_figure` (normalized IAE vs chattering ratio per arm).
Comparisons (:mod:`fsmc_pin.studies.compare.figures`)
    :func:`compare_scatter` (IAE vs chattering index, log axes),
    :func:`compare_boxplots` (IAE over the samples), from the data of
    :func:`compare_figure_data` of a ``fsmc-pin compare`` folder.
"""

from __future__ import annotations

from .sim.plotting import (
    FIGURE_FORMATS,
    PALETTE,
    check_signals,
    controller_colors,
    is_chattering,
    joint_unit,
    plot_result,
    plot_results,
    resolve_joints,
    save_figure,
)
from .studies.compare import compare_boxplots, compare_figure_data, compare_scatter
from .studies.reproduce.figures import iae_bar_chart, joint_figure, kr_figure
from .studies.sweep.figures import sweep_boxplots, sweep_histograms
from .studies.tuning.figures import tuning_figure

__all__ = [
    "plot_result",
    "plot_results",
    "joint_figure",
    "kr_figure",
    "iae_bar_chart",
    "sweep_boxplots",
    "sweep_histograms",
    "tuning_figure",
    "compare_scatter",
    "compare_boxplots",
    "compare_figure_data",
    "save_figure",
    "controller_colors",
    "is_chattering",
    "joint_unit",
    "check_signals",
    "resolve_joints",
    "PALETTE",
    "FIGURE_FORMATS",
]
