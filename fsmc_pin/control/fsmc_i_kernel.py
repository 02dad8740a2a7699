"""The law of :class:`~fsmc_pin.control.fsmc_i.IntegralFSMC` (law protocol, both engines).

It runs the FSMC's own surface-and-table helper
(:func:`fsmc_pin.control.fsmc_kernel.surface_and_table`, which calls the one
copy of the fuzzy closed forms in :mod:`fsmc_pin.control.fuzzy_kernel`) on
the shifted reference velocity ``qd' + Ci int E``: nothing of the FSMC is
copied. Constants: the FSMC's, then ``Ci, ki, _i_bound`` (nv each) and
``_use_bound``. State: the FSMC's, then ``integral``. Signals: the FSMC's,
then ``u_i``.

Importing this module imports numba (through the FSMC's helper).
"""

from __future__ import annotations

from . import fsmc_kernel, fuzzy_kernel
from .fsmc_kernel import surface_and_table
from .kernel import control_law

__all__ = ["integral_fsmc_law"]


@control_law(sources=[fuzzy_kernel, fsmc_kernel])
def integral_fsmc_law(
    q, v, qd, vd, kp, kd, C, _gain, _inv_s, _inv_ds, _inv_sup, alpha, dt, _difference,
    Ci, ki, _i_bound, _use_bound,
    tau, s_prev, ds_filtered, samples, integral, s, ds, u_eq, u_f, kf, kr, u_r, u_i,
):  # fmt: skip
    """The FSMC on the integral surface: tau = u_eq - kr u_f, u_eq = kd s."""
    n = q.size
    # tau holds the shifted reference velocity until the torque is formed (no allocation).
    for i in range(n):
        tau[i] = vd[i] + Ci[i] * integral[i]
    if surface_and_table(
        q, v, qd, tau, kp, kd, C, _gain, _inv_s, _inv_ds, _inv_sup, alpha, dt, _difference,
        s_prev, ds_filtered, samples, s, ds, u_eq, u_f, kf, kr, u_r, True,
    ) < 0:  # fmt: skip
        return 2
    for i in range(n):
        w = integral[i]
        u_i[i] = ki[i] * w
        w = w + dt * (qd[i] - q[i])
        if _use_bound:
            w = min(max(w, -_i_bound[i]), _i_bound[i])
        integral[i] = w
        tau[i] = u_eq[i] - u_r[i]
    return 0
