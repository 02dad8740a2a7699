"""The metrics registry: every metric of a run, defined once, and the only list of their names.

A metric (:class:`Metric`) is a name, a unit, a one-line description and two
ways to compute the same per-joint values:

* ``whole(samples)``: from the whole run's arrays (a :class:`Samples`), what
  :func:`~fsmc_pin.sim.metrics.summary` calls on a saved result;
* ``reducer(nv)``: a fresh streaming reducer (:class:`Reducer`), fed the run
  chunk by chunk (:meth:`Reducer.add`, a :class:`Samples` each) and asked for
  the values at the end (:meth:`Reducer.result`, given a :class:`RunSpan`):
  what :class:`~fsmc_pin.sim.metrics.SummaryAccumulator` runs while a
  simulation records only every N-th sample.

The two must agree to rounding (tests/sim/test_metric_registry.py checks every
registered metric against the trapezoid rule on random data). The streaming
forms of the built-ins are made with the helpers here, which bridge the chunk
boundaries: :func:`trapezoid` (an integral), :func:`running_max`,
:func:`total_variation` and :func:`whole_columns` (a series kept whole, one
joint at a time, for an FFT).

The registry (:data:`METRICS`) holds the built-ins (registered by
:mod:`fsmc_pin.sim.metrics`), the metrics added with :func:`register_metric`,
and those an installed package declares in the entry-point group
``fsmc_pin.metrics`` (``[project.entry-points."fsmc_pin.metrics"] peak_torque =
"pkg.mod:PEAK"``, a :class:`Metric`), loaded on first use. Every summary has
one entry per registered metric, in registry order, then ``cutoff_hz``.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..errors import InputError

__all__ = [
    "Metric",
    "Samples",
    "RunSpan",
    "Reducer",
    "METRICS",
    "METRIC_ENTRY_POINT_GROUP",
    "register_metric",
    "resolve_metric",
    "available_metrics",
    "trapezoid",
    "running_max",
    "total_variation",
    "whole_columns",
]

#: The entry-point group installed packages register metrics in.
METRIC_ENTRY_POINT_GROUP = "fsmc_pin.metrics"
#: Keys of a summary that are not metrics.
_RESERVED = frozenset({"cutoff_hz"})
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
#: The origins a registry entry has.
_ORIGINS = ("built-in", "registered", "entry point")


@dataclass(frozen=True)
class Samples:
    """The samples a metric reads: the whole run, or one chunk of it.

    Attributes
    ----------
    t : ndarray
        Sample times [s], shape (k,).
    e : ndarray
        Tracking error qd - q [rad or m], shape (k, nv).
    tau : ndarray
        Applied torque [N m or N], shape (k, nv).
    q : ndarray or None
        Joint coordinates [rad or m], shape (k, nv); None if not given.
    limits : (ndarray, ndarray) or None
        The plant's (lower, upper) position limits [rad or m] (infinite: none);
        None when the result does not record them.
    cutoff_hz : float
        Cut-off of the high-frequency share [Hz].
    t0 : float
        The run's first sample time [s] (``t[0]`` for the whole run; the same
        for every chunk of a run).
    """

    t: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    q: np.ndarray | None
    limits: tuple | None
    cutoff_hz: float
    t0: float


class RunSpan:
    """What a streaming reducer knows of the whole run at the end (:meth:`Reducer.result`).

    Attributes
    ----------
    t0, tf : float
        First and last sample times [s].
    n : int
        Samples added.
    nv : int
        Joints.
    limits : (ndarray, ndarray) or None
        As in :class:`Samples`.
    cutoff_hz : float
        Cut-off of the high-frequency share [Hz].
    """

    def __init__(self, t0, tf, n, nv, limits, cutoff_hz, columns=None):
        self.t0, self.tf, self.n, self.nv = t0, tf, n, nv
        self.limits, self.cutoff_hz = limits, cutoff_hz
        self._columns = columns or {}

    @property
    def duration(self) -> float:
        """tf - t0 [s]."""
        return self.tf - self.t0

    @property
    def dt(self) -> float:
        """The sample time [s] (the simulator's grid is uniform)."""
        return self.duration / (self.n - 1)

    def column(self, series: str, j: int) -> np.ndarray:
        """Every sample of joint ``j`` of ``series`` (one a reducer ``keeps``), read back whole."""
        fh = self._columns[series][j]
        fh.seek(0)
        return np.fromfile(fh, dtype=np.float64)


class Reducer(Protocol):
    """A metric's streaming form: one instance per run, built by ``Metric.reducer(nv)``.

    ``keeps`` (optional, a tuple of ``"e"``, ``"tau"``, ``"q"``) names the series
    whose every sample the accumulator keeps for :meth:`RunSpan.column`.
    """

    def add(self, chunk: Samples) -> None:
        """The next chunk of the run (chunks come in order and do not overlap)."""

    def result(self, run: RunSpan) -> Any:
        """The per-joint values (an array of nv, or None) once every chunk is added."""


@dataclass(frozen=True)
class Metric:
    """A registered metric.

    Attributes
    ----------
    name : str
        Its key in every summary (a Python identifier).
    unit : str
        SI unit of its values; ``"A or B"`` reads A on a revolute joint, B on a
        prismatic one; ``"1"`` for a ratio.
    description : str
        One line: what it measures.
    whole : callable
        ``whole(samples: Samples)`` -> per-joint values (array of nv) or None.
    reducer : callable
        ``reducer(nv)`` -> a fresh :class:`Reducer` giving the same values.
    origin : str
        ``"built-in"``, ``"registered"`` or ``"entry point"``.
    """

    name: str
    unit: str
    description: str
    whole: Callable = field(compare=False)
    reducer: Callable = field(compare=False)
    origin: str = "registered"

    def describe(self) -> dict:
        """JSON-ready: name, unit, description, origin."""
        return {
            "name": self.name,
            "unit": self.unit,
            "description": self.description,
            "origin": self.origin,
        }


#: Name -> :class:`Metric`: the built-ins in summary order, then any added.
METRICS: dict[str, Metric] = {}
_ENTRY_POINTS_LOADED = False


def _refuse(metric, what: str, why: str):
    return InputError(f"{what}: {metric!r} {why}")


def _checked(metric: Metric, what: str) -> Metric:
    """``metric``, refused in one line (InputError) if a field is unusable."""
    name = metric.name
    if not isinstance(name, str) or not _NAME.match(name):
        raise _refuse(name, what, "is not a usable metric name (a Python identifier)")
    if name in _RESERVED:
        raise InputError(f"{what}: '{name}' is a summary key of its own, not a metric name")
    for key in ("unit", "description"):
        text = getattr(metric, key)
        if not isinstance(text, str) or not text.strip() or "\n" in text:
            raise InputError(f"{what} '{name}': {key} must be a non-empty line of text")
    for key in ("whole", "reducer"):
        if not callable(getattr(metric, key)):
            raise InputError(f"{what} '{name}': {key} must be callable")
    if metric.origin not in _ORIGINS:
        raise InputError(f"{what} '{name}': origin {metric.origin!r} is not one of {_ORIGINS}")
    return metric


def _add(metric: Metric, what: str, replace: bool = False) -> Metric:
    metric = _checked(metric, what)
    old = METRICS.get(metric.name)
    if old is not None and (old.origin == "built-in" or not replace):
        hint = "" if old.origin == "built-in" else " (give replace=True to redefine it)"
        raise InputError(f"{what}: '{metric.name}' is already a {old.origin} metric{hint}")
    METRICS[metric.name] = metric
    return metric


def register_metric(
    name: str,
    *,
    unit: str,
    description: str,
    whole: Callable,
    reducer: Callable,
    replace: bool = False,
) -> Metric:
    """Add a metric to every summary (:func:`~fsmc_pin.sim.metrics.summary`, the accumulator).

    Parameters
    ----------
    name : str
        Its summary key: a Python identifier, not yet a metric (nor ``cutoff_hz``).
    unit : str
        SI unit of its values (``"N m or N"``: revolute or prismatic joint).
    description : str
        One line: what it measures.
    whole : callable
        ``whole(samples)`` -> per-joint values from the whole run (:class:`Samples`).
    reducer : callable
        ``reducer(nv)`` -> a fresh streaming :class:`Reducer` that gives the same
        values chunk by chunk (the helpers :func:`trapezoid`, :func:`running_max`,
        :func:`total_variation`, :func:`whole_columns` make one).
    replace : bool
        Redefine a metric registered before (never a built-in one).

    Returns
    -------
    Metric

    Raises
    ------
    InputError
        In one line, for a bad or taken name or an unusable field.
    """
    metric = Metric(name, unit, description, whole, reducer, "registered")
    return _add(metric, "register_metric", replace)


def builtin_metric(metric: Metric) -> Metric:
    """Register a built-in metric (for :mod:`fsmc_pin.sim.metrics`)."""
    return _add(dataclasses.replace(metric, origin="built-in"), "built-in metric")


def _load_entry_points() -> None:
    """Add the metrics of the entry-point group (once per process)."""
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    for ep in sorted(
        importlib.metadata.entry_points(group=METRIC_ENTRY_POINT_GROUP), key=lambda e: e.name
    ):
        if ep.name in METRICS:
            continue
        what = f"metric entry point '{ep.name}' ({ep.value})"
        try:
            metric = ep.load()
        except Exception as exc:
            raise InputError(f"{what} cannot be loaded: {type(exc).__name__}: {exc}") from None
        if not isinstance(metric, Metric) or metric.name != ep.name:
            raise InputError(f"{what} is not a Metric named '{ep.name}'")
        _add(dataclasses.replace(metric, origin="entry point"), what)


def available_metrics(origin: str | None = None) -> list[Metric]:
    """Every metric a summary has, in its order: built-ins, registered, entry points.

    ``origin`` (``"built-in"``, ``"registered"``, ``"entry point"``) keeps those only.
    """
    _load_entry_points()
    return [m for m in METRICS.values() if origin is None or m.origin == origin]


def resolve_metric(name) -> Metric:
    """The :class:`Metric` named ``name``.

    Raises
    ------
    InputError
        If there is none (the message lists the known ones).
    """
    _load_entry_points()
    if isinstance(name, str) and name in METRICS:
        return METRICS[name]
    raise InputError(f"unknown metric {name!r}: known are {', '.join(METRICS)}")


# -- streaming helpers ----------------------------------------------------------


class _Trapezoid:
    def __init__(self, nv, integrand, finish):
        self.integrand, self.finish = integrand, finish
        self.total = np.zeros(nv)
        self.last = None  # (t, integrand) of the previous chunk's last sample

    def add(self, chunk: Samples) -> None:
        t, y = chunk.t, self.integrand(chunk)
        if self.last is not None:
            t = np.concatenate([[self.last[0]], t])
            y = np.vstack([self.last[1], y])
        self.last = (t[-1], y[-1].copy())
        if t.size >= 2:
            dt = np.diff(t)[:, None]
            self.total += np.sum(0.5 * (y[1:] + y[:-1]) * dt, axis=0)

    def result(self, run: RunSpan):
        return self.total if self.finish is None else self.finish(self.total, run)


def trapezoid(integrand: Callable, finish: Callable | None = None) -> Callable:
    """A reducer factory: the trapezoid integral of ``integrand(chunk)`` over the run.

    ``integrand(chunk)`` gives (k, nv) values at the chunk's samples; the sum
    bridges the chunk boundaries. ``finish(total, run)``, if given, turns the
    integral into the metric (e.g. RMS: ``sqrt(total / run.duration)``).
    """
    return lambda nv: _Trapezoid(nv, integrand, finish)


class _RunningMax:
    def __init__(self, nv, values, finish, initial):
        self.values, self.finish = values, finish
        self.best = np.full(nv, float(initial))

    def add(self, chunk: Samples) -> None:
        y = self.values(chunk)
        if y is not None:
            self.best = np.maximum(self.best, np.max(y, axis=0))

    def result(self, run: RunSpan):
        return self.best if self.finish is None else self.finish(self.best, run)


def running_max(values: Callable, finish: Callable | None = None, initial=-np.inf) -> Callable:
    """A reducer factory: the largest of ``values(chunk)`` over the run, per joint.

    ``values(chunk)`` gives (k, nv) values (None skips the chunk); the
    maximum starts at ``initial``.
    ``finish(best, run)``, if given, makes the metric of it.
    """
    return lambda nv: _RunningMax(nv, values, finish, initial)


class _TotalVariation:
    def __init__(self, nv, values, finish):
        self.values, self.finish = values, finish
        self.total = np.zeros(nv)
        self.last = None

    def add(self, chunk: Samples) -> None:
        y = self.values(chunk)
        if self.last is not None:
            y = np.vstack([self.last, y])
        self.last = y[-1].copy()
        if y.shape[0] >= 2:
            self.total += np.sum(np.abs(np.diff(y, axis=0)), axis=0)

    def result(self, run: RunSpan):
        return self.total if self.finish is None else self.finish(self.total, run)


def total_variation(values: Callable, finish: Callable | None = None) -> Callable:
    """A reducer factory: sum_k |y_k+1 - y_k| of ``y = values(chunk)`` over the run.

    The differences bridge the chunk boundaries; ``finish(total, run)``, if
    given, makes the metric of the sum (e.g. per second: ``total / run.duration``).
    """
    return lambda nv: _TotalVariation(nv, values, finish)


class _WholeColumns:
    def __init__(self, nv, series, per_column):
        self.keeps = (series,)
        self.series, self.per_column = series, per_column

    def add(self, chunk: Samples) -> None:
        pass  # the accumulator keeps the series (``keeps``)

    def result(self, run: RunSpan):
        return np.array([self.per_column(run.column(self.series, j), run) for j in range(run.nv)])


def whole_columns(series: str, per_column: Callable) -> Callable:
    """A reducer factory: ``per_column(column, run)`` of every sample of each joint of ``series``.

    For a metric that needs the whole signal (an FFT): the accumulator keeps
    ``series`` (``"e"``, ``"tau"`` or ``"q"``) in temporary files, one per
    joint, shared by every metric that keeps it, and reads back one joint at
    a time, so memory holds one column.
    """
    if series not in ("e", "tau", "q"):
        raise InputError(f"whole_columns: series {series!r} must be 'e', 'tau' or 'q'")
    return lambda nv: _WholeColumns(nv, series, per_column)


class ColumnStore:
    """Every sample of the series some reducers keep, one unnamed temporary file per joint."""

    def __init__(self, series, nv: int):
        self.files = {name: [tempfile.TemporaryFile() for _ in range(nv)] for name in series}

    def add(self, chunk: Samples) -> None:
        for name, files in self.files.items():
            arr = getattr(chunk, name)
            if arr is None:
                raise InputError(f"metrics: the run's '{name}' is needed whole but was not given")
            for i, fh in enumerate(files):
                np.ascontiguousarray(arr[:, i], dtype=np.float64).tofile(fh)

    def close(self) -> None:
        for files in self.files.values():
            for fh in files:
                fh.close()
        self.files = {}
