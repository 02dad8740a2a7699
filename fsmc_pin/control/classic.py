"""Classic baselines: PD (model-free), PD + gravity, computed torque."""

from __future__ import annotations

from .base import Controller, as_gain
from .fsmc import _state_vector

__all__ = ["PD", "PDGravity", "ComputedTorque"]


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

    def params(self) -> dict:
        return {"dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist()}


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
        q = _state_vector(q, self.n, "q")
        g = self.robot.gravity(self.robot.configuration(q))
        self.signals["g"][:] = g
        return super()._compute(t, q, v, qd, vd, ad) + g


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
        q = _state_vector(q, n, "q")
        v = _state_vector(v, n, "q'")
        e = _state_vector(qd, n, "qd") - q
        de = _state_vector(vd, n, "qd'") - v
        a = _state_vector(ad, n, "qd''") + self.kd * de + self.kp * e
        self.signals["e"][:] = e
        self.signals["de"][:] = de
        self.signals["a"][:] = a
        # RNEA: M a + N q' + G (N q' does not depend on how N is factored), plus H.
        return self.robot.inverse_dynamics(self.robot.configuration(q), v, a)

    def params(self) -> dict:
        return {"dt": self.dt, "kp": self.kp.tolist(), "kd": self.kd.tolist()}
