"""The laws of :class:`~fsmc_pin.control.fsmc.AdaptiveFSMC` and
:class:`~fsmc_pin.control.fsmc.FuzzySMC` (the law protocol of
:mod:`fsmc_pin.control.kernel`): written once, run by both engines.

Constants (attributes of the controllers): ``kp, kd, C, _gain`` (k or kr),
``_inv_s, _inv_ds, _inv_sup`` (the reciprocals of the normalizations, nv
each), ``alpha`` (the s' filter's coefficient), ``dt`` and ``_difference``
(``ds_init == "difference"``). State: ``s_prev``, ``ds_filtered`` (nv each)
and ``samples``.

Importing this module imports numba (through the fuzzy closed forms).
"""

from __future__ import annotations

import numba

from . import fuzzy_kernel
from .fuzzy_kernel import kf_one, table_one
from .kernel import control_law

__all__ = ["surface_and_table", "adaptive_fsmc_law", "fuzzy_smc_law"]


@numba.njit(cache=True, nogil=True)
def surface_and_table(
    q, v, qd, vd, kp, kd, C, gain, inv_s, inv_ds, inv_sup, alpha, dt, difference,
    s_prev, ds_filtered, samples, s, ds, u_eq, u_f, kf, kr, u_r, supervisor,
):  # fmt: skip
    """s, the filtered s', Table 1 and (with ``supervisor``) kf; -1 on a NaN fuzzy input.

    Writes the signals s, ds, u_eq (= kp E + kd E'), u_f (= -table), kf
    (supervisor only), kr and u_r (= kr u_f); updates the state.
    """
    count = samples[0]
    for i in range(q.size):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        si = C[i] * e + de
        if count == 0:
            dsi = 0.0  # no difference yet: s'(0) = 0
        else:
            d = (si - s_prev[i]) / dt
            if count == 1 and difference:
                dsi = d
            else:
                dsi = ds_filtered[i] + alpha * (d - ds_filtered[i])
        s_prev[i] = si
        ds_filtered[i] = dsi
        xs = si * inv_s[i]
        xd = dsi * inv_ds[i]
        if xs != xs or xd != xd:
            return -1
        table = table_one(xs, xd)
        kri = gain[i]
        if supervisor:
            xk = si * inv_sup[i]
            if xk != xk:
                return -1
            kfi = kf_one(xk)
            kf[i] = kfi
            kri = kri * kfi
        s[i] = si
        ds[i] = dsi
        u_eq[i] = kp[i] * e + kd[i] * de
        u_f[i] = -table
        kr[i] = kri
        u_r[i] = kri * -table
    samples[0] = count + 1
    return 0


@control_law(sources=[fuzzy_kernel])
def adaptive_fsmc_law(
    q, v, qd, vd, kp, kd, C, _gain, _inv_s, _inv_ds, _inv_sup, alpha, dt, _difference,
    tau, s_prev, ds_filtered, samples, s, ds, u_eq, u_f, kf, kr, u_r,
):  # fmt: skip
    """The paper's FSMC: tau = u_eq - kr u_f with kr = k kf (supervisor)."""
    if surface_and_table(
        q, v, qd, vd, kp, kd, C, _gain, _inv_s, _inv_ds, _inv_sup, alpha, dt, _difference,
        s_prev, ds_filtered, samples, s, ds, u_eq, u_f, kf, kr, u_r, True,
    ) < 0:  # fmt: skip
        return 2
    for i in range(q.size):
        tau[i] = u_eq[i] - u_r[i]
    return 0


@control_law(sources=[fuzzy_kernel])
def fuzzy_smc_law(
    q, v, qd, vd, kp, kd, C, _gain, _inv_s, _inv_ds, alpha, dt, _difference,
    tau, s_prev, ds_filtered, samples, scratch, s, ds, u_eq, u_f, kr, u_r,
):  # fmt: skip
    """Table 1 with a fixed reaching gain: tau = u_eq - kr u_f (no supervisor)."""
    unused = scratch[0]  # the supervisor's kf and inv_sup, unused here
    if surface_and_table(
        q, v, qd, vd, kp, kd, C, _gain, _inv_s, _inv_ds, unused, alpha, dt, _difference,
        s_prev, ds_filtered, samples, s, ds, u_eq, u_f, unused, kr, u_r, False,
    ) < 0:  # fmt: skip
        return 2
    for i in range(q.size):
        tau[i] = u_eq[i] - u_r[i]
    return 0
