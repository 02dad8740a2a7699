"""Reference trajectories qd(t) with exact derivatives qd'(t), qd''(t).

A *reference* is any object with a method ``sample(t)`` that takes an array
of times [s] of shape (N,) and returns ``(qd, vd, ad)``, three arrays of
shape (N, n) [rad or m, per s, per s^2], plus an attribute ``n`` and a method
``describe()`` returning a JSON-ready dict. Three kinds are provided:

* :class:`MultiSine`: ``qd_i = offset_i + sum_k a_k sin(w_k t + phi_k)``,
  the form of the paper's references; :func:`paper_two_link_reference`
  (eq. 39-40) and :func:`paper_scara_reference` (eq. 48-50);
* :class:`Quintic`: a smooth point-to-point move with zero velocity and
  acceleration at both ends;
* :class:`FunctionReference`: wraps any callable ``t -> (qd, qd', qd'')``.

:func:`as_reference` turns a callable into a reference, and
:func:`check_limits` rejects, before a simulation starts, a reference that
leaves the robot's position or velocity limits.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import InputError

__all__ = [
    "MultiSine",
    "Quintic",
    "quintic_timing",
    "FunctionReference",
    "as_reference",
    "paper_two_link_reference",
    "paper_scara_reference",
    "check_limits",
]


class MultiSine:
    """qd_i(t) = offset_i + sum over terms of joint i of a sin(w t + phi).

    Parameters
    ----------
    offset : array_like, shape (n,)
        Constant part of each joint's reference [rad or m].
    terms : sequence of (joint, amplitude, omega, phase)
        One sinusoid each: joint index, amplitude [rad or m], angular
        frequency [rad/s], phase [rad]. ``cos(w t)`` is phase pi/2.
    name : str
        Label kept in the metadata.
    """

    def __init__(self, offset, terms: Sequence[Sequence[float]] = (), *, name: str = "multisine"):
        self.offset = np.atleast_1d(np.asarray(offset, dtype=float)).copy()
        if self.offset.ndim != 1 or not np.all(np.isfinite(self.offset)):
            raise InputError(f"reference offset: {offset!r} is not a finite vector")
        self.n = self.offset.size
        rows = []
        for k, term in enumerate(terms):
            if len(term) != 4:
                raise InputError(
                    f"reference term {k}: expected (joint, amplitude, omega, phase), got {term!r}"
                )
            j, a, w, p = term
            if int(j) != j or not 0 <= int(j) < self.n:
                raise InputError(f"reference term {k}: joint index {j!r} not in 0..{self.n - 1}")
            if not all(math.isfinite(float(x)) for x in (a, w, p)):
                raise InputError(f"reference term {k}: {term!r} is not finite")
            rows.append((int(j), float(a), float(w), float(p)))
        self.terms = rows
        self.name = name
        self._j = np.array([r[0] for r in rows], dtype=int)
        self._a = np.array([r[1] for r in rows])
        self._w = np.array([r[2] for r in rows])
        self._p = np.array([r[3] for r in rows])

    def sample(self, t):
        """The reference and its exact derivatives at the times ``t``.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times [s].

        Returns
        -------
        qd, vd, ad : ndarray, shape (N, n)
            Position [rad or m], velocity [rad/s or m/s] and acceleration
            [rad/s^2 or m/s^2].
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        qd = np.tile(self.offset, (t.size, 1))
        vd = np.zeros_like(qd)
        ad = np.zeros_like(qd)
        for j, a, w, p in self.terms:
            phase = w * t + p
            s, c = np.sin(phase), np.cos(phase)
            qd[:, j] += a * s
            vd[:, j] += a * w * c
            ad[:, j] -= a * w * w * s
        return qd, vd, ad

    def __call__(self, t: float):
        """``(qd, qd', qd'')`` at one time ``t`` [s], each of shape (n,)."""
        qd, vd, ad = self.sample(np.array([t]))
        return qd[0], vd[0], ad[0]

    def describe(self) -> dict:
        """JSON-ready kind and parameters, recorded in a result's metadata."""
        return {
            "kind": "multisine",
            "name": self.name,
            "offset": self.offset.tolist(),
            "terms": [list(r) for r in self.terms],
        }


_HALF_PI = math.pi / 2


def paper_two_link_reference() -> MultiSine:
    """Eq. (39)-(40): qd1 = 0.3 + 0.1 sin t, qd2 = 0.4 + 0.1 cos t [rad]."""
    return MultiSine([0.3, 0.4], [(0, 0.1, 1.0, 0.0), (1, 0.1, 1.0, _HALF_PI)], name="eq39-40")


def paper_scara_reference() -> MultiSine:
    """Eq. (48)-(50), the SCARA's multi-sine reference [rad, rad, m].

    qd1 = 0.3 + 0.1 sin t + 0.3 sin 1.7t + 0.2 sin 2.9t,
    qd2 = 0.4 + 0.1 cos t + 0.3 sin 2.9t + 0.2 sin 3.7t,
    qd3 = 0.1 + 0.1 sin t + 0.2 sin 1.8t + 0.3 sin 3.7t.
    """
    terms = [
        (0, 0.1, 1.0, 0.0),
        (0, 0.3, 1.7, 0.0),
        (0, 0.2, 2.9, 0.0),
        (1, 0.1, 1.0, _HALF_PI),
        (1, 0.3, 2.9, 0.0),
        (1, 0.2, 3.7, 0.0),
        (2, 0.1, 1.0, 0.0),
        (2, 0.2, 1.8, 0.0),
        (2, 0.3, 3.7, 0.0),
    ]
    return MultiSine([0.3, 0.4, 0.1], terms, name="eq48-50")


def quintic_timing(t, t_start: float, move_time: float):
    """The rest-to-rest quintic s(u) = 10 u^3 - 15 u^4 + 6 u^5 and its time derivatives.

    Parameters
    ----------
    t : array_like, shape (N,)
        Times [s].
    t_start, move_time : float or ndarray, shape (N,)
        When the move starts and how long it takes [s] (per time: a segment's).

    Returns
    -------
    s, ds, dds : ndarray, shape (N,)
        Progress from 0 to 1 (held at 0 before the move and at 1 after) [1],
        its rate [1/s] and its second derivative [1/s^2].
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    T = move_time
    u = np.clip((t - t_start) / T, 0.0, 1.0)
    inside = ((t > t_start) & (t < t_start + T)).astype(float)
    s = u**3 * (10 - 15 * u + 6 * u * u)
    ds = 30 * u * u * (1 - u) ** 2 / T * inside
    dds = 60 * u * (1 - u) * (1 - 2 * u) / T**2 * inside
    return s, ds, dds


class Quintic:
    """A rest-to-rest move from ``q_start`` to ``q_end`` by a quintic polynomial.

    qd(t) = q_start + (q_end - q_start) p(u), u = (t - t_start) / move_time
    clipped to [0, 1], p(u) = 10 u^3 - 15 u^4 + 6 u^5: velocity and
    acceleration are zero at both ends; the reference holds still outside
    the move.

    Parameters
    ----------
    q_start, q_end : array_like, shape (n,)
        End points [rad or m].
    move_time : float
        Duration of the move [s], > 0.
    t_start : float
        When the move starts [s].
    """

    def __init__(self, q_start, q_end, move_time: float, t_start: float = 0.0):
        self.q_start = np.atleast_1d(np.asarray(q_start, dtype=float)).copy()
        self.q_end = np.atleast_1d(np.asarray(q_end, dtype=float)).copy()
        if self.q_start.shape != self.q_end.shape or self.q_start.ndim != 1:
            raise InputError(
                f"quintic: q_start {self.q_start.shape} and q_end {self.q_end.shape} differ"
            )
        if not (np.all(np.isfinite(self.q_start)) and np.all(np.isfinite(self.q_end))):
            raise InputError("quintic: q_start and q_end must be finite")
        if not (math.isfinite(move_time) and move_time > 0):
            raise InputError(f"quintic: move_time={move_time} must be > 0 [s]")
        if not math.isfinite(t_start):
            raise InputError(f"quintic: t_start={t_start} must be finite [s]")
        self.move_time = float(move_time)
        self.t_start = float(t_start)
        self.n = self.q_start.size

    def sample(self, t):
        """The reference and its exact derivatives at the times ``t``.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times [s].

        Returns
        -------
        qd, vd, ad : ndarray, shape (N, n)
            Position [rad or m], velocity [rad/s or m/s] and acceleration
            [rad/s^2 or m/s^2].
        """
        p, dp, ddp = quintic_timing(t, self.t_start, self.move_time)
        delta = self.q_end - self.q_start
        return (
            self.q_start + np.outer(p, delta),
            np.outer(dp, delta),
            np.outer(ddp, delta),
        )

    def __call__(self, t: float):
        """``(qd, qd', qd'')`` at one time ``t`` [s], each of shape (n,)."""
        qd, vd, ad = self.sample(np.array([t]))
        return qd[0], vd[0], ad[0]

    def describe(self) -> dict:
        """JSON-ready kind and parameters, recorded in a result's metadata."""
        return {
            "kind": "quintic",
            "q_start": self.q_start.tolist(),
            "q_end": self.q_end.tolist(),
            "move_time": self.move_time,
            "t_start": self.t_start,
        }


class FunctionReference:
    """Any callable ``t -> (qd, qd', qd'')`` as a reference.

    Parameters
    ----------
    fn : callable
        Takes a time [s] (a float) and returns three sequences of n values.
    n : int, optional
        Joint count; taken from the first evaluation when omitted.
    name : str
        Label kept in the metadata (a callable cannot be saved).
    """

    def __init__(self, fn: Callable, n: int | None = None, *, name: str | None = None):
        if not callable(fn):
            raise InputError(f"reference: {fn!r} is not callable")
        self.fn = fn
        self.name = name or getattr(fn, "__name__", "function")
        if n is None:
            n = self._eval(0.0)[0].size
        self.n = int(n)

    def _eval(self, t: float):
        try:
            out = self.fn(float(t))
            qd, vd, ad = (np.atleast_1d(np.asarray(x, dtype=float)) for x in out)
        except (TypeError, ValueError) as exc:
            raise InputError(
                f"reference '{self.name}': at t={t:g} s it must return (qd, qd', qd''): {exc}"
            ) from None
        if not (qd.shape == vd.shape == ad.shape) or qd.ndim != 1:
            raise InputError(
                f"reference '{self.name}': at t={t:g} s qd, qd', qd'' have shapes "
                f"{qd.shape}, {vd.shape}, {ad.shape}"
            )
        return qd, vd, ad

    def sample(self, t):
        """The reference and its exact derivatives at the times ``t``.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times [s].

        Returns
        -------
        qd, vd, ad : ndarray, shape (N, n)
            Position [rad or m], velocity [rad/s or m/s] and acceleration
            [rad/s^2 or m/s^2].
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((3, t.size, self.n))
        for k, tk in enumerate(t):
            qd, vd, ad = self._eval(tk)
            if qd.size != self.n:
                raise InputError(
                    f"reference '{self.name}': at t={tk:g} s returned {qd.size} values, "
                    f"expected {self.n}"
                )
            out[0, k], out[1, k], out[2, k] = qd, vd, ad
        return out[0], out[1], out[2]

    def __call__(self, t: float):
        """``(qd, qd', qd'')`` at one time ``t`` [s], each of shape (n,)."""
        return self._eval(t)

    def describe(self) -> dict:
        """JSON-ready kind and parameters, recorded in a result's metadata."""
        return {"kind": "function", "name": self.name}


def as_reference(obj, n: int | None = None):
    """Return ``obj`` if it is a reference (has ``sample``), else wrap a callable.

    Parameters
    ----------
    obj : reference or callable
        A reference (``sample``, ``n``) or a callable ``t -> (qd, qd', qd'')``.
    n : int, optional
        The robot's joint count, checked against the reference's.

    Raises
    ------
    InputError
        If the joint counts differ or the callable does not return three vectors.
    """
    if hasattr(obj, "sample") and hasattr(obj, "n"):
        if n is not None and obj.n != n:
            raise InputError(f"reference has {obj.n} joints, the robot has {n}")
        return obj
    ref = FunctionReference(obj, n)
    if n is not None and ref.n != n:
        raise InputError(f"reference has {ref.n} joints, the robot has {n}")
    return ref


def check_limits(reference, robot, duration: float, *, dt: float = 1e-3) -> None:
    """Reject a reference that leaves the robot's position or velocity limits.

    The reference is sampled every ``dt`` on [0, duration]. Position limits
    that are infinite (continuous joints) or empty (lower == upper, a URDF
    without them) and velocity limits that are zero
    or infinite (not given in the URDF) are not checked.

    Parameters
    ----------
    reference : reference or callable
        See :func:`as_reference`.
    robot : Robot
        The arm whose limits apply.
    duration : float
        The checked time span [s], > 0.
    dt : float
        Sampling step of the check [s].

    Raises
    ------
    InputError
        Naming the first joint and time [s] at which a limit is exceeded.
    """
    ref = as_reference(reference, robot.nv)
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration={duration}: must be a positive time [s]")
    n = int(math.ceil(duration / dt)) + 1
    # In chunks of samples, so that checking a long run never holds its whole grid.
    for start in range(0, n, _CHECK_CHUNK):
        idx = np.arange(start, min(n, start + _CHECK_CHUNK))
        _check_limits_at(ref, robot, np.minimum(idx * (duration / (n - 1)), duration))


_CHECK_CHUNK = 50_000


def _check_limits_at(ref, robot, t) -> None:
    """check_limits on the times t [s] (one chunk)."""
    qd, vd, ad = ref.sample(t)
    for what, arr in (("qd", qd), ("qd'", vd), ("qd''", ad)):
        bad = ~np.isfinite(arr)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise InputError(
                f"reference {what} of joint '{robot.joint_names[j]}' is {arr[k, j]} "
                f"at t={t[k]:.4g} s"
            )
    lo, hi = robot.position_limits
    # A URDF without <limit lower/upper> gives lo == hi (Pinocchio reads 0, 0): no limit.
    unset = ~(hi > lo)
    lo = np.where(unset, -np.inf, lo)
    hi = np.where(unset, np.inf, hi)
    vmax = robot.velocity_limits
    checks = [
        (qd < lo, "below its lower position limit", lambda k, j: f"{qd[k, j]:.4g} < {lo[j]:.4g}"),
        (qd > hi, "above its upper position limit", lambda k, j: f"{qd[k, j]:.4g} > {hi[j]:.4g}"),
    ]
    vcheck = np.isfinite(vmax) & (vmax > 0)
    checks.append(
        (
            (np.abs(vd) > vmax) & vcheck,
            "faster than its velocity limit",
            lambda k, j: f"|{vd[k, j]:.4g}| > {vmax[j]:.4g}",
        )
    )
    first = None
    for mask, what, detail in checks:
        if mask.any():
            k, j = np.argwhere(mask)[0]
            if first is None or k < first[0]:
                first = (k, j, what, detail(k, j))
    if first is not None:
        k, j, what, detail = first
        raise InputError(
            f"reference: joint '{robot.joint_names[j]}' is {what} at t={t[k]:.4g} s ({detail})"
        )
