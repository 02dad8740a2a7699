"""Disturbances tau_d(t) of eq. (1) and the measurement noise levels of a simulation."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import InputError

__all__ = ["SineDisturbance", "as_disturbance", "noise_levels"]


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
        amp = np.broadcast_to(self.amplitude, (n,)).copy()
        if self.joints is not None:
            mask = np.zeros(n, dtype=bool)
            for j in self.joints:
                if not 0 <= j < n:
                    raise InputError(f"disturbance: joint index {j} not in 0..{n - 1}")
                mask[j] = True
            amp[~mask] = 0.0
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
    obj : None, disturbance or callable
        None (no disturbance), an object with ``sample(t, n)`` (returned as
        is) or a callable of the time [s] returning tau_d [N m or N]: one
        number for every joint, or one per joint.

    Raises
    ------
    InputError
        If ``obj`` is neither.
    """
    if obj is None or hasattr(obj, "sample"):
        return obj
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
