"""Classic baselines: PD (model-free), PD + gravity, computed torque; with their kernels.

Each kernel (the protocol of :mod:`fsmc_pin.control.kernel`) performs the
operations of its class's ``_compute`` in the same order. Parameters:
``kp, kd`` (nv each); no state.
"""

from __future__ import annotations

import numpy as np

from .base import Controller, as_gain, state_vector
from .gain_rule import error_gains, torque_gains
from .kernel import Kernel, kernel_step

__all__ = ["PD", "PDGravity", "ComputedTorque", "pd_step", "pd_gravity_step", "ctc_step"]


@kernel_step
def pd_step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig):
    """tau = kp E + kd E'; signals e, de."""
    n = q.size
    for i in range(n):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        sig[0, i] = e
        sig[1, i] = de
        tau[i] = params[i] * e + params[n + i] * de
    return 0


@kernel_step
def pd_gravity_step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig):
    """tau = kp E + kd E' + G(q) of the nominal model; signals e, de, g."""
    n = q.size
    for i in range(n):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        sig[0, i] = e
        sig[1, i] = de
        sig[2, i] = G[i]
        tau[i] = (params[i] * e + params[n + i] * de) + G[i]
    return 0


@kernel_step
def ctc_step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig):
    """tau = M a + N q' + G + H with a = qd'' + kd E' + kp E; signals e, de, a."""
    n = q.size
    for i in range(n):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        sig[0, i] = e
        sig[1, i] = de
        sig[2, i] = ad[i] + params[n + i] * de + params[i] * e
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * sig[2, j] + N[i, j] * v[j]
        tau[i] = acc + G[i] + H[i]
    return 0


class PD(Controller):
    """tau = kp E + kd E', with E = qd - q (model-free).

    Parameters
    ----------
    robot : Robot
        Read for the joint count only.
    kp : float or array_like
        Proportional gain [N m/rad or N/m], scalar or one per joint.
    kd : float or array_like
        Derivative gain [N m s/rad or N s/m].
    dt : float
        Sample time [s].
    """

    name = "pd"
    signal_names = ("e", "de")

    def __init__(self, robot, kp, kd, dt: float = 1e-3):
        super().__init__(robot, dt)
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")

    def _compute(self, t, q, v, qd, vd, ad):
        e = qd - q
        de = vd - v
        self.signals["e"][:] = e
        self.signals["de"][:] = de
        return self.kp * e + self.kd * de

    def kernel(self) -> Kernel:
        return Kernel(pd_step, np.concatenate([self.kp, self.kd]))

    def params(self) -> dict:
        return {"dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist()}

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """The blind gain rule (docs/tuning.md): torque gains at the bandwidth, ``kp, kd``."""
        kp, kd = torque_gains(scales)
        return {"kp": kp, "kd": kd}


class PDGravity(PD):
    """tau = kp E + kd E' + G(q), G from the nominal model (gravity compensation).

    Parameters
    ----------
    robot : Robot
        The controller's nominal model (only its gravity vector is used).
    kp, kd, dt
        As for :class:`PD`.
    """

    name = "pd_gravity"
    signal_names = ("e", "de", "g")
    model_based = True

    def __init__(self, robot, kp, kd, dt: float = 1e-3):
        super().__init__(robot, kp, kd, dt)
        self.robot = robot

    def _compute(self, t, q, v, qd, vd, ad):
        q = state_vector(q, self.n, "q")
        g = self.robot.gravity(self.robot.configuration(q))
        self.signals["g"][:] = g
        return super()._compute(t, q, v, qd, vd, ad) + g

    def kernel(self) -> Kernel:
        params = np.concatenate([self.kp, self.kd])
        return Kernel(pd_gravity_step, params, nominal=self.robot, needs="G")


class ComputedTorque(Controller):
    """Computed torque on the nominal model: tau = M(q) a + N(q, q') q' + G(q) + H(q').

    ``a = qd'' + kd E' + kp E``, so on a perfect model the error obeys
    ``E'' + kd E' + kp E = 0``.

    Parameters
    ----------
    robot : Robot
        The controller's nominal model.
    kp : float or array_like
        Stiffness of the error dynamics [1/s^2], scalar or one per joint.
    kd : float or array_like
        Damping of the error dynamics [1/s].
    dt : float
        Sample time [s].
    """

    name = "ctc"
    signal_names = ("e", "de", "a")
    model_based = True

    def __init__(self, robot, kp, kd, dt: float = 1e-3):
        super().__init__(robot, dt)
        self.robot = robot
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")

    def _compute(self, t, q, v, qd, vd, ad):
        n = self.n
        q = state_vector(q, n, "q")
        v = state_vector(v, n, "q'")
        e = state_vector(qd, n, "qd") - q
        de = state_vector(vd, n, "qd'") - v
        a = state_vector(ad, n, "qd''") + self.kd * de + self.kp * e
        self.signals["e"][:] = e
        self.signals["de"][:] = de
        self.signals["a"][:] = a
        # RNEA: M a + N q' + G (N q' does not depend on how N is factored), plus H.
        return self.robot.inverse_dynamics(self.robot.configuration(q), v, a)

    def kernel(self) -> Kernel:
        params = np.concatenate([self.kp, self.kd])
        return Kernel(ctc_step, params, nominal=self.robot, needs="MNGH")

    def params(self) -> dict:
        return {"dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist()}

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """The blind gain rule (docs/tuning.md): error-dynamics gains omega^2, 2 omega."""
        kp, kd = error_gains(scales)
        return {"kp": kp, "kd": kd}
