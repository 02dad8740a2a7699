"""Classic baselines: PD (model-free), PD + gravity, computed torque."""

from __future__ import annotations

from .base import Controller, as_gain

__all__ = ["PD"]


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
