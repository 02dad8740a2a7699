"""The compiled closed loop: any kernel-protocol controller on a compiled plant (numba).

:func:`closed_loop` is :func:`fsmc_pin.sim.simulate.simulate`'s Python loop
written as one numba function: the measured state (plus precomputed noise),
the nominal terms the kernel needs, the controller's step through a
*function pointer* (``numba.types.FunctionType`` of the protocol's fixed
signature), saturation, zero-order hold, RK4 substeps on the plant (ABA plus
friction, the disturbance at the stage times), the divergence test and the
logging into preallocated arrays, operation for operation as the Python
loop does them.

Because the step arrives as a typed function pointer, the loop is compiled
once, with an explicit signature, and loaded from numba's disk cache in
every later process whatever the controller; the step itself is compiled
(and cached) on its own. :func:`loop_function` compiles it on first use,
keyed by the contents of this package's files (:func:`fsmc_pin.jit.cached_njit`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numba
import numpy as np
from numba import types as nt

from ...control.binding import adapter_signature
from ...jit import cached_njit
from ..actuation import actuate_into, lag_into
from ..sensing import SENSE_ROWS, sense_into
from .aba import aba_into, aba_workspace
from .terms import coriolis_into, dyn_workspace, gravity_into, mass_into, world_kinematics

__all__ = ["closed_loop", "loop_function", "loop_signature"]

_jit = numba.njit(cache=True, nogil=True)
# The device steps are written once, in plain Python, for both engines.
_sense = _jit(sense_into)
_actuate = _jit(actuate_into)
_lag = _jit(lag_into)


@_jit
def _friction_into(vel, fv, fc, cscale, has_coulomb, out):
    # H(q') as the Python loop's friction(): F_v q' (+ F_c tanh(q' / scale) or F_c sgn(q')).
    for i in range(vel.size):
        x = vel[i]
        if not has_coulomb:
            out[i] = fv[i] * x
        elif cscale > 0:
            out[i] = fv[i] * x + fc[i] * math.tanh(x / cscale)
        else:
            sg = 1.0 if x > 0 else (-1.0 if x < 0 else (0.0 if x == 0 else x))
            out[i] = fv[i] * x + fc[i] * sg


@_jit
def _wrench_into(pdm, qs, vs, pws, W, row, wjoint, woff, wchain, out):
    # J(q)^T F: F = (f, n) at the frame's origin p, world axes; J_i = (lin, ang) at the
    # world origin (terms.world_kinematics), so tau_i = J_i.lin . f + J_i.ang . (n + p x f).
    world_kinematics(pdm, qs, vs, pws, False)
    oR, op, J = pws[0], pws[1], pws[2]
    p0 = op[wjoint, 0] + oR[wjoint, 0, 0] * woff[0] + oR[wjoint, 0, 1] * woff[1] + oR[
        wjoint, 0, 2] * woff[2]  # fmt: skip
    p1 = op[wjoint, 1] + oR[wjoint, 1, 0] * woff[0] + oR[wjoint, 1, 1] * woff[1] + oR[
        wjoint, 1, 2] * woff[2]  # fmt: skip
    p2 = op[wjoint, 2] + oR[wjoint, 2, 0] * woff[0] + oR[wjoint, 2, 1] * woff[1] + oR[
        wjoint, 2, 2] * woff[2]  # fmt: skip
    f0, f1, f2 = W[row, 0], W[row, 1], W[row, 2]
    n0 = W[row, 3] + p1 * f2 - p2 * f1
    n1 = W[row, 4] + p2 * f0 - p0 * f2
    n2 = W[row, 5] + p0 * f1 - p1 * f0
    for i in range(qs.size):
        out[i] = wchain[i] * (
            J[i, 0] * f0 + J[i, 1] * f1 + J[i, 2] * f2 + J[i, 3] * n0 + J[i, 4] * n1 + J[i, 5] * n2
        )


def closed_loop(
    step, mem, tau_off, sig_off, tau_last, needs,
    dm, nfv, nfc, ncscale,
    mdl, fv, fc, cscale, has_coulomb, limit, sat_on, center, inv_halfwidth, inv_vbound, euclidean,
    n_steps, final, substeps, h, T, QD, VD, AD, has_dist, D, has_noise, NQ, NV,
    theta, v, Q, V, TAU, TAU_CMD, SIG,
    QM, VM, TAU_APP, SP, AP, E, DF, ST, dt, first,
    has_wrench, W, pdm, wjoint, woff, wchain,
):  # fmt: skip
    """The sampling loop of simulate(); returns (status, k). Compiled by :func:`loop_function`.

    status 0: done (k = n_steps); 1: the state diverged after integrating
    sample k (theta, v hold it); 2: the step returned non-zero at sample k
    (the caller reruns in Python, which raises the controller's own error).
    needs: int64 flags (M, N, G, H) of the nominal terms to compute on the
    nominal model ``dm`` with friction ``nfv, nfc, ncscale``. ``mem`` is the
    law's buffer (:class:`~fsmc_pin.control.binding.LawBinding`): the torque at
    ``tau_off``, signal r at ``sig_off[r]``; ``tau_last`` the torque last
    applied (the law's ``tau_prev``: the mean over the last sample), updated
    in place. ``SP, AP, E``, the flags ``DF`` (velocity by difference, filter
    order, latency, delay, lag) and the state ``ST``: the sensing and
    actuation (:class:`~fsmc_pin.sim.devices.Devices`); ``first``: the chunk
    starts the run. QM, VM, TAU_APP: the measured state and the torque at
    each sample. ``has_wrench``: an external wrench ``W`` (force, torque at the
    half RK4 steps) acts at the frame ``woff`` [m] from joint ``wjoint`` of
    the plant's model ``pdm``, moving the joints of ``wchain``.
    """
    n = theta.size
    model_terms = needs[0] != 0 or needs[1] != 0 or needs[2] != 0
    dws = dyn_workspace(n) if model_terms else dyn_workspace(1)
    M = dws[12] if model_terms else np.zeros((n, n))
    N = dws[13] if model_terms else np.zeros((n, n))
    G = dws[14] if model_terms else np.zeros(n)
    H = np.zeros(n)
    tau = np.empty(n)
    qm = np.empty(n)
    vm = np.empty(n)
    ws = aba_workspace(n)
    fr, f0, fm, f1, net = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    a1, a2, a3, a4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    v2, v3, v4 = np.empty(n), np.empty(n), np.empty(n)
    q2, q3, q4 = np.empty(n), np.empty(n), np.empty(n)
    h2 = 0.5 * h
    h6 = h / 6.0
    setp = np.empty(n)
    gap = np.zeros(n)
    ext = np.zeros(n)
    pws = dyn_workspace(n) if has_wrench else dyn_workspace(1)
    vel_diff, order, latency, delay, has_lag = DF[0], DF[1], DF[2], DF[3], DF[4] != 0
    row = SENSE_ROWS + 2 * (latency + 1)  # the actuator's rows of ST
    j = 0  # index into the half-step disturbance grid
    # A chunk runs and integrates n_steps samples; the final one also records the last.
    for k in range(n_steps + (1 if final else 0)):
        # -- controller at t_k on the measured state ---------------------------
        _sense(theta, v, k, NQ, NV, has_noise, SP, vel_diff, order, latency, ST, dt,
               first and k == 0, qm, vm)  # fmt: skip
        if model_terms:
            world_kinematics(dm, qm, vm, dws, needs[1] != 0)
            if needs[0] != 0:
                mass_into(dm, dws, M)
            if needs[1] != 0:
                coriolis_into(dm, dws, N)
            if needs[2] != 0:
                gravity_into(dm, dws, G)
        if needs[3] != 0:
            _friction_into(vm, nfv, nfc, ncscale, True, H)
        status = step(T[k], qm, vm, QD[k], VD[k], AD[k], M, N, G, H, tau_last, mem)
        if status != 0:
            return 2, k
        for r in range(sig_off.size):
            for i in range(n):
                SIG[k, r, i] = mem[sig_off[r] + i]
        # -- actuation (delay, resolution, saturation, rate, lag), logging ------
        for i in range(n):
            TAU_CMD[k, i] = mem[tau_off + i]
        _actuate(TAU_CMD[k], limit, sat_on, AP, delay, ST, row, setp)
        if has_lag:
            _lag(setp, AP, E[0], ST, row, gap, TAU_APP[k], tau_last)
        for i in range(n):
            x = setp[i]
            tau[i] = x
            TAU[k, i] = x
            if not has_lag:
                TAU_APP[k, i] = x
                tau_last[i] = x
            Q[k, i] = theta[i]
            V[k, i] = v[i]
            QM[k, i] = qm[i]
            VM[k, i] = vm[i]
        if k == n_steps:
            break
        # -- RK4 substeps, the disturbance at the stage times -------------------
        for sub in range(substeps):
            for i in range(n):
                t0 = tau[i]
                tm = tau[i]
                t1 = tau[i]
                if has_lag:
                    t0 = tau[i] + gap[i] * E[2 * sub, i]
                    tm = tau[i] + gap[i] * E[2 * sub + 1, i]
                    t1 = tau[i] + gap[i] * E[2 * sub + 2, i]
                if has_dist:
                    f0[i] = t0 - D[j, i]
                    fm[i] = tm - D[j + 1, i]
                    f1[i] = t1 - D[j + 2, i]
                else:
                    f0[i] = t0
                    fm[i] = tm
                    f1[i] = t1
            j += 2
            _friction_into(v, fv, fc, cscale, has_coulomb, fr)
            for i in range(n):
                net[i] = f0[i] - fr[i]
            if has_wrench:
                _wrench_into(pdm, theta, v, pws, W, j - 2, wjoint, woff, wchain, ext)
                for i in range(n):
                    net[i] += ext[i]
            aba_into(mdl, theta, v, net, a1, ws)
            for i in range(n):
                v2[i] = v[i] + h2 * a1[i]
                q2[i] = theta[i] + h2 * v[i]
            _friction_into(v2, fv, fc, cscale, has_coulomb, fr)
            for i in range(n):
                net[i] = fm[i] - fr[i]
            if has_wrench:
                _wrench_into(pdm, q2, v2, pws, W, j - 1, wjoint, woff, wchain, ext)
                for i in range(n):
                    net[i] += ext[i]
            aba_into(mdl, q2, v2, net, a2, ws)
            for i in range(n):
                v3[i] = v[i] + h2 * a2[i]
                q3[i] = theta[i] + h2 * v2[i]
            _friction_into(v3, fv, fc, cscale, has_coulomb, fr)
            for i in range(n):
                net[i] = fm[i] - fr[i]
            if has_wrench:
                _wrench_into(pdm, q3, v3, pws, W, j - 1, wjoint, woff, wchain, ext)
                for i in range(n):
                    net[i] += ext[i]
            aba_into(mdl, q3, v3, net, a3, ws)
            for i in range(n):
                v4[i] = v[i] + h * a3[i]
                q4[i] = theta[i] + h * v3[i]
            _friction_into(v4, fv, fc, cscale, has_coulomb, fr)
            for i in range(n):
                net[i] = f1[i] - fr[i]
            if has_wrench:
                _wrench_into(pdm, q4, v4, pws, W, j, wjoint, woff, wchain, ext)
                for i in range(n):
                    net[i] += ext[i]
            aba_into(mdl, q4, v4, net, a4, ws)
            for i in range(n):
                dq = h6 * (v[i] + 2.0 * (v2[i] + v3[i]) + v4[i])
                theta[i] = theta[i] + dq
                v[i] = v[i] + h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i])
        # -- divergence (NaN fails every comparison, so it is caught too) --------
        for i in range(n):
            if not (abs(v[i]) * inv_vbound[i] <= 1.0):
                return 1, k
            if not (abs(theta[i] - center[i]) * inv_halfwidth[i] <= 1.0):
                return 1, k
            if not euclidean and not math.isfinite(theta[i]):
                return 1, k
    return 0, n_steps


def loop_signature(model_args_type, dyn_args_type):
    """The explicit numba signature of :func:`closed_loop` (model tuple types from numba.typeof)."""
    v1, m2, m3 = nt.float64[::1], nt.float64[:, ::1], nt.float64[:, :, ::1]
    f8, i8, b1 = nt.float64, nt.int64, nt.boolean
    return nt.Tuple((i8, i8))(
        nt.FunctionType(adapter_signature()), v1, i8, nt.int64[::1], v1, nt.int64[::1],
        dyn_args_type, v1, v1, f8,
        model_args_type, v1, v1, f8, b1, v1, b1, v1, v1, v1, b1,
        i8, b1, i8, f8, v1, m2, m2, m2, b1, m2, b1, m2, m2,
        v1, v1, m2, m2, m2, m2, m3,
        m2, m2, m2, m2, m2, m2, nt.int64[::1], m2, f8, b1,
        b1, m2, dyn_args_type, i8, v1, v1,
    )  # fmt: skip


_LOOP = None


def loop_function(model_args_type, dyn_args_type):
    """:func:`closed_loop` compiled with its explicit signature (disk-cached), once per process."""
    global _LOOP
    if _LOOP is None:
        here = Path(__file__).parent
        sources = sorted(here.glob("*.py")) + [
            Path(f.__code__.co_filename) for f in (adapter_signature, sense_into, actuate_into)
        ]
        _LOOP = cached_njit(
            closed_loop, loop_signature(model_args_type, dyn_args_type), sources=sources
        )
    return _LOOP
