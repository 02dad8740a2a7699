"""The fuzzy engine of the adaptive FSMC (Sec. 3 of the paper, corrected: docs/paper.md).

Two fuzzy systems, both on normalized inputs:

* :func:`fsmc_table` -- the 49-rule FSMC of Table 1. Inputs ``s`` and
  ``ds`` (the sliding surface and its rate, each divided by a normalization
  factor), seven evenly spaced triangular sets NB, NM, NS, Z, PS, PM, PB on
  [-1, 1] with peaks at -1, -2/3, ..., 1 and half-width 1/3, the outer two
  saturating (shoulders) outside [-1, 1]. Rule (i, j) (set indices -3..3)
  concludes the output set of index ``clamp(i + j, -3, 3)`` (the
  anti-diagonal, MacVicar-Whelan table; the printed row PL, column NE is a
  typo: docs/paper.md, E2). Inference: min; defuzzification: center average over the 49 rules,
  ``y = sum_r w_r c_r / sum_r w_r`` with the output set centres
  ``c = -1, -2/3, ..., 1``. The output has the sign of the table as printed,
  i.e. of ``s + ds``; the controller applies ``u_f = -table`` (docs/paper.md, E1).
* :func:`supervisor_gain` -- the supervisor that scales the reaching gain,
  ``kr = k * kf``. Input: normalized ``s`` with the same seven sets; output
  ``kf`` on the universe [0, 1] with four triangles Z, S, M, B (peaks 0,
  1/3, 2/3, 1, half-width 1/3, truncated to [0, 1]). Rules NB or PB -> B,
  NM or PM -> M, NS or PS -> S, Z -> Z; min implication, max aggregation,
  centroid defuzzification. The centroid is computed exactly: the aggregated
  set is piecewise linear, so area and first moment are integrated in closed
  form on each linear piece. ``kf`` ranges over [1/9, 8/9] (eq. 28:
  ``kf_min = 1/9 ~ 0.1``).

Each function exists twice:

* a numpy *reference* (:func:`fsmc_table_reference`,
  :func:`supervisor_gain_reference`) that evaluates all rules and, for the
  centroid, all breakpoints of the aggregated set -- short and easy to audit;
* a *fast path* (:func:`fsmc_table`, :func:`supervisor_gain`) that uses that
  with clipped inputs only two adjacent sets per input are active (so at most
  four rules of Table 1 and two output sets of the supervisor fire) and
  writes the result in closed form (:mod:`fsmc_pin.control.fuzzy_kernel`,
  compiled with numba on first use, ``cache=True``; the same functions the
  compiled FSMC kernels call). Importing this module does not import numba.

All functions broadcast their inputs like numpy ufuncs and return a float
for scalar input, an array otherwise. Non-finite inputs: +-inf saturate like
any input beyond +-1; NaN raises :class:`~fsmc_pin.errors.InputError`.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = [
    "SET_LABELS",
    "INPUT_PEAKS",
    "HALF_WIDTH",
    "RULE_INDEX",
    "OUTPUT_CENTRES",
    "SUPERVISOR_LABELS",
    "SUPERVISOR_PEAKS",
    "KF_MIN",
    "KF_MAX",
    "input_memberships",
    "fsmc_table",
    "supervisor_gain",
    "fsmc_table_reference",
    "supervisor_gain_reference",
    "fast_path_available",
]

#: Labels of the seven input sets, index -3..3 stored at 0..6.
SET_LABELS = ("NB", "NM", "NS", "Z", "PS", "PM", "PB")
#: Peaks of the seven input sets on the normalized universe [-1, 1].
INPUT_PEAKS = np.arange(-3, 4) / 3.0
#: Half-width of every triangle (input and supervisor output sets).
HALF_WIDTH = 1.0 / 3.0
#: Table 1: RULE_INDEX[i, j] is the output set (0..6) of rule (s is set i, ds is set j).
RULE_INDEX = np.clip(np.add.outer(np.arange(7), np.arange(7)) - 3, 0, 6)
#: Centres of the seven output sets of Table 1 (center-average defuzzification).
OUTPUT_CENTRES = np.arange(-3, 4) / 3.0
#: Labels of the supervisor's output sets.
SUPERVISOR_LABELS = ("Z", "S", "M", "B")
#: Peaks of the supervisor's output triangles on [0, 1].
SUPERVISOR_PEAKS = np.arange(4) / 3.0
#: Smallest and largest supervisor output: centroids of the half triangles Z and B.
KF_MIN = 1.0 / 9.0
KF_MAX = 8.0 / 9.0


# ---------------------------------------------------------------------------
# numpy reference
# ---------------------------------------------------------------------------
def _as_float_array(x, name: str) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"fuzzy input '{name}': {x!r} is not numeric") from None
    if np.isnan(arr).any():
        raise InputError(f"fuzzy input '{name}' is NaN (at {np.argwhere(np.isnan(arr))[0]})")
    return arr


def input_memberships(x) -> np.ndarray:
    """Membership degrees of the seven input sets NB..PB.

    Parameters
    ----------
    x : array_like
        Normalized input (any shape); values beyond +-1 saturate in NB / PB.

    Returns
    -------
    ndarray, shape x.shape + (7,)
        Degrees in [0, 1]; they sum to 1 (a partition of unity).
    """
    x = _as_float_array(x, "x")[..., None]
    mu = np.maximum(0.0, 1.0 - np.abs(x - INPUT_PEAKS) / HALF_WIDTH)
    # Shoulders: NB and PB stay at 1 beyond the ends of the universe.
    mu[..., 0] = np.where(x[..., 0] <= -1.0, 1.0, mu[..., 0])
    mu[..., 6] = np.where(x[..., 0] >= 1.0, 1.0, mu[..., 6])
    return mu


def fsmc_table_reference(s, ds):
    """Table 1 by brute force over the 49 rules (numpy reference of :func:`fsmc_table`)."""
    mu_s = input_memberships(s)
    mu_d = input_memberships(ds)
    mu_s, mu_d = np.broadcast_arrays(mu_s, mu_d)
    w = np.minimum(mu_s[..., :, None], mu_d[..., None, :])  # min inference, (..., 7, 7)
    num = (w * OUTPUT_CENTRES[RULE_INDEX]).sum(axis=(-2, -1))
    out = num / w.sum(axis=(-2, -1))
    return float(out) if out.ndim == 0 else out


def _supervisor_heights(s) -> np.ndarray:
    """Clip heights of Z, S, M, B: shape s.shape + (4,) (max over the two 'or' operands)."""
    mu = input_memberships(s)
    return np.stack(
        [mu[..., 3]] + [np.maximum(mu[..., 3 - k], mu[..., 3 + k]) for k in (1, 2, 3)],
        axis=-1,
    )


def _aggregated(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """max_k min(T_k(x), h_k) with x: (..., m), h: (..., 4)."""
    tri = np.maximum(0.0, 1.0 - np.abs(x[..., None] - SUPERVISOR_PEAKS) / HALF_WIDTH)
    return np.minimum(tri, h[..., None, :]).max(axis=-1)


def supervisor_gain_reference(s):
    """Exact centroid over all breakpoints (numpy reference of :func:`supervisor_gain`).

    The aggregated set ``f(x) = max_k min(T_k(x), h_k)`` is piecewise linear;
    its kinks can only sit at a triangle vertex, where an edge of some T_k
    crosses some level h_j (``p_k +- w (1 - h_j)``), where the falling edge of
    T_k crosses the rising edge of T_{k+1} (``p_k + w / 2``), or at the ends
    of [0, 1]. Between consecutive candidates f is linear, so area and first
    moment are integrated exactly (trapezoid and Simpson rules are exact there).
    """
    h = _supervisor_heights(s)
    p, w = SUPERVISOR_PEAKS, HALF_WIDTH
    fixed = np.concatenate([p - w, p, p + w, p[:-1] + w / 2, [0.0, 1.0]])
    sign = np.array([-1.0, 1.0])[None, :, None]
    # p_k + sign * w * (1 - h_j) for every k, side and level j.
    cross = p[:, None, None] + sign * w * (1.0 - h[..., None, None, :])
    cand = np.concatenate(
        [np.broadcast_to(fixed, h.shape[:-1] + fixed.shape), cross.reshape(h.shape[:-1] + (-1,))],
        axis=-1,
    )
    x = np.sort(np.clip(cand, 0.0, 1.0), axis=-1)
    f = _aggregated(x, h)
    xa, xb, fa, fb = x[..., :-1], x[..., 1:], f[..., :-1], f[..., 1:]
    dx = xb - xa
    area = (dx * (fa + fb) / 2.0).sum(axis=-1)
    moment = (dx / 6.0 * (xa * (2.0 * fa + fb) + xb * (fa + 2.0 * fb))).sum(axis=-1)
    out = moment / area
    return float(out) if out.ndim == 0 else out


def _kernels():
    """The compiled closed forms (:mod:`fsmc_pin.control.fuzzy_kernel`)."""
    from . import fuzzy_kernel  # deferred on purpose: it imports numba (~0.4 s)

    return fuzzy_kernel


def fast_path_available() -> bool:
    """True if the compiled fast path can be used (numba importable)."""
    try:
        _kernels()
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    return True


def _prepare(x, name: str) -> np.ndarray:
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"fuzzy input '{name}': {x!r} is not numeric") from None


def _nan_error(name: str, arr: np.ndarray) -> InputError:
    where = np.argwhere(np.isnan(arr))
    at = f" at index {tuple(int(i) for i in where[0])}" if where.size else ""
    return InputError(f"fuzzy input '{name}' is NaN{at}")


def fsmc_table(s, ds):
    """Output of the 49-rule FSMC (Table 1) for normalized inputs.

    Parameters
    ----------
    s : array_like
        Normalized sliding surface s / s_scale (dimensionless, any shape).
    ds : array_like
        Normalized rate ds / ds_scale, broadcast against ``s``.

    Returns
    -------
    float or ndarray
        Center average in [-1, 1], with the sign of the printed table (that
        of ``s + ds``); 0 on the whole line ``s = -ds``.

    Raises
    ------
    InputError
        If an input is not numeric or NaN.
    """
    s = _prepare(s, "s")
    ds = _prepare(ds, "ds")
    k = _kernels()
    if s.shape != ds.shape:
        s, ds = np.broadcast_arrays(s, ds)
    shape = s.shape
    sf = np.ascontiguousarray(s).reshape(-1)
    df = np.ascontiguousarray(ds).reshape(-1)
    out = np.empty(sf.size)
    if k.table_loop(sf, df, out):
        raise _nan_error("s" if np.isnan(sf).any() else "ds", s if np.isnan(sf).any() else ds)
    return float(out[0]) if not shape else out.reshape(shape)


def supervisor_gain(s):
    """Supervisor output kf in [1/9, 8/9] for the normalized sliding surface.

    Parameters
    ----------
    s : array_like
        Normalized sliding surface s / s_sup_scale (dimensionless, any shape).

    Returns
    -------
    float or ndarray
        Exact centroid of the aggregated Z/S/M/B set; even in ``s``,
        ``kf(0) = 1/9``, ``kf(|s| >= 1) = 8/9``.

    Raises
    ------
    InputError
        If the input is not numeric or NaN.
    """
    s = _prepare(s, "s")
    k = _kernels()
    shape = s.shape
    sf = np.ascontiguousarray(s).reshape(-1)
    out = np.empty(sf.size)
    if k.kf_loop(sf, out):
        raise _nan_error("s", s)
    return float(out[0]) if not shape else out.reshape(shape)


def _engine(s_n: np.ndarray, ds_n: np.ndarray, sup_n: np.ndarray, table, kf) -> None:
    """Controller hot path: fill ``table`` and ``kf`` (1-D float64, same length) in place."""
    bad = _kernels().engine_loop(s_n, ds_n, sup_n, table, kf)
    if bad:
        for name, arr in (("s", s_n), ("ds", ds_n), ("s (supervisor)", sup_n)):
            if np.isnan(arr).any():
                raise _nan_error(name, arr)


def _table_into(s_n: np.ndarray, ds_n: np.ndarray, table) -> None:
    """Table 1 only, in place on 1-D float64 arrays (FuzzySMC's hot path)."""
    bad = _kernels().table_loop(s_n, ds_n, table)
    if bad:
        for name, arr in (("s", s_n), ("ds", ds_n)):
            if np.isnan(arr).any():
                raise _nan_error(name, arr)
