"""Integral sliding-mode control on a nominal model (model-based; no reaching phase).

V. Utkin and J. Shi, "Integral sliding mode in systems operating under
uncertainty conditions", Proc. 35th IEEE CDC, 1996, 4591-4596; for arms,
J. Shi, H. Liu and N. Bajcinca, "Robust control of robotic manipulators
based on integral sliding mode", Int. J. Control 81(10), 2008, 1537-1548.

The control is a nominal part plus a discontinuous part, ``u = u0 + u1``.
``u0`` is computed torque on the controller's *nominal* model (M, N, G, H
as for ``ctc``), which on a perfect model gives ``q'' = a``:

    a    = qd'' + kd E' + kp E,          E = qd - q
    u0   = M(q) a + N(q, q') q' + G(q) + H(q')

Utkin and Shi's surface ``s = g [x(t) - x(0) - int_0^t (f + B u0) dtau]``
with ``g`` selecting the velocity (and the sign flipped, so that the
switching term enters with ``+k`` as in ``smc``) is, for the arm,
``s = -(q' - q'(0) - int a) = E' - E'(0) + int (kd E' + kp E)``:

    s    = E' + kd E + kp int_0^t E dtau - (E'(0) + kd E(0))
    u1   = K sgn(s)             (or K sat(s / phi) with a boundary layer)
    tau  = u0 + u1

``s(0) = 0`` exactly, so the arm slides from the first sample (no reaching
phase) and, while it slides, its error obeys the nominal design
``E'' + kd E' + kp E = 0`` whatever the matched model error and
disturbance ``Delta``, provided ``K > |M M_plant^-1 Delta|`` (as for the
``smc`` switching gain). ``sgn(0) = 0``.

Sampled at ``dt``: ``int E`` is a left Riemann sum (sample k uses the sum up
to ``t_{k-1}``, then adds ``dt E_k``); ``E(0)``, ``E'(0)`` are those of the
first sample after construction or :meth:`reset`.
"""

from __future__ import annotations

import numpy as np

from .base import Controller, as_gain
from .gain_rule import boundary_layer, error_gains, model_based_bound
from .kernel import control_law

__all__ = ["IntegralSMC", "ismc_law"]


@control_law
def ismc_law(
    q, v, qd, vd, ad, M, N, G, H, kp, kd, k, _phi, _use_phi, dt,
    tau, integral, s0, samples, s, a, u_eq, u_r,
):  # fmt: skip
    """The law of :class:`IntegralSMC` (module docstring)."""
    n = q.size
    first = samples[0] == 0
    for i in range(n):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        kde = kd[i] * e
        if first:
            s0[i] = de + kde
        s[i] = de + kde + kp[i] * integral[i] - s0[i]
        a[i] = ad[i] + kd[i] * de + kp[i] * e
        integral[i] = integral[i] + dt * e
    for i in range(n):
        ma = 0.0
        nv = 0.0
        for j in range(n):
            ma += M[i, j] * a[j]
            nv += N[i, j] * v[j]
        u_eq[i] = ma + nv + G[i] + H[i]
    for i in range(n):
        si = s[i]
        if _use_phi:
            sw = min(max(si / _phi[i], -1.0), 1.0)  # sat(s / phi)
            if si != si:
                sw = si
        else:
            sw = 1.0 if si > 0 else (-1.0 if si < 0 else (0.0 if si == 0 else si))  # sgn
        u_r[i] = k[i] * sw
        tau[i] = u_eq[i] + u_r[i]
    samples[0] += 1.0


class IntegralSMC(Controller):
    """Integral SMC: nominal computed torque plus ``K sgn(s)`` on a surface with ``s(0) = 0``.

    Equations and references: module docstring.

    Parameters
    ----------
    robot : Robot
        The controller's nominal model (M, N, G, H are computed from it).
    kp : float or array_like
        Stiffness of the error dynamics ``E'' + kd E' + kp E = 0`` [1/s^2],
        scalar or one per joint.
    kd : float or array_like
        Damping of the error dynamics [1/s].
    k : float or array_like
        Switching gain K [N m or N] (as for ``smc``).
    dt : float
        Sample time [s].
    phi : float or array_like, optional
        Boundary-layer width [rad/s or m/s]: ``sat(s / phi)`` instead of
        ``sgn(s)``. None (default): the discontinuous ``sgn``.

    Notes
    -----
    Signals: ``s``, ``a`` (the nominal design's acceleration), ``u_eq``
    (``u0``, the model part), ``u_r`` (``u1``). State: ``integral`` (``int E``)
    [rad s or m s], ``s0`` (``E'(0) + kd E(0)``) [rad/s or m/s], ``samples``.
    """

    name = "ismc"
    signal_names = ("s", "a", "u_eq", "u_r")
    signal_units = {
        "s": "rad/s or m/s",
        "a": "rad/s^2 or m/s^2",
        "u_eq": "N m or N",
        "u_r": "N m or N",
    }
    model_based = True
    law = ismc_law
    #: integral: int_0^t E; s0: E'(0) + kd E(0); samples: calls since reset (0: the first).
    state_names = ("integral", "s0", "samples")

    def __init__(self, robot, kp, kd, k, dt: float = 1e-3, phi=None):
        super().__init__(robot, dt)
        self.robot = robot
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")
        self.k = as_gain(k, self.n, "k")
        self.phi = None if phi is None else as_gain(phi, self.n, "phi")
        self._use_phi = self.phi is not None
        self._phi = np.ones(self.n) if self.phi is None else self.phi
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.integral = np.zeros(self.n)
        self.s0 = np.zeros(self.n)
        self.samples = 0

    def params(self) -> dict:
        p = {"dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist(), "k": self.k.tolist()}
        if self.phi is not None:
            p["phi"] = self.phi.tolist()
        return p

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """Parameters from the arm's scales (:class:`~fsmc_pin.control.gain_rule.GainScales`).

        The blind gain rule (docs/tuning.md), with ``w = scales.bandwidth_rad_s`` [rad/s]:

        * ``kp = w^2``, ``kd = 2 w`` [1/s^2, 1/s]: the nominal design
          critically damped at w (:func:`~fsmc_pin.control.gain_rule.error_gains`);
        * ``K = friction_max + e (gravity_max + coriolis_max)`` [N m], ``e =
          scales.model_error`` (0.15: the nominal model trusted to 15 %,
          friction covered whole;
          :func:`~fsmc_pin.control.gain_rule.model_based_bound`);
        * ``phi = max(K / (n w inertia_max), 0.7 K dt / m)`` [rad/s]: the
          layer acting at ``n`` =
          :data:`~fsmc_pin.control.gain_rule.LAYER_RATE_PER_OMEGA` times w,
          never narrower than the sampled loop holds
          (:func:`~fsmc_pin.control.gain_rule.boundary_layer`).
        """
        kp, kd = error_gains(scales)
        k = model_based_bound(scales)
        return {"kp": kp, "kd": kd, "k": k, "phi": boundary_layer(k, scales)}
