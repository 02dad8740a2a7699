"""The compiled closed forms of the fuzzy engine (numba): the one copy every caller uses.

With inputs clipped to [-1, 1] only two adjacent input sets are active per
input, so at most four rules of Table 1 and two output sets of the
supervisor fire; :func:`table_one` and :func:`kf_one` write the result in
closed form (the derivation is in :mod:`fsmc_pin.control.fuzzy`, whose
numpy references they are tested against). :mod:`fsmc_pin.control.fuzzy`
uses the loops for its array API, the FSMC kernels call the scalar forms.

Importing this module imports numba; everything compiles on first use with
``cache=True``. Kernels that call these functions list this module in their
``sources`` so that an edit here recompiles them.
"""

from __future__ import annotations

import math

import numba

__all__ = ["table_one", "kf_one", "table_loop", "kf_loop", "engine_loop"]

_jit = numba.njit(cache=True, nogil=True)


@_jit
def table_one(x, y):
    """Table 1 at one point from its <= 4 active rules."""
    x = min(max(x, -1.0), 1.0)
    y = min(max(y, -1.0), 1.0)
    # Active sets: i and i + 1 (0..6) with degrees 1 - fx and fx (same for y).
    ax = (x + 1.0) * 3.0
    ay = (y + 1.0) * 3.0
    i = min(int(ax), 5)
    j = min(int(ay), 5)
    fx = ax - i
    fy = ay - j
    num = 0.0
    den = 0.0
    for a in range(2):
        mx = fx if a == 1 else 1.0 - fx
        for b in range(2):
            my = fy if b == 1 else 1.0 - fy
            wgt = min(mx, my)
            k = min(max(i + a + j + b - 6, -3), 3)  # clamp(i_s + i_ds), indices -3..3
            num += wgt * (k / 3.0)
            den += wgt
    return num / den


@_jit
def kf_one(x):
    """Exact centroid of the supervisor's aggregated set at one point.

    Only two adjacent output sets m, m + 1 fire, with heights h1 = 1 - f and
    h2 = f. Their union min(T_m, h1) v min(T_{m+1}, h2) is the polygon
    (p - w, 0), (p - w h2, h1), (p + w min(h1, h2), h1), (p + w max(h1, h2), h2),
    (p + w (1 + h1), h2), (p + 2w, 0) with p = m w, cut to the universe [0, 1].
    """
    a = min(abs(x), 1.0) * 3.0  # kf depends on |s| only: NS/PS etc. share a rule
    m = min(int(a), 2)
    h2 = a - m
    h1 = 1.0 - h2
    w = 1.0 / 3.0
    p = m * w
    lo = min(h1, h2)
    hi = max(h1, h2)
    px = (p - w, p - w * h2, p + w * lo, p + w * hi, p + w * (1.0 + h1), p + 2.0 * w)
    py = (0.0, h1, h1, h2, h2, 0.0)
    area = 0.0
    moment = 0.0
    for k in range(5):
        xa = px[k]
        xb = px[k + 1]
        if xb <= xa:
            continue
        ya = py[k]
        yb = py[k + 1]
        slope = (yb - ya) / (xb - xa)
        ca = max(xa, 0.0)
        cb = min(xb, 1.0)
        if cb <= ca:
            continue
        fa = ya + slope * (ca - xa)
        fb = ya + slope * (cb - xa)
        d = cb - ca
        area += d * (fa + fb) * 0.5
        moment += d / 6.0 * (ca * (2.0 * fa + fb) + cb * (fa + 2.0 * fb))
    return moment / area


@_jit
def table_loop(s, ds, out):
    """out[i] = table(s[i], ds[i]) for 1-D arrays; returns the number of NaN inputs."""
    bad = 0
    for i in range(s.size):
        x = s[i]
        y = ds[i]
        if x != x or y != y:
            bad += 1
            out[i] = math.nan
        else:
            out[i] = table_one(x, y)
    return bad


@_jit
def kf_loop(s, out):
    """out[i] = kf(s[i]) for 1-D arrays; returns the number of NaN inputs."""
    bad = 0
    for i in range(s.size):
        x = s[i]
        if x != x:
            bad += 1
            out[i] = math.nan
        else:
            out[i] = kf_one(x)
    return bad


@_jit
def engine_loop(s_n, ds_n, sup_n, table, kf):
    """Both systems on n joints in one compiled call (the controller's hot path)."""
    bad = 0
    for i in range(s_n.size):
        x = s_n[i]
        y = ds_n[i]
        z = sup_n[i]
        if x != x or y != y or z != z:
            bad += 1
            table[i] = math.nan
            kf[i] = math.nan
        else:
            table[i] = table_one(x, y)
            kf[i] = kf_one(z)
    return bad
