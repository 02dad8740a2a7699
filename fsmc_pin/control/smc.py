"""Conventional sliding-mode control on a nominal model (the paper's baseline, errata sec. 4).

With ``E = qd - q``, ``E' = qd' - q'``, ``C = kd^-1 kp`` and the reference
velocity ``qr' = qd' + C E`` (eq. 19), ``qr'' = qd'' + C E'``:

    s   = C E + E'
    tau = M(q) qr'' + N(q, q') qr' + G(q) + H(q') + K sgn(s),   K = k

where M, N, G and H are those of the controller's *nominal* robot (never the
plant's object: model error is the difference). ``sgn(0) = 0``. The
boundary-layer variant replaces ``sgn(s)`` by ``sat(s / phi)``. The paper
does not print its SMC; this textbook form is the errata's assumption.
"""

from __future__ import annotations

import numpy as np

from ..errors import GainError
from .base import Controller, as_gain
from .fsmc import _state_vector

__all__ = ["SlidingModeController", "BoundaryLayerSMC"]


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

    def _switch(self, s: np.ndarray) -> np.ndarray:
        if self.phi is None:
            return np.sign(s)
        return np.clip(s / self.phi, -1.0, 1.0)

    def _compute(self, t, q, v, qd, vd, ad):
        n, rob = self.n, self.robot
        q = _state_vector(q, n, "q")
        v = _state_vector(v, n, "q'")
        e = _state_vector(qd, n, "qd") - q
        de = _state_vector(vd, n, "qd'") - v
        ce = self.C * e
        s = ce + de
        qr_d = _state_vector(vd, n, "qd'") + ce  # eq. (19)
        qr_dd = _state_vector(ad, n, "qd''") + self.C * de
        cfg = rob.configuration(q)  # joint coordinates -> nq configuration (checks q)
        u_eq = (
            rob.mass_matrix(cfg) @ qr_dd
            + rob.coriolis_matrix(cfg, v) @ qr_d
            + rob.gravity(cfg)
            + rob.friction_torque(v)
        )
        u_r = self.k * self._switch(s)
        self.signals["s"][:] = s
        self.signals["u_eq"][:] = u_eq
        self.signals["u_r"][:] = u_r
        return u_eq + u_r

    def params(self) -> dict:
        p = {"dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist(), "k": self.k.tolist()}
        if self.phi is not None:
            p["phi"] = self.phi.tolist()
        return p


class BoundaryLayerSMC(SlidingModeController):
    """:class:`SlidingModeController` with ``sat(s / phi)``; ``phi`` [rad/s or m/s] is required."""

    name = "smc_bl"

    def __init__(self, robot, kp, kd, k, phi, dt: float = 1e-3):
        if phi is None:
            raise GainError("gain 'phi': smc_bl needs a boundary-layer width [rad/s or m/s]")
        super().__init__(robot, kp, kd, k, dt, phi=phi)
