"""Classic baselines: PD (model-free), PD + gravity, computed torque; one law each.

Each law (the protocol of :mod:`fsmc_pin.control.kernel`) runs in both
engines. Constants ``kp, kd`` (nv each); no state.
"""

from __future__ import annotations

from .base import Controller, as_gain
from .gain_rule import error_gains, torque_gains
from .kernel import control_law

__all__ = ["PD", "PDGravity", "ComputedTorque", "pd_law", "pd_gravity_law", "ctc_law"]


@control_law
def pd_law(q, v, qd, vd, kp, kd, tau, e, de):
    """tau = kp E + kd E'; signals e, de."""
    for i in range(q.size):
        e[i] = qd[i] - q[i]
        de[i] = vd[i] - v[i]
        tau[i] = kp[i] * e[i] + kd[i] * de[i]


@control_law
def pd_gravity_law(q, v, qd, vd, G, kp, kd, tau, e, de, g):
    """tau = kp E + kd E' + G(q) of the nominal model; signals e, de, g."""
    for i in range(q.size):
        e[i] = qd[i] - q[i]
        de[i] = vd[i] - v[i]
        g[i] = G[i]
        tau[i] = (kp[i] * e[i] + kd[i] * de[i]) + G[i]


@control_law
def ctc_law(q, v, qd, vd, ad, M, N, G, H, kp, kd, tau, e, de, a):
    """tau = M a + N q' + G + H with a = qd'' + kd E' + kp E; signals e, de, a."""
    n = q.size
    for i in range(n):
        e[i] = qd[i] - q[i]
        de[i] = vd[i] - v[i]
        a[i] = ad[i] + kd[i] * de[i] + kp[i] * e[i]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * a[j] + N[i, j] * v[j]
        tau[i] = acc + G[i] + H[i]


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
    signal_units = {"e": "rad or m", "de": "rad/s or m/s"}
    law = pd_law

    def __init__(self, robot, kp, kd, dt: float = 1e-3):
        super().__init__(robot, dt)
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")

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
    signal_units = {**PD.signal_units, "g": "N m or N"}
    model_based = True
    law = pd_gravity_law

    def __init__(self, robot, kp, kd, dt: float = 1e-3):
        super().__init__(robot, kp, kd, dt)
        self.robot = robot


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
    signal_units = {**PD.signal_units, "a": "rad/s^2 or m/s^2"}
    model_based = True
    law = ctc_law

    def __init__(self, robot, kp, kd, dt: float = 1e-3):
        super().__init__(robot, dt)
        self.robot = robot
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """The blind gain rule (docs/tuning.md): error-dynamics gains omega^2, 2 omega."""
        kp, kd = error_gains(scales)
        return {"kp": kp, "kd": kd}
