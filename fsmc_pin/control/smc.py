"""Conventional sliding-mode control on a nominal model (the paper's baseline, docs/paper.md U8).

With ``E = qd - q``, ``E' = qd' - q'``, ``C = kd^-1 kp`` and the reference
velocity ``qr' = qd' + C E`` (eq. 19), ``qr'' = qd'' + C E'``:

    s   = C E + E'
    tau = M(q) qr'' + N(q, q') qr' + G(q) + H(q') + K sgn(s),   K = k

where M, N, G and H are those of the controller's *nominal* robot (never the
plant's object: model error is the difference). ``sgn(0) = 0``. The
boundary-layer variant replaces ``sgn(s)`` by ``sat(s / phi)``. The paper
does not print its SMC; this textbook form is the project's assumption
(docs/paper.md, U8).
"""

from __future__ import annotations

import numpy as np

from ..errors import GainError
from .base import Controller, as_gain, state_vector
from .gain_rule import boundary_layer, model_based_bound, torque_gains
from .kernel import Kernel, kernel_step

__all__ = ["SlidingModeController", "BoundaryLayerSMC", "smc_step", "switching"]


def switching(s: np.ndarray, phi) -> np.ndarray:
    """``sgn(s)``, or ``sat(s / phi)`` with a boundary layer ``phi`` (None: none)."""
    if phi is None:
        return np.sign(s)
    return np.clip(s / phi, -1.0, 1.0)


@kernel_step
def smc_step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig):
    """The kernel of both classes (protocol of :mod:`fsmc_pin.control.kernel`).

    Parameters: ``C, k, phi`` (nv each), then ``use_phi``; the operations of
    ``_compute`` in the same order; signals s, u_eq, u_r.
    """
    n = q.size
    use_phi = params[3 * n] != 0.0
    # qr' is kept in tau and qr'' in the u_r row until u_eq is formed (no allocation).
    for i in range(n):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        ce = params[i] * e
        sig[0, i] = ce + de  # s
        tau[i] = vd[i] + ce  # qr', eq. (19)
        sig[2, i] = ad[i] + params[i] * de  # qr''
    for i in range(n):
        mq = 0.0
        nq = 0.0
        for j in range(n):
            mq += M[i, j] * sig[2, j]
            nq += N[i, j] * tau[j]
        sig[1, i] = mq + nq + G[i] + H[i]  # u_eq
    for i in range(n):
        s = sig[0, i]
        if use_phi:
            sw = min(max(s / params[2 * n + i], -1.0), 1.0)  # np.clip(s / phi, -1, 1)
            if s != s:
                sw = s
        else:
            sw = 1.0 if s > 0 else (-1.0 if s < 0 else (0.0 if s == 0 else s))  # np.sign
        sig[2, i] = params[n + i] * sw
        tau[i] = sig[1, i] + sig[2, i]
    return 0


class SlidingModeController(Controller):
    """SMC with the nominal model's equivalent control and a switching term.

    Parameters
    ----------
    robot : Robot
        The controller's nominal model (M, N, G, H are computed from it).
    kp : float or array_like
        Gain [N m/rad or N/m]; with ``kd`` it only sets ``C = kp / kd`` [1/s].
    kd : float or array_like
        Gain [N m s/rad or N s/m].
    k : float or array_like
        Switching gain K [N m or N].
    dt : float
        Sample time [s].
    phi : float or array_like, optional
        Boundary-layer width [rad/s or m/s]: ``sat(s / phi)`` instead of
        ``sgn(s)``. None (default): the discontinuous ``sgn``.

    Notes
    -----
    Signals: ``s``, ``u_eq`` (the model part), ``u_r`` (``K sgn(s)`` or
    ``K sat(s / phi)``).
    """

    name = "smc"
    signal_names = ("s", "u_eq", "u_r")
    model_based = True

    def __init__(self, robot, kp, kd, k, dt: float = 1e-3, phi=None):
        super().__init__(robot, dt)
        self.robot = robot
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")
        self.C = self.kp / self.kd
        self.k = as_gain(k, self.n, "k")
        self.phi = None if phi is None else as_gain(phi, self.n, "phi")

    def _compute(self, t, q, v, qd, vd, ad):
        n, rob = self.n, self.robot
        q = state_vector(q, n, "q")
        v = state_vector(v, n, "q'")
        e = state_vector(qd, n, "qd") - q
        de = state_vector(vd, n, "qd'") - v
        ce = self.C * e
        s = ce + de
        qr_d = state_vector(vd, n, "qd'") + ce  # eq. (19)
        qr_dd = state_vector(ad, n, "qd''") + self.C * de
        cfg = rob.configuration(q)  # joint coordinates -> nq configuration (checks q)
        u_eq = (
            rob.mass_matrix(cfg) @ qr_dd
            + rob.coriolis_matrix(cfg, v) @ qr_d
            + rob.gravity(cfg)
            + rob.friction_torque(v)
        )
        u_r = self.k * switching(s, self.phi)
        self.signals["s"][:] = s
        self.signals["u_eq"][:] = u_eq
        self.signals["u_r"][:] = u_r
        return u_eq + u_r

    def kernel(self) -> Kernel:
        phi = np.ones(self.n) if self.phi is None else self.phi
        params = np.concatenate([self.C, self.k, phi, [float(self.phi is not None)]])
        return Kernel(smc_step, params, nominal=self.robot, needs="MNGH")

    def params(self) -> dict:
        p = {"dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist(), "k": self.k.tolist()}
        if self.phi is not None:
            p["phi"] = self.phi.tolist()
        return p

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """The blind gain rule (docs/tuning.md): torque gains, k = the model-based bound."""
        kp, kd = torque_gains(scales)
        return {"kp": kp, "kd": kd, "k": model_based_bound(scales)}


class BoundaryLayerSMC(SlidingModeController):
    """Boundary-layer SMC: the SMC with ``sat(s / phi)`` instead of ``sgn(s)``.

    Parameters
    ----------
    robot : Robot
        The controller's nominal model.
    kp, kd, k
        As for :class:`SlidingModeController`.
    phi : float or array_like
        Boundary-layer width [rad/s or m/s] (required).
    dt : float
        Sample time [s].
    """

    name = "smc_bl"

    def __init__(self, robot, kp, kd, k, phi, dt: float = 1e-3):
        if phi is None:
            raise GainError("gain 'phi': smc_bl needs a boundary-layer width [rad/s or m/s]")
        super().__init__(robot, kp, kd, k, dt, phi=phi)

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """The SMC's rule plus ``phi = 0.7 k dt / m_min``, m_min the smallest eigenvalue of M."""
        params = super().suggest_params(scales)
        params["phi"] = boundary_layer(params["k"], scales)
        return params
