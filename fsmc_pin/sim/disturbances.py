"""Disturbances tau_d(t) of eq. (1) and the measurement noise levels of a simulation.

A disturbance is an object with ``sample(t, n)`` (tau_d at an array of times,
shape (N, n) [N m or N]), ``describe()`` and, where it is bounded,
``bound(n)`` (the largest |tau_d| per joint over all time, what a switching
gain must cover). Kinds: :class:`SineDisturbance` (the paper's),
:class:`StepDisturbance` (a torque from a time on), :class:`RandomDisturbance`
(band-limited random torque) and :class:`SumDisturbance` (any of them
together); ``simulate(disturbance=[...])`` sums a list. With the sign of
eq. (1), tau_d opposes the applied torque.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import InputError

__all__ = [
    "SineDisturbance",
    "StepDisturbance",
    "RandomDisturbance",
    "SumDisturbance",
    "as_disturbance",
    "noise_levels",
    "per_joint",
]


class SineDisturbance:
    """tau_d(t) = amplitude sin(omega t + phase) on the selected joints.

    The paper's experiments use ``SineDisturbance(5.0, 3.0)`` (d = 5 sin 3t)
    on every joint.

    Parameters
    ----------
    amplitude : float or array_like
        Amplitude [N m or N], one value or one per joint.
    omega : float
        Angular frequency [rad/s].
    phase : float
        Phase [rad].
    joints : sequence of int, optional
        Joint indices that feel it; all joints when None.
    """

    def __init__(self, amplitude, omega: float, phase: float = 0.0, joints=None):
        self.amplitude = np.asarray(amplitude, dtype=float)
        self.omega = float(omega)
        self.phase = float(phase)
        self.joints = None if joints is None else [int(j) for j in joints]
        if not (np.all(np.isfinite(self.amplitude)) and math.isfinite(self.omega)):
            raise InputError("disturbance: amplitude and omega must be finite")

    def bound(self, n: int) -> np.ndarray:
        """The largest |tau_d| per joint over all time, shape (n,) [N m or N].

        What a switching gain must cover (``disturbance_bound`` of the gain rule).
        """
        return np.abs(self._amplitudes(n))

    def _amplitudes(self, n: int) -> np.ndarray:
        amp = per_joint(self.amplitude, n, "sine disturbance: amplitude")
        amp[_joint_mask(self.joints, n, "disturbance") == 0.0] = 0.0  # +0.0, not a product
        return amp

    def sample(self, t, n: int) -> np.ndarray:
        """tau_d at the times t [s], shape (len(t), n) [N m or N].

        Parameters
        ----------
        t : array_like, shape (N,)
            Times [s].
        n : int
            Joint count.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        amp = self._amplitudes(n)
        return np.sin(self.omega * t + self.phase)[:, None] * amp[None, :]

    def __call__(self, t: float) -> np.ndarray:
        """tau_d at one time ``t`` [s] [N m or N]."""
        n = self.amplitude.size if self.amplitude.ndim else 1
        return self.sample([t], n)[0]

    def describe(self) -> dict:
        """JSON-ready kind and parameters, recorded in a result's metadata."""
        return {
            "kind": "sine",
            "amplitude": self.amplitude.tolist(),
            "omega": self.omega,
            "phase": self.phase,
            "joints": self.joints,
        }


def per_joint(values, n: int, what: str) -> np.ndarray:
    """``values`` (one number or one per joint) as n values; another count is one line."""
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size not in (1, n):
        raise InputError(f"{what} has {arr.size} values, the robot has {n} joints (give 1 or {n})")
    return np.broadcast_to(arr if arr.size == n else arr[0], (n,)).copy()


def _joint_mask(joints, n: int, what: str) -> np.ndarray:
    """(n,) 1.0 on the selected joints (all when None); an index outside 0..n-1 is refused."""
    mask = np.ones(n) if joints is None else np.zeros(n)
    for j in joints or ():
        if not 0 <= j < n:
            raise InputError(f"{what}: joint index {j} not in 0..{n - 1}")
        mask[j] = 1.0
    return mask


def _joints(joints):
    return None if joints is None else [int(j) for j in joints]


class StepDisturbance:
    """tau_d(t) = amplitude for t >= time (0 before) on the selected joints.

    Parameters
    ----------
    amplitude : float or array_like
        [N m or N], one value or one per joint.
    time : float
        When the step starts [s].
    joints : sequence of int, optional
        Joint indices that feel it; all joints when None.
    """

    def __init__(self, amplitude, time: float, joints=None):
        self.amplitude = np.asarray(amplitude, dtype=float)
        self.time = float(time)
        self.joints = _joints(joints)
        if not (np.all(np.isfinite(self.amplitude)) and math.isfinite(self.time)):
            raise InputError("step disturbance: amplitude and time must be finite")

    def _amplitudes(self, n):
        amp = per_joint(self.amplitude, n, "step disturbance: amplitude")
        return amp * _joint_mask(self.joints, n, "step")

    def bound(self, n: int) -> np.ndarray:
        """The largest |tau_d| per joint [N m or N]."""
        return np.abs(self._amplitudes(n))

    def sample(self, t, n: int) -> np.ndarray:
        """tau_d at the times t [s], shape (len(t), n) [N m or N]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return (t >= self.time)[:, None] * self._amplitudes(n)[None, :]

    def describe(self) -> dict:
        return {"kind": "step", "amplitude": self.amplitude.tolist(), "time": self.time,
                "joints": self.joints}  # fmt: skip


class RandomDisturbance:
    """Band-limited random torque: a random-phase multisine of ``terms`` sinusoids.

    tau_d,j(t) = std_j sqrt(2 / K) sum_k cos(2 pi f_jk t + phi_jk), with the
    frequencies f_jk uniform in (0, cutoff_hz] and the phases uniform in
    [0, 2 pi), drawn from ``seed`` per joint: a stationary process of standard
    deviation ``std`` whose power lies below ``cutoff_hz``, defined at every
    time (so the RK4 stage times and the chunks see one and the same signal).

    Parameters
    ----------
    std : float or array_like
        Standard deviation [N m or N], one value or one per joint.
    cutoff_hz : float
        Highest frequency [Hz].
    seed : int
        Seed of the frequencies and phases.
    joints : sequence of int, optional
        Joint indices that feel it; all joints when None.
    terms : int
        K, the sinusoids per joint.
    """

    def __init__(self, std, cutoff_hz: float, seed: int = 0, joints=None, terms: int = 32):
        self.std = np.asarray(std, dtype=float)
        self.cutoff_hz = float(cutoff_hz)
        self.seed, self.terms, self.joints = int(seed), int(terms), _joints(joints)
        if not (np.all(np.isfinite(self.std)) and np.all(self.std >= 0)):
            raise InputError(f"random disturbance: std={self.std.tolist()} must be finite, >= 0")
        if not (math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise InputError(f"random disturbance: cutoff_hz={cutoff_hz} must be > 0 [Hz]")
        if self.terms < 1:
            raise InputError(f"random disturbance: terms={terms} must be >= 1")

    def _draw(self, n):
        rng = np.random.default_rng(self.seed)
        freq = rng.uniform(0.0, 1.0, (n, self.terms))
        freq = self.cutoff_hz * (1.0 - freq)  # in (0, cutoff]
        phase = rng.uniform(0.0, 2 * np.pi, (n, self.terms))
        amp = per_joint(self.std, n, "random disturbance: std") * _joint_mask(
            self.joints, n, "random"
        )
        return freq, phase, amp * math.sqrt(2.0 / self.terms)

    def bound(self, n: int) -> np.ndarray:
        """The largest |tau_d| it can reach per joint, ``std sqrt(2 K)`` [N m or N]."""
        return np.abs(self._draw(n)[2]) * self.terms

    def sample(self, t, n: int) -> np.ndarray:
        """tau_d at the times t [s], shape (len(t), n) [N m or N]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        freq, phase, amp = self._draw(n)
        out = np.empty((t.size, n))
        for j in range(n):
            arg = 2 * np.pi * t[:, None] * freq[j][None, :] + phase[j][None, :]
            out[:, j] = amp[j] * np.cos(arg).sum(axis=1)
        return out

    def describe(self) -> dict:
        return {"kind": "random", "std": self.std.tolist(), "cutoff_hz": self.cutoff_hz,
                "seed": self.seed, "joints": self.joints, "terms": self.terms}  # fmt: skip


class SumDisturbance:
    """The sum of several disturbances (each with ``sample(t, n)``)."""

    def __init__(self, parts):
        self.parts = [as_disturbance(p) for p in parts]
        if any(p is None for p in self.parts):
            raise InputError("disturbance: a list holds None")

    def bound(self, n: int) -> np.ndarray:
        """The sum of the parts' bounds; a part without ``bound`` is refused (not silently 0)."""
        out = np.zeros(n)
        for p in self.parts:
            if not hasattr(p, "bound"):
                raise InputError(f"disturbance {p.describe()['kind']}: has no bound(n)")
            out += p.bound(n)
        return out

    def sample(self, t, n: int) -> np.ndarray:
        out = np.zeros((np.atleast_1d(t).size, n))
        for p in self.parts:
            out += p.sample(t, n)
        return out

    def describe(self) -> dict:
        return {"kind": "sum", "parts": [p.describe() for p in self.parts]}


class _FunctionDisturbance:
    def __init__(self, fn: Callable):
        self.fn = fn

    def sample(self, t, n: int) -> np.ndarray:
        out = np.empty((len(t), n))
        for k, tk in enumerate(t):
            try:
                val = np.asarray(self.fn(float(tk)), dtype=float)
                out[k] = np.broadcast_to(val, (n,))
            except (TypeError, ValueError) as exc:
                raise InputError(
                    f"disturbance: at t={tk:g} s it must return a number or {n} numbers: {exc}"
                ) from None
        bad = ~np.isfinite(out)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise InputError(f"disturbance: joint {j} is {out[k, j]} at t={t[k]:g} s")
        return out

    def describe(self) -> dict:
        return {"kind": "function", "name": getattr(self.fn, "__name__", repr(self.fn))}


def as_disturbance(obj):
    """None, an object with ``sample(t, n)``, or a callable ``t -> tau_d`` (scalar or nv).

    Parameters
    ----------
    obj : None, disturbance, callable or list of them
        None (no disturbance), an object with ``sample(t, n)`` (returned as
        is), a callable of the time [s] returning tau_d [N m or N] (one
        number for every joint, or one per joint), or a list of these,
        summed (:class:`SumDisturbance`).

    Raises
    ------
    InputError
        If ``obj`` is neither.
    """
    if obj is None or hasattr(obj, "sample"):
        return obj
    if isinstance(obj, (list, tuple)):
        parts = [p for p in obj if p is not None]
        return None if not parts else parts[0] if len(parts) == 1 else SumDisturbance(parts)
    if callable(obj):
        return _FunctionDisturbance(obj)
    raise InputError(f"disturbance: {obj!r} is neither callable nor has sample(t, n)")


def noise_levels(noise_std, nv):
    """(position std, velocity std) as nv-vectors, or None.

    Parameters
    ----------
    noise_std : float, (float, float), {'q': .., 'v': ..} or None
        Standard deviations of the position [rad or m] and velocity
        [rad/s or m/s] noise; one value for both; each a scalar or nv values.
    nv : int
        Joint count.

    Returns
    -------
    list of two ndarray or None
        None when there is no noise (every std 0).

    Raises
    ------
    InputError
        On unknown keys, a wrong count, or a negative or non-finite std.
    """
    if noise_std is None:
        return None
    if isinstance(noise_std, dict):
        unknown = set(noise_std) - {"q", "v"}
        if unknown:
            raise InputError(f"noise_std: unknown keys {sorted(unknown)} (use 'q' and 'v')")
        pair = (noise_std.get("q", 0.0), noise_std.get("v", 0.0))
    elif np.ndim(noise_std) == 0:
        pair = (noise_std, noise_std)
    else:
        pair = tuple(noise_std)
        if len(pair) != 2:
            raise InputError("noise_std: give one value, (q_std, v_std) or {'q': .., 'v': ..}")
    out = []
    for label, val in zip(("q", "v"), pair):
        arr = np.broadcast_to(np.asarray(val, dtype=float), (nv,)).copy()
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise InputError(f"noise_std[{label}]: {arr.tolist()} must be finite and >= 0")
        out.append(arr)
    if not (out[0].any() or out[1].any()):
        return None
    return out
