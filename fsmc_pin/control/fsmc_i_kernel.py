"""Compiled kernel of :class:`~fsmc_pin.control.fsmc_i.IntegralFSMC` (kernel protocol).

It runs the FSMC kernel's own surface-and-table helper
(:mod:`fsmc_pin.control.fsmc_kernel`, which calls the one copy of the fuzzy
closed forms in :mod:`fsmc_pin.control.fuzzy_kernel`) on the shifted
reference velocity ``qd' + Ci int E``, as the class's ``_compute`` does.

Parameters: the FSMC's layout (``7 nv + 4`` values), then ``Ci, ki,
bound`` (nv each) and ``use_bound``. State: the FSMC's ``s_prev, ds,
samples`` (``2 nv + 1``), then ``integral`` (nv). Signals: the FSMC's seven
rows, then ``u_i``.

Importing this module imports numba (through the FSMC kernel).
"""

from __future__ import annotations

from . import fsmc_kernel, fuzzy_kernel
from .fsmc_kernel import _surface_and_table
from .kernel import kernel_step

__all__ = ["integral_fsmc_step"]


@kernel_step(sources=[fuzzy_kernel, fsmc_kernel])
def integral_fsmc_step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig):
    """The FSMC on the integral surface: tau = u_eq - kr u_f, u_eq = kd s."""
    n = q.size
    p = 7 * n + 4
    dt = params[7 * n + 1]
    use_bound = params[p + 3 * n] != 0.0
    off = 2 * n + 1
    # tau holds the shifted reference velocity until the torque is formed (no allocation).
    for i in range(n):
        tau[i] = vd[i] + params[p + i] * state[off + i]
    if _surface_and_table(q, v, qd, tau, params, state, sig, 4) < 0:
        return 2
    for i in range(n):
        integral = state[off + i]
        sig[7, i] = params[p + n + i] * integral  # u_i
        integral = integral + dt * (qd[i] - q[i])
        if use_bound:
            bound = params[p + 2 * n + i]
            integral = min(max(integral, -bound), bound)
        state[off + i] = integral
        tau[i] = sig[2, i] - sig[6, i]
    return 0
