"""Cartesian paths p(t) [m] with exact derivatives, for the task-space references.

A *path* is an object with ``position(t)``, ``velocity(t)`` and
``acceleration(t)``, each taking an array of times [s] of shape (N,) and
returning an array of shape (N, 3) [m, m/s, m/s^2] in the world frame, in
closed form; ``sample(t)`` returns the three at once and ``describe()`` a
JSON-ready dict. Three paths are provided:

* :class:`CirclePath`: a circle at constant speed, from its centre, radius,
  normal and period;
* :class:`LinePath`: a straight rest-to-rest move with quintic timing;
* :class:`WaypointPath`: straight segments between waypoints, each timed by
  the same quintic, at rest at every waypoint.

:func:`make_path` builds one from its name and keyword parameters (the
scenario keys of ``[reference] kind = "cartesian"``; :data:`PATH_KEYS`). A
malformed parameter is refused with an :class:`~fsmc_pin.errors.InputError`
whose attribute ``parameter`` names it.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .trajectories import quintic_timing

__all__ = ["CirclePath", "LinePath", "WaypointPath", "PATH_KEYS", "make_path", "quintic_timing"]


def _refuse(path: str, parameter: str, message: str) -> InputError:
    """An InputError ``"<path> path: <parameter> <message>"`` carrying ``.parameter``."""
    exc = InputError(f"{path} path: {parameter} {message}")
    exc.parameter = parameter
    return exc


def _point(value, path: str, parameter: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _refuse(path, parameter, f"must be 3 finite numbers [m], got {value!r}") from None
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise _refuse(path, parameter, f"must be 3 finite numbers [m], got {value!r}")
    return p.copy()


def _positive(value, path: str, parameter: str, unit: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if not (math.isfinite(x) and x > 0):
        raise _refuse(path, parameter, f"must be > 0 [{unit}], got {value!r}")
    return x


def _finite(value, path: str, parameter: str, unit: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if not math.isfinite(x):
        raise _refuse(path, parameter, f"must be a finite number [{unit}], got {value!r}")
    return x


def _times(t) -> np.ndarray:
    return np.atleast_1d(np.asarray(t, dtype=float))


class _Path:
    """The shared half of a path: :meth:`sample` from the three closed forms."""

    def sample(self, t):
        """Position [m], velocity [m/s] and acceleration [m/s^2] at ``t``, each (N, 3)."""
        return self.position(t), self.velocity(t), self.acceleration(t)


class CirclePath(_Path):
    """A circle run at constant speed, counter-clockwise about its normal.

    p(t) = centre + radius (cos phi u + sin phi w), phi = 2 pi t / period +
    phase, where u is the world x axis projected on the circle's plane (the
    world y axis when the normal is within 25 degrees of x) and w = n x u:
    phase 0 starts on the u side of the centre.

    Parameters
    ----------
    centre : array_like, shape (3,)
        Centre of the circle in the world frame [m].
    radius : float
        Radius [m], > 0.
    normal : array_like, shape (3,)
        Normal of the circle's plane (normalized here) [1]; the motion turns
        about it by the right-hand rule.
    period : float
        Time of one turn [s], > 0.
    phase : float
        Angle of the start point on the circle [rad].
    """

    def __init__(self, centre, radius: float, normal, period: float, phase: float = 0.0):
        self.centre = _point(centre, "circle", "centre")
        self.radius = _positive(radius, "circle", "radius", "m")
        n = _point(normal, "circle", "normal")
        norm = float(np.linalg.norm(n))
        if not norm > 1e-12:
            raise _refuse("circle", "normal", f"must be a non-zero vector, got {n.tolist()}")
        self.normal = n / norm
        self.period = _positive(period, "circle", "period", "s")
        self.phase = _finite(phase, "circle", "phase", "rad")
        axis = np.array([1.0, 0.0, 0.0])
        if abs(self.normal @ axis) > math.cos(math.radians(25.0)):
            axis = np.array([0.0, 1.0, 0.0])
        u = axis - (axis @ self.normal) * self.normal
        self.u = u / np.linalg.norm(u)
        self.w = np.cross(self.normal, self.u)
        self.omega = 2.0 * math.pi / self.period

    def _angle(self, t):
        phi = self.omega * _times(t) + self.phase
        return np.cos(phi)[:, None], np.sin(phi)[:, None]

    def position(self, t):
        """Position [m], shape (N, 3)."""
        c, s = self._angle(t)
        return self.centre + self.radius * (c * self.u + s * self.w)

    def velocity(self, t):
        """Velocity [m/s], shape (N, 3)."""
        c, s = self._angle(t)
        return self.radius * self.omega * (c * self.w - s * self.u)

    def acceleration(self, t):
        """Acceleration [m/s^2], shape (N, 3)."""
        c, s = self._angle(t)
        return -self.radius * self.omega**2 * (c * self.u + s * self.w)

    def describe(self) -> dict:
        """JSON-ready kind and parameters."""
        return {
            "path": "circle",
            "centre": self.centre.tolist(),
            "radius": self.radius,
            "normal": self.normal.tolist(),
            "period": self.period,
            "phase": self.phase,
        }


class LinePath(_Path):
    """A straight rest-to-rest move from ``start`` to ``end`` with quintic timing.

    p(t) = start + (end - start) s(u), u = (t - t_start) / move_time clipped
    to [0, 1], s = :func:`quintic_timing`: velocity and acceleration are zero
    at both ends; the point holds still before and after the move.

    Parameters
    ----------
    start, end : array_like, shape (3,)
        End points in the world frame [m].
    move_time : float
        Duration of the move [s], > 0.
    t_start : float
        When the move starts [s], >= 0.
    """

    def __init__(self, start, end, move_time: float, t_start: float = 0.0):
        self.start = _point(start, "line", "start")
        self.end = _point(end, "line", "end")
        self.move_time = _positive(move_time, "line", "move_time", "s")
        self.t_start = _finite(t_start, "line", "t_start", "s")
        if self.t_start < 0:
            raise _refuse("line", "t_start", f"must be >= 0 [s], got {t_start!r}")

    def _timing(self, t):
        return quintic_timing(t, self.t_start, self.move_time)

    def position(self, t):
        """Position [m], shape (N, 3)."""
        return self.start + np.outer(self._timing(t)[0], self.end - self.start)

    def velocity(self, t):
        """Velocity [m/s], shape (N, 3)."""
        return np.outer(self._timing(t)[1], self.end - self.start)

    def acceleration(self, t):
        """Acceleration [m/s^2], shape (N, 3)."""
        return np.outer(self._timing(t)[2], self.end - self.start)

    def describe(self) -> dict:
        """JSON-ready kind and parameters."""
        return {
            "path": "line",
            "start": self.start.tolist(),
            "end": self.end.tolist(),
            "move_time": self.move_time,
            "t_start": self.t_start,
        }


class WaypointPath(_Path):
    """Straight segments through waypoints, each a rest-to-rest quintic move.

    The point is at ``points[i]`` at ``times[i]``, at rest there, and moves
    to ``points[i + 1]`` by :func:`quintic_timing` over ``[times[i],
    times[i + 1]]``; it holds still at the first point before ``times[0]``
    and at the last after ``times[-1]``.

    Parameters
    ----------
    points : array_like, shape (M, 3)
        The waypoints in the world frame [m], M >= 2.
    times : array_like, shape (M,)
        When each is reached [s]: >= 0 and strictly increasing.
    """

    def __init__(self, points, times):
        try:
            pts = np.asarray(points, dtype=float)
        except (TypeError, ValueError):
            pts = np.empty((0,))
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2 or not np.isfinite(pts).all():
            raise _refuse(
                "waypoints", "points", "must be 2 or more [x, y, z] lists of finite numbers [m]"
            )
        try:
            ts = np.asarray(times, dtype=float)
        except (TypeError, ValueError):
            ts = np.empty((0,))
        if ts.shape != (pts.shape[0],) or not np.isfinite(ts).all():
            raise _refuse(
                "waypoints", "times", f"must be {pts.shape[0]} finite times [s], one per point"
            )
        if ts[0] < 0 or np.any(np.diff(ts) <= 0):
            raise _refuse(
                "waypoints", "times", f"must be >= 0 and strictly increasing, got {ts.tolist()}"
            )
        self.points, self.times = pts.copy(), ts.copy()

    def _segments(self, t):
        """(segment index, progress s, ds, dds) of every time."""
        t = _times(t)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.size - 2)
        t0 = self.times[k]
        s, ds, dds = quintic_timing(t, t0, self.times[k + 1] - t0)  # each time its segment's
        return k, s, ds, dds

    def position(self, t):
        """Position [m], shape (N, 3)."""
        k, s, _, _ = self._segments(t)
        a, b = self.points[k], self.points[k + 1]
        return a + s[:, None] * (b - a)

    def velocity(self, t):
        """Velocity [m/s], shape (N, 3)."""
        k, _, ds, _ = self._segments(t)
        return ds[:, None] * (self.points[k + 1] - self.points[k])

    def acceleration(self, t):
        """Acceleration [m/s^2], shape (N, 3)."""
        k, _, _, dds = self._segments(t)
        return dds[:, None] * (self.points[k + 1] - self.points[k])

    def describe(self) -> dict:
        """JSON-ready kind and parameters."""
        return {"path": "waypoints", "points": self.points.tolist(), "times": self.times.tolist()}


#: Path name -> (its class, its required parameters, its optional parameters).
PATH_KEYS = {
    "circle": (CirclePath, ("centre", "radius", "normal", "period"), ("phase",)),
    "line": (LinePath, ("start", "end", "move_time"), ("t_start",)),
    "waypoints": (WaypointPath, ("points", "times"), ()),
}


def make_path(name: str, **params):
    """The path ``name`` (``"circle"``, ``"line"`` or ``"waypoints"``) from its parameters.

    Raises
    ------
    InputError
        For an unknown name, a missing or unknown parameter or a malformed
        value; its ``parameter`` attribute names the parameter (``"path"``
        for the name).
    """
    if name not in PATH_KEYS:
        exc = InputError(f"path {name!r}: must be one of {', '.join(PATH_KEYS)}")
        exc.parameter = "path"
        raise exc
    cls, required, optional = PATH_KEYS[name]
    known = required + optional
    for key in params:
        if key not in known:
            raise _refuse(name, key, f"is not a parameter of it (its: {', '.join(known)})")
    for key in required:
        if key not in params:
            raise _refuse(name, key, "is missing")
    return cls(**params)
