"""Figures of simulation results: :func:`plot_result`, :func:`plot_results`, :func:`save_figure`.

Every function returns a :class:`matplotlib.figure.Figure` and never saves
or shows it: that is the caller's choice (:func:`save_figure`, or
``fig.savefig``; a Jupyter notebook displays a returned figure; to show it in
a window, pass ``fig=plt.figure()`` and call ``plt.show()``). The figures
are plain ``Figure`` objects, not registered with pyplot, so no backend is
selected and nothing has to be closed. matplotlib is imported only inside
these functions: ``import fsmc_pin`` never imports it.

Units follow the joint types a :class:`~fsmc_pin.sim.result.Result` records
(``metadata["joint_types"]``): rad and N m for a revolute joint, m and N for
a prismatic one (:func:`joint_unit`, :func:`signal_unit`). A signal's unit is
the one its result records (:attr:`~fsmc_pin.sim.result.Result.signal_units`,
which the controller declares), else the built-in signals' table, else
"unit not declared" (:func:`result_signal_unit`); a unit ``A or B`` reads A
on a revolute joint and B on a prismatic one.

A trace that chatters (:func:`is_chattering`: its variation is mostly
sample-to-sample switching) is drawn thin, translucent and behind the
smooth ones, so that a sliding-mode controller's torque band does not hide
the others; the legend sits outside the axes (above them, or below under a title).
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import write_atomic
from ..limits import MAX_DPI, quote

__all__ = [
    "DECADES",
    "spans_decades",
    "PALETTE",
    "controller_colors",
    "is_prismatic",
    "joint_unit",
    "signal_unit",
    "result_signal_unit",
    "is_chattering",
    "draw_overlay",
    "envelope",
    "legend_handles",
    "new_figure",
    "resolve_joints",
    "check_signals",
    "plot_result",
    "plot_results",
    "save_figure",
    "FIGURE_FORMATS",
]

#: Colours of the controllers, in the order they are drawn: matplotlib's tab10,
#: the viewer's colours too (the reproduction draws FSMC first, blue, then SMC, orange).
PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
    # six more, so that the twelve built-in controllers get twelve colours
    "#7b4173",
    "#637939",
    "#ad494a",
    "#e6ab02",
    "#393b79",
    "#a6761d",
)

#: File formats :func:`save_figure` writes (by the file's suffix).
FIGURE_FORMATS = ("png", "svg", "pdf")

#: quantity -> (unit for a revolute joint, unit for a prismatic joint).
_UNITS = {
    "position": ("rad", "m"),
    "velocity": ("rad/s", "m/s"),
    "acceleration": ("rad/s^2", "m/s^2"),
    "torque": ("N m", "N"),
    "torque_rate": ("N m/s", "N/s"),
    "iae": ("rad s", "m s"),
    "ise": ("rad^2 s", "m^2 s"),
    "itae": ("rad s^2", "m s^2"),
    "rms": ("rad", "m"),
    "max_abs_error": ("rad", "m"),
    "limit_excursion": ("rad", "m"),
    "effort": ("N^2 m^2 s", "N^2 s"),
    "chattering_index": ("N m/s", "N/s"),
    "hf_power_share": ("1", "1"),
    "dimensionless": ("1", "1"),
}

#: The built-in controllers' signals -> quantity (their units follow the joint).
_SIGNALS = {
    "s": "velocity",
    "ds": "acceleration",
    "e": "position",
    "de": "velocity",
    "a": "acceleration",
    "u_eq": "torque",
    "u_f": "torque",
    "u_r": "torque",
    "kr": "torque",
    "g": "torque",
    "kf": "dimensionless",
}

_LAYOUTS = ("overlay", "panels")


def controller_colors(labels) -> dict:
    """label -> colour of :data:`PALETTE`, in the order of ``labels`` (repeats after 16)."""
    unique = list(dict.fromkeys(labels))
    return {label: PALETTE[i % len(PALETTE)] for i, label in enumerate(unique)}


def is_prismatic(joint_type) -> bool:
    """True for a prismatic joint type (``'prismatic'``), False otherwise."""
    return bool(joint_type) and "prismatic" in str(joint_type).lower()


def joint_unit(quantity: str, joint_type) -> str:
    """Unit of ``quantity`` (a key of the table above, e.g. ``"torque"``, ``"iae"``) on a joint.

    ``joint_type`` None (unknown) gives both, e.g. ``"N m or N"``; an unknown
    quantity gives ``""``.
    """
    pair = _UNITS.get(quantity)
    if pair is None:
        return ""
    if joint_type is None:
        return pair[0] if pair[0] == pair[1] else f"{pair[0]} or {pair[1]}"
    return pair[1] if is_prismatic(joint_type) else pair[0]


def signal_unit(name: str, joint_type) -> str | None:
    """Unit of a built-in controller's signal ``name`` on a joint; None if not known."""
    quantity = _SIGNALS.get(name)
    return None if quantity is None else joint_unit(quantity, joint_type)


def _on_joint(unit: str, joint_type) -> str:
    """``"A or B"`` (revolute or prismatic) as the unit on a joint of ``joint_type``."""
    first, sep, second = unit.partition(" or ")
    if not sep or " or " in second or joint_type is None:
        return unit
    return second if is_prismatic(joint_type) else first


def result_signal_unit(result, name: str, joint_type) -> str | None:
    """Unit of signal ``name`` of ``result`` on a joint of ``joint_type``; None if not known.

    The unit the result records (:attr:`~fsmc_pin.sim.result.Result.signal_units`:
    the controller's declaration), else :func:`signal_unit` (the built-in
    signals' table); ``"rad/s or m/s"`` gives rad/s on a revolute joint, m/s
    on a prismatic one.
    """
    units = getattr(result, "signal_units", None) or {}
    unit = units.get(name)
    if isinstance(unit, str) and unit:
        return _on_joint(unit, joint_type)
    return signal_unit(name, joint_type)


def is_chattering(y, share: float = 0.25, size: float = 0.02) -> bool:
    """True if the trace ``y`` chatters: more than ``share`` of its increments reverse the
    previous one, and those reversals are large (median over ``size`` of its 1-99 % range).

    A smooth trace reverses only at its extrema; an isolated spike (a start
    transient) is two reversals, not chattering; tiny noise on a smooth trace
    is not large enough.
    """
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if y.size < 8:
        return False
    d = np.diff(y)
    flips = d[1:] * d[:-1] < 0
    if flips.mean() <= share:
        return False
    span = float(np.subtract(*np.percentile(y, [99, 1])))
    return span > 0 and float(np.median(np.abs(d[1:][flips]))) > size * span


#: Samples above which a chattering trace is drawn as its per-bin envelope.
ENVELOPE_POINTS = 4000


def envelope(t, y, points: int = ENVELOPE_POINTS):
    """``(t, y)`` reduced to at most ``points`` samples that draw the same band.

    Each bin of consecutive samples is replaced by its minimum and maximum,
    in time order: a trace that switches at every sample (a chattering
    torque, 20 000 samples in a 20 s run) draws as the same band at any
    figure resolution, an order of magnitude faster. Shorter traces are
    returned as they are.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = y.size
    if n <= points:
        return t, y
    k = math.ceil(2 * n / points)
    m = n // k * k
    yy = y[:m].reshape(-1, k)
    lo, hi = yy.argmin(axis=1), yy.argmax(axis=1)
    rows = np.arange(yy.shape[0])
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    idx = np.stack([rows * k + first, rows * k + second], axis=1).ravel()
    idx = np.concatenate([idx, np.arange(m, n)])  # the tail, whole
    return t[idx], y[idx]


def draw_overlay(ax, traces, *, step: bool = False) -> list[bool]:
    """Draw ``(t, y, color, label)`` traces on ``ax``, chattering ones thin, translucent, behind.

    Returns whether each trace was found chattering (:func:`is_chattering`).
    """
    flags = []
    for t, y, color, label in traces:
        rough = is_chattering(y)
        flags.append(rough)
        style = dict(lw=0.5, alpha=0.4, zorder=1) if rough else dict(lw=1.2, alpha=1.0, zorder=3)
        if rough:
            t, y = envelope(t, y)
        if step:
            ax.step(t, y, where="post", color=color, label=label, **style)
        else:
            ax.plot(t, y, color=color, label=label, **style)
    return flags


def legend_handles(entries):
    """Legend proxies (full colour, whatever the drawn alpha) of ``(label, color, style)``."""
    from matplotlib.lines import Line2D

    return [Line2D([], [], color=c, ls=ls, lw=1.6, label=label) for label, c, ls in entries]


def new_figure(figsize, fig=None):
    """A new constrained-layout :class:`~matplotlib.figure.Figure`, or ``fig`` set up to be one."""
    if fig is None:
        from matplotlib.figure import Figure

        return Figure(figsize=figsize, layout="constrained")
    fig.set_layout_engine("constrained")
    return fig


#: A metric is drawn on a log scale when its largest positive value exceeds
#: its smallest by more than this factor.
DECADES = 100.0


def spans_decades(values, factor: float = DECADES) -> bool:
    """True if the finite ``values`` are all > 0 and max/min exceeds ``factor``."""
    arr = np.asarray([v for v in np.ravel(values) if v is not None], dtype=float)
    arr = arr[np.isfinite(arr)]
    return arr.size > 1 and bool(np.all(arr > 0)) and arr.max() > factor * arr.min()


def _joint_types(result) -> list:
    types = result.metadata.get("joint_types") or []
    n = result.q.shape[1]
    return list(types) if len(types) == n else [None] * n


def resolve_joints(result, joints, name: str = "result") -> list[int]:
    """``joints`` (None: all; else indices from 0 or joint names) as indices into ``result``.

    Raises
    ------
    InputError
        ``<name>: no joint <j> (...)`` naming the joints it has.
    """
    names = result.joint_names
    if joints is None:
        return list(range(len(names)))
    if isinstance(joints, (str, int, np.integer)):
        joints = [joints]
    out = []
    for j in joints:
        if isinstance(j, (int, np.integer)) and not isinstance(j, bool) and 0 <= j < len(names):
            out.append(int(j))
        elif isinstance(j, str) and j in names:
            out.append(names.index(j))
        else:
            raise InputError(
                f"{name}: no joint {j!r} (it has indices 0..{len(names) - 1}: {', '.join(names)})"
            )
    return list(dict.fromkeys(out))


def check_signals(result, signals, name: str = "result") -> list[str]:
    """``signals`` as a list of names ``result`` recorded, one value per joint each.

    Raises
    ------
    InputError
        ``<name>: no signal '<s>' (...)`` naming the signals it has.
    """
    if isinstance(signals, str):
        signals = [signals]
    signals = list(dict.fromkeys(signals or ()))
    ctrl = (result.metadata.get("controller") or {}).get("name", "?")
    have = ", ".join(result.signals) or "none"
    for s in signals:
        if s not in result.signals:
            raise InputError(f"{name}: no signal {s!r} (its controller {ctrl!r} records: {have})")
        arr = result.signals[s]
        if arr.ndim != 2 or arr.shape[1] != result.q.shape[1]:
            raise InputError(
                f"{name}: signal {s!r} has shape {arr.shape}, not one column per joint"
            )
    return signals


def _default_labels(results) -> list[str]:
    out = []
    for i, r in enumerate(results):
        base = str((r.metadata.get("controller") or {}).get("name") or f"result {i + 1}")
        label, k = base, 2
        while label in out:
            label, k = f"{base} ({k})", k + 1
        out.append(label)
    return out


def _series(result, quantity: str, j: int) -> np.ndarray:
    if quantity == "position":
        return result.q[:, j]
    if quantity == "error":
        return result.error[:, j]
    if quantity == "torque":
        return result.tau[:, j]
    return result.signals[quantity][:, j]


def _ylabel(quantity: str, joint_type, results=()) -> str:
    """The y label; a signal's unit from ``results`` (those drawn on the axis), each one's own."""
    if quantity == "position":
        return f"position q [{joint_unit('position', joint_type)}]"
    if quantity == "error":
        return f"error qd - q [{joint_unit('position', joint_type)}]"
    if quantity == "torque":
        word = "force" if is_prismatic(joint_type) else "torque"
        return f"{word} [{joint_unit('torque', joint_type)}]"
    units = [result_signal_unit(r, quantity, joint_type) for r in results]
    if not units:
        units = [signal_unit(quantity, joint_type)]
    shown = list(dict.fromkeys(u if u is not None else "unit not declared" for u in units))
    return f"{quantity} [{', '.join(shown)}]"


def _rows(quantities, labels, layout: str) -> list[tuple[str, list[int]]]:
    """(quantity, indices of the results drawn there) per row of the figure."""
    if layout == "overlay":
        return [(q, list(range(len(labels)))) for q in quantities]
    rows = [(q, list(range(len(labels)))) for q in quantities if q in ("position", "error")]
    for q in quantities:
        if q not in ("position", "error"):
            rows += [(q, [i]) for i in range(len(labels))]
    return rows


def _check_inputs(results, labels, joints, signals, layout):
    if isinstance(results, Mapping):
        labels = list(results) if labels is None else labels
        results = list(results.values())
    results = list(results)
    if not results:
        raise InputError("no result to plot")
    labels = _default_labels(results) if labels is None else [str(x) for x in labels]
    if len(labels) != len(results):
        raise InputError(f"{len(labels)} labels for {len(results)} results")
    if layout not in _LAYOUTS:
        raise InputError(f"layout {layout!r}: use one of {', '.join(_LAYOUTS)}")
    idx = resolve_joints(results[0], joints, f"result {labels[0]!r}")
    names = [results[0].joint_names[j] for j in idx]
    for label, r in zip(labels, results):
        missing = [n for n in names if n not in r.joint_names]
        if missing:
            raise InputError(f"result {label!r}: no joint {missing[0]!r} (the first result's)")
        signals = check_signals(r, signals, f"result {label!r}")
    return results, labels, names, signals


def plot_results(
    results,
    labels=None,
    joints=None,
    signals=(),
    *,
    layout: str = "overlay",
    colors: Mapping | None = None,
    title: str | None = None,
    figsize=None,
    fig=None,
):
    """Several results (e.g. one per controller) in one figure, one column per joint.

    Parameters
    ----------
    results : sequence of Result, or dict label -> Result
        Drawn in this order (which also assigns the colours, :data:`PALETTE`).
    labels : sequence of str, optional
        Legend text per result; default the dict's keys, else the controller names.
    joints : int, str or sequence, optional
        Joint indices (from 0) or names; default every joint.
    signals : sequence of str
        Controller signals drawn below the torque, one row each (``"s"``, ``"kr"``).
    layout : {"overlay", "panels"}
        ``"overlay"``: every result on the same axes (chattering traces thin and
        behind); ``"panels"``: position and error overlaid, torque and signals
        one row per result (own y scale).
    colors : dict, optional
        label -> colour.
    title : str, optional
        Figure title.
    figsize : (float, float), optional
        Size [inch]; default from the number of rows and columns.
    fig : Figure, optional
        Draw into this figure (e.g. ``plt.figure()`` to show it with pyplot).

    Returns
    -------
    matplotlib.figure.Figure
        Rows position, error, torque (N m, or N for a prismatic joint), then the
        signals; every axis has its x label (time [s]) and y label with units.

    Raises
    ------
    InputError
        Naming the result and the joint or signal it does not have, or a bad layout.
    """
    results, labels, names, signals = _check_inputs(results, labels, joints, signals, layout)
    colors = dict(controller_colors(labels), **(colors or {}))
    rows = _rows(["position", "error", "torque", *signals], labels, layout)
    ncol = len(names)
    fig = new_figure(figsize or (max(6.0, 4.0 * ncol), 2.0 * len(rows) + 1.2), fig)
    axes = fig.subplots(len(rows), ncol, sharex=True, squeeze=False)
    first = results[0]
    rough = set()
    for c, jname in enumerate(names):
        jtype = _joint_types(first)[first.joint_names.index(jname)]
        for r_i, (quantity, members) in enumerate(rows):
            ax = axes[r_i, c]
            traces = []
            for i in members:
                res = results[i]
                j = res.joint_names.index(jname)
                traces.append((res.t, _series(res, quantity, j), colors[labels[i]], labels[i]))
            flags = draw_overlay(ax, traces)
            rough.update(labels[i] for i, f in zip(members, flags) if f)
            if quantity == "position":
                j0 = first.joint_names.index(jname)
                ax.plot(first.t, first.qd[:, j0], "k--", lw=1.0, zorder=4)
            if quantity == "error":
                ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
            if len(members) == 1 and len(labels) > 1:
                ax.set_title(labels[members[0]], loc="left", fontsize=8)
            ax.set_ylabel(_ylabel(quantity, jtype, [results[i] for i in members]), fontsize=8)
            ax.set_xlabel("time [s]", fontsize=8)
            ax.tick_params(labelbottom=True, labelsize=7)
            ax.grid(True, lw=0.4, alpha=0.5)
        kind = f" ({jtype})" if jtype else ""
        axes[0, c].set_title(f"{jname}{kind}", fontsize=10)
    entries = [("reference qd", "k", "--")]
    entries += [
        (lab + (" (chattering: drawn thin)" if lab in rough else ""), colors[lab], "-")
        for lab in labels
    ]
    fig.legend(
        handles=legend_handles(entries),
        # Above the axes, or below them under a title (the two would overlap).
        loc="outside lower center" if title else "outside upper center",
        ncol=min(len(entries), 4),
        fontsize=8,
        frameon=False,
    )
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def plot_result(result, joints=None, signals=(), **kwargs):
    """One result: position vs reference, error, torque and ``signals`` per joint.

    The same as ``plot_results([result], ...)`` (see :func:`plot_results` for
    the parameters); also :meth:`Result.plot <fsmc_pin.sim.result.Result.plot>`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    labels = kwargs.pop("labels", None)
    if isinstance(labels, str):
        labels = [labels]
    return plot_results([result], labels, joints, signals, **kwargs)


def save_figure(fig, path, dpi: int = 200, *, svg: bool = False) -> list[Path]:
    """Write ``fig`` to ``path`` atomically (format from the suffix: .png, .svg, .pdf).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : path
        The file; missing folders are created.
    dpi : int
        Resolution of raster output [dots per inch].
    svg : bool
        Also write the SVG beside it (same name, suffix ``.svg``).

    Returns
    -------
    list of Path
        The files written, ``path`` first.

    Raises
    ------
    InputError
        An unknown suffix, a dpi that is not a positive number, or a file that
        cannot be written (one line naming it; nothing partial is left).
    """
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in FIGURE_FORMATS:
        raise InputError(
            f"{path}: unknown figure format {path.suffix or '(no suffix)'!r} "
            f"(use {', '.join('.' + f for f in FIGURE_FORMATS)})"
        )
    if isinstance(dpi, bool) or not isinstance(dpi, (int, float)) or not 0 < dpi <= MAX_DPI:
        raise InputError(f"dpi {quote(dpi)}: must be a number in (0, {MAX_DPI}] (limits.MAX_DPI)")
    targets = [(path, fmt)]
    if svg and fmt != "svg":
        targets.append((path.with_suffix(".svg"), "svg"))
    # Every file is rendered before the first is written: a drawing that fails
    # leaves no file of the pair behind.
    rendered = []
    for target, kind in targets:
        buf = io.BytesIO()
        fig.savefig(buf, format=kind, dpi=dpi, metadata=_metadata(kind))
        rendered.append((target, buf.getvalue()))
    return [write_atomic(target, data) for target, data in rendered]


def _metadata(kind: str) -> dict:
    # No creation date in the files: the same figure gives the same bytes.
    if kind == "svg":
        return {"Date": None}
    if kind == "pdf":
        return {"CreationDate": None}
    return {}
