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
from .base import Controller, as_gain
from .gain_rule import boundary_layer, model_based_bound, torque_gains
from .kernel import control_law

__all__ = ["SlidingModeController", "BoundaryLayerSMC", "smc_law"]


@control_law
def smc_law(q, v, qd, vd, ad, M, N, G, H, C, k, _phi, _use_phi, tau, scratch, s, u_eq, u_r):
    """The law of both classes: s = C E + E', tau = u_eq + k sw(s) (module docstring)."""
    n = q.size
    qr_d = scratch[0]
    qr_dd = scratch[1]
    for i in range(n):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        ce = C[i] * e
        s[i] = ce + de
        qr_d[i] = vd[i] + ce  # eq. (19)
        qr_dd[i] = ad[i] + C[i] * de
    for i in range(n):
        mq = 0.0
        nq = 0.0
        for j in range(n):
            mq += M[i, j] * qr_dd[j]
            nq += N[i, j] * qr_d[j]
        u_eq[i] = mq + nq + G[i] + H[i]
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
    signal_units = {"s": "rad/s or m/s", "u_eq": "N m or N", "u_r": "N m or N"}
    model_based = True
    law = smc_law

    def __init__(self, robot, kp, kd, k, dt: float = 1e-3, phi=None):
        super().__init__(robot, dt)
        self.robot = robot
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")
        self.C = self.kp / self.kd
        self.k = as_gain(k, self.n, "k")
        self.phi = None if phi is None else as_gain(phi, self.n, "phi")
        self._use_phi = self.phi is not None
        self._phi = np.ones(self.n) if self.phi is None else self.phi

    def scratch_shape(self) -> tuple[int, ...]:
        return (2, self.n)  # qr' and qr''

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
        """The SMC's rule plus the width of :func:`~.gain_rule.boundary_layer`.

        ``phi = max(k / (n omega inertia_max), 0.7 k dt / m)``: the layer acts
        at ``n`` = :data:`~.gain_rule.LAYER_RATE_PER_OMEGA` times omega, never
        narrower than the sampled loop holds.
        """
        params = super().suggest_params(scales)
        params["phi"] = boundary_layer(params["k"], scales)
        return params
