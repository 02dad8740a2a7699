"""Compiled kernels of :class:`~fsmc_pin.control.fsmc.AdaptiveFSMC` and
:class:`~fsmc_pin.control.fsmc.FuzzySMC` (the kernel protocol of
:mod:`fsmc_pin.control.kernel`).

The operations and their order are those of the classes' ``_compute``, so
that both engines give the same numbers. Parameters (``_kernel_params``):
``kp, kd, C, gain, 1/s_scale, 1/ds_scale, 1/s_sup_scale`` (nv each), then
``alpha, dt, ds_init == "difference", supervisor``. State (``state_names``):
``s_prev`` (nv), ``ds`` (nv), ``samples`` (1).

Importing this module imports numba (through the fuzzy closed forms).
"""

from __future__ import annotations

import numba

from . import fuzzy_kernel
from .fuzzy_kernel import kf_one, table_one
from .kernel import kernel_step

__all__ = ["adaptive_fsmc_step", "fuzzy_smc_step"]


@numba.njit(cache=True, nogil=True)
def _surface_and_table(q, v, qd, vd, params, state, sig, kf_row):
    """s, the filtered s', Table 1 and (supervisor) kf into sig; 2 on a NaN fuzzy input.

    Rows: s 0, ds 1, u_eq 2, u_f 3, then kf (kf_row, if >= 0), kr, u_r.
    Returns the row of kr.
    """
    n = q.size
    alpha = params[7 * n]
    dt = params[7 * n + 1]
    difference = params[7 * n + 2] != 0.0
    samples = state[2 * n]
    kr_row = 4 if kf_row < 0 else 5
    for i in range(n):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        s = params[2 * n + i] * e + de
        if samples == 0:
            ds = 0.0  # no difference yet: s'(0) = 0
        else:
            d = (s - state[i]) / dt
            ds = d if (samples == 1 and difference) else state[n + i] + alpha * (d - state[n + i])
        state[i] = s
        state[n + i] = ds
        xs = s * params[4 * n + i]
        xd = ds * params[5 * n + i]
        if xs != xs or xd != xd:
            return -1
        table = table_one(xs, xd)
        kr = params[3 * n + i]
        if kf_row >= 0:
            xk = s * params[6 * n + i]
            if xk != xk:
                return -1
            kf = kf_one(xk)
            sig[kf_row, i] = kf
            kr = kr * kf
        sig[0, i] = s
        sig[1, i] = ds
        sig[2, i] = params[i] * e + params[n + i] * de  # u_eq = kp E + kd E'
        sig[3, i] = -table  # u_f
        sig[kr_row, i] = kr
        sig[kr_row + 1, i] = kr * -table  # u_r
    state[2 * n] = samples + 1
    return kr_row


@kernel_step(sources=[fuzzy_kernel])
def adaptive_fsmc_step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig):
    """The paper's FSMC: tau = u_eq - kr u_f with kr = k kf (supervisor)."""
    if _surface_and_table(q, v, qd, vd, params, state, sig, 4) < 0:
        return 2
    for i in range(q.size):
        tau[i] = sig[2, i] - sig[6, i]
    return 0


@kernel_step(sources=[fuzzy_kernel])
def fuzzy_smc_step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig):
    """Table 1 with a fixed reaching gain: tau = u_eq - kr u_f."""
    if _surface_and_table(q, v, qd, vd, params, state, sig, -1) < 0:
        return 2
    for i in range(q.size):
        tau[i] = sig[2, i] - sig[5, i]
    return 0
