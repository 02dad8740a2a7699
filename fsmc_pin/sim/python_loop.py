"""The Python engine: the reference closed loop of :func:`~fsmc_pin.sim.simulate.simulate`.

Any controller runs here (it is called once per sample as
``controller(t, q, v, qd, vd, ad)``); the plant is integrated with
``pin.aba`` and ``pin.integrate``. The compiled engine
(:mod:`fsmc_pin.sim.compiled`) performs the same operations in the same
order and is tested against this loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ControllerError, FsmcError, exit_call, plugin_label, user_code_location
from .actuation import actuate_into, lag_into
from .sensing import sense_into

__all__ = ["LoopInputs", "run_python_loop"]


@dataclass
class LoopInputs:
    """Everything the sampling loop reads for one chunk, precomputed by ``simulate``.

    ``n_steps`` samples are run and integrated; with ``final`` one more is
    recorded (the run's last state and the command there). Arrays of the
    plant: friction ``fv, fc`` (nv) and ``cscale`` [m/s or rad/s, 0: sgn],
    ``limit`` (nv, inf: none), ``center``/``inv_halfwidth``
    and ``vbound``/``inv_vbound`` of the divergence test. Grids: ``T``
    (rows of the chunk), ``QD, VD, AD`` (rows, nv), ``D`` the disturbance
    at the half RK4 steps or None, ``NQ, NV`` the noise or None. The
    sensing and actuation (:class:`~fsmc_pin.sim.devices.Devices`, None:
    ideal), their state ``ST`` carried across chunks (updated in place), and
    ``first``: this chunk starts the run. ``W``: the external wrench (force,
    torque, world axes) at the half RK4 steps or None, and ``wrench`` where
    it acts (:func:`~fsmc_pin.sim.events.wrench_frame`).
    """

    n_steps: int
    final: bool
    substeps: int
    h: float
    T: np.ndarray
    QD: np.ndarray
    VD: np.ndarray
    AD: np.ndarray
    D: np.ndarray | None
    NQ: np.ndarray | None
    NV: np.ndarray | None
    fv: np.ndarray
    fc: np.ndarray
    cscale: float
    has_coulomb: bool
    limit: np.ndarray
    sat_on: bool
    center: np.ndarray
    inv_halfwidth: np.ndarray
    vbound: np.ndarray
    inv_vbound: np.ndarray
    euclidean: bool
    dt: float = 0.0
    devices: Any = None
    ST: np.ndarray | None = None
    first: bool = True
    W: np.ndarray | None = None
    wrench: dict | None = None

    def friction(self, vel):
        """H(q') of the plant (Robot._friction without the checks)."""
        if not self.has_coulomb:
            return self.fv * vel
        if self.cscale > 0:
            return self.fv * vel + self.fc * np.tanh(vel / self.cscale)
        return self.fv * vel + self.fc * np.sign(vel)

    def diverged(self, theta, v) -> bool:
        """True if (theta, v) is outside the divergence bounds (NaN included)."""
        return not (
            (np.abs(v) * self.inv_vbound).max() <= 1.0
            and (np.abs(theta - self.center) * self.inv_halfwidth).max() <= 1.0
            and (self.euclidean or np.isfinite(theta).all())
        )


def _wrench(plant, li: LoopInputs, q, row):
    """J(q)^T F of the external wrench at stage ``row`` (Pinocchio's frame Jacobian)."""
    J = pin.computeFrameJacobian(plant.model, plant.data, q, li.wrench["fid"], li.wrench["ref"])
    return J.T @ li.W[row]


def _no_wrench(q, row):
    return 0.0


def _rk4(plant, li: LoopInputs, q, theta, v, tau, j, lag=None):
    """One held sample of ``substeps`` RK4 steps; returns (q, theta, v, next disturbance index).

    ``lag``: None (``tau`` held), else ``(gap, E)``: the torque at stage time
    ``i h / 2`` is ``tau + gap E[i]`` (:mod:`~fsmc_pin.sim.actuation`).
    """
    model, data = plant.model, plant.data
    aba, integrate, friction = pin.aba, pin.integrate, li.friction
    h = li.h
    h2, h6 = 0.5 * h, h / 6.0
    D = li.D
    if li.W is None:
        ext = _no_wrench
    else:
        ext = lambda qs, row: _wrench(plant, li, qs, row)  # noqa: E731
    if lag is not None:
        gap, E = lag
    for sub in range(li.substeps):
        if lag is None:
            t0 = tm = t1 = tau
        else:
            t0, tm, t1 = (tau + gap * E[2 * sub + i] for i in range(3))
        if D is None:
            f0, fm, f1 = t0, tm, t1
        else:
            f0, fm, f1 = t0 - D[j], tm - D[j + 1], t1 - D[j + 2]
        a1 = aba(model, data, q, v, f0 - friction(v) + ext(q, j))
        v2 = v + h2 * a1
        q2 = integrate(model, q, h2 * v)
        a2 = aba(model, data, q2, v2, fm - friction(v2) + ext(q2, j + 1))
        v3 = v + h2 * a2
        q3 = integrate(model, q, h2 * v2)
        a3 = aba(model, data, q3, v3, fm - friction(v3) + ext(q3, j + 1))
        v4 = v + h * a3
        q4 = integrate(model, q, h * v3)
        a4 = aba(model, data, q4, v4, f1 - friction(v4) + ext(q4, j + 2))
        j += 2
        dq = h6 * (v + 2.0 * (v2 + v3) + v4)
        q = integrate(model, q, dq)
        theta = q if li.euclidean else theta + dq
        v = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
    return q, theta, v, j


def _failure(controller, label: str | None, t: float, exc: BaseException) -> ControllerError:
    """The one-line error of the controller's own code raising ``exc`` at time ``t``.

    It names the controller by ``label`` (a scenario's ``[controllers.LABEL]``),
    else by the label its plugin was last built under, else by its ``name``;
    and where in the user's code it happened (``file.py:N``), if it did. A
    ``sys.exit`` is worded as the command line words it: ``controller 'mine'
    (mine.py:7) called sys.exit(0) at t=0.006 s``.
    """
    name = label or plugin_label(exc) or getattr(controller, "name", type(controller).__name__)
    loc = user_code_location(exc)
    where = f" ({loc})" if loc else ""
    if isinstance(exc, SystemExit):
        return ControllerError(f"controller '{name}'{where} called {exit_call(exc)} at t={t:.6g} s")
    return ControllerError(
        f"controller '{name}' failed at t={t:.6g} s: {type(exc).__name__}: {exc}{where}"
    )


def run_python_loop(
    plant, controller, li: LoopInputs, q, theta, v, Q, V, TAU, TAU_CMD, *, label=None,
    QM=None, VM=None, TAU_APP=None,
):  # fmt: skip
    """Run one chunk from the state (q, theta, v), filling the output arrays in place.

    Q, V: the plant's state; QM, VM: what the controller measured; TAU_CMD:
    its command; TAU: the drive's setpoint; TAU_APP: the torque at each
    sample (each (rows, nv); the last three optional). ``label``: the name
    the controller's errors give it (default: see :func:`_failure`).

    Returns
    -------
    k : int or None
        None when the chunk completed, else the sample (of the chunk) after
        which the state diverged (``theta, v`` below hold that state).
    q, theta, v : ndarray
        The state at the end of the chunk (or the diverged one).
    signals : list of (name, ndarray)
        The controller's signals, one row per row of the chunk.
    """
    dev = li.devices
    dev = None if dev is None or dev.ideal else dev
    neg_limit = -li.limit
    sig_names = tuple(getattr(controller, "signal_names", ()))
    sig_bufs = None
    applied = getattr(controller, "tau_applied", None)
    n = theta.size
    qbuf, vbuf, r = np.empty(n), np.empty(n), np.empty(n)
    j = 0  # index into the half-step disturbance grid
    for k in range(li.n_steps + (1 if li.final else 0)):
        if dev is not None:
            first = li.first and k == 0
            sense_into(theta, v, k, li.NQ, li.NV, li.NQ is not None, dev.SP, dev.vel_diff,
                       dev.order, dev.latency, li.ST, li.dt, first, qbuf, vbuf)  # fmt: skip
            qm, vm = qbuf.copy(), vbuf.copy()  # new arrays each sample, as the ideal path gives
        elif li.NQ is None:
            qm, vm = theta, v
        else:
            qm, vm = theta + li.NQ[k], v + li.NV[k]
        try:
            TAU_CMD[k] = controller(li.T[k], qm, vm, li.QD[k], li.VD[k], li.AD[k])
        except FsmcError:
            raise
        except (Exception, SystemExit) as exc:  # the controller's own bug: name it, with the time
            raise _failure(controller, label, li.T[k], exc) from exc
        lag = None
        if dev is not None:
            actuate_into(TAU_CMD[k], li.limit, li.sat_on, dev.AP, dev.delay, li.ST, dev.act_row, r)
            tau = mean = felt = r.copy()  # read only below (copied into the arrays)
            if dev.has_lag:
                gap, felt, mean = np.empty(n), np.empty(n), np.empty(n)
                lag_into(tau, dev.AP, dev.E[0], li.ST, dev.act_row, gap, felt, mean)
                lag = (gap, dev.E)
        elif li.sat_on:
            tau = mean = felt = np.minimum(np.maximum(TAU_CMD[k], neg_limit), li.limit)
        else:
            tau = mean = felt = TAU_CMD[k].copy()
        TAU[k] = tau
        if applied is not None:
            applied[:] = mean
        Q[k], V[k] = theta, v
        if QM is not None:
            QM[k], VM[k], TAU_APP[k] = qm, vm, felt
        if sig_names:
            sig = controller.signals
            if sig_bufs is None:
                sig_bufs = [(nm, np.zeros((li.T.size, *np.shape(sig[nm])))) for nm in sig_names]
            for name, buf in sig_bufs:
                buf[k] = sig[name]
        if k == li.n_steps:
            break  # the last sample records the state and the next command only
        q, theta, v, j = _rk4(plant, li, q, theta, v, tau, j, lag)
        if li.diverged(theta, v):
            return k, q, theta, v, sig_bufs or []
    return None, q, theta, v, sig_bufs or []
