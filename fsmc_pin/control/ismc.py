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

from .base import Controller, as_gain, state_vector
from .gain_rule import boundary_layer, error_gains, model_based_bound
from .kernel import Kernel, kernel_step
from .smc import switching

__all__ = ["IntegralSMC", "ismc_step"]


@kernel_step
def ismc_step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig):
    """Kernel of :class:`IntegralSMC`.

    Parameters: ``kp, kd, k, phi`` (nv each), then ``use_phi, dt``. State:
    ``integral``, ``s0`` (nv each), ``samples``. Signals: s, a, u_eq, u_r.
    """
    n = q.size
    use_phi = params[4 * n] != 0.0
    dt = params[4 * n + 1]
    first = state[2 * n] == 0
    for i in range(n):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        kde = params[n + i] * e
        if first:
            state[n + i] = de + kde
        sig[0, i] = de + kde + params[i] * state[i] - state[n + i]  # s
        sig[1, i] = ad[i] + params[n + i] * de + params[i] * e  # a
        state[i] = state[i] + dt * e
    for i in range(n):
        ma = 0.0
        nv = 0.0
        for j in range(n):
            ma += M[i, j] * sig[1, j]
            nv += N[i, j] * v[j]
        sig[2, i] = ma + nv + G[i] + H[i]  # u_eq
    for i in range(n):
        s = sig[0, i]
        if use_phi:
            sw = min(max(s / params[3 * n + i], -1.0), 1.0)  # np.clip(s / phi, -1, 1)
            if s != s:
                sw = s
        else:
            sw = 1.0 if s > 0 else (-1.0 if s < 0 else (0.0 if s == 0 else s))  # np.sign
        sig[3, i] = params[2 * n + i] * sw
        tau[i] = sig[2, i] + sig[3, i]
    state[2 * n] += 1.0
    return 0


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
    model_based = True
    #: integral: int_0^t E; s0: E'(0) + kd E(0); samples: calls since reset (0: the first).
    state_names = ("integral", "s0", "samples")

    def __init__(self, robot, kp, kd, k, dt: float = 1e-3, phi=None):
        super().__init__(robot, dt)
        self.robot = robot
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")
        self.k = as_gain(k, self.n, "k")
        self.phi = None if phi is None else as_gain(phi, self.n, "phi")
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.integral = np.zeros(self.n)
        self.s0 = np.zeros(self.n)
        self.samples = 0

    def _compute(self, t, q, v, qd, vd, ad):
        n, rob = self.n, self.robot
        q = state_vector(q, n, "q")
        v = state_vector(v, n, "q'")
        e = state_vector(qd, n, "qd") - q
        de = state_vector(vd, n, "qd'") - v
        kde = self.kd * e
        if self.samples == 0:
            self.s0[:] = de + kde
        s = de + kde + self.kp * self.integral - self.s0
        a = state_vector(ad, n, "qd''") + self.kd * de + self.kp * e
        cfg = rob.configuration(q)  # joint coordinates -> nq configuration (checks q)
        u_eq = (
            rob.mass_matrix(cfg) @ a
            + rob.coriolis_matrix(cfg, v) @ v
            + rob.gravity(cfg)
            + rob.friction_torque(v)
        )
        u_r = self.k * switching(s, self.phi)
        self.integral += self.dt * e
        self.samples += 1
        self.signals["s"][:] = s
        self.signals["a"][:] = a
        self.signals["u_eq"][:] = u_eq
        self.signals["u_r"][:] = u_r
        return u_eq + u_r

    def kernel(self) -> Kernel:
        phi = np.ones(self.n) if self.phi is None else self.phi
        flags = [float(self.phi is not None), self.dt]
        params = np.concatenate([self.kp, self.kd, self.k, phi, flags])
        return Kernel(ismc_step, params, nominal=self.robot, needs="MNGH")

    def params(self) -> dict:
        p = {"dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist(), "k": self.k.tolist()}
        if self.phi is not None:
            p["phi"] = self.phi.tolist()
        return p

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """Parameters from the arm's scales (:class:`~fsmc_pin.control.gain_rule.GainScales`).

        The blind gain rule (docs/tuning.md), with ``w = scales.bandwidth`` [rad/s]:

        * ``kp = w^2``, ``kd = 2 w`` [1/s^2, 1/s]: the nominal design
          critically damped at w (:func:`~fsmc_pin.control.gain_rule.error_gains`);
        * ``K = friction_max + e (gravity_max + coriolis_max)`` [N m], ``e =
          scales.model_error`` (0.15: the nominal model trusted to 15 %,
          friction covered whole;
          :func:`~fsmc_pin.control.gain_rule.model_based_bound`);
        * ``phi = 0.7 K dt / m_min`` [rad/s]: the smc_bl study's boundary
          layer (:func:`~fsmc_pin.control.gain_rule.boundary_layer`).
        """
        kp, kd = error_gains(scales)
        k = model_based_bound(scales)
        return {"kp": kp, "kd": kd, "k": k, "phi": boundary_layer(k, scales)}
