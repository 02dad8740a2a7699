"""Controllers that each break one rule of the contract (fsmc_pin.testing), on purpose.

Each is the kind of mistake a plugin author makes; ``BROKEN`` maps the class
to the rule ``check_controller`` must name. They are written against the
public API only, like a user's plugin.
"""

from __future__ import annotations

import numpy as np

from fsmc_pin.control import Controller, as_gain, control_law


@control_law
def pd_law(q, v, qd, vd, kp, kd, tau):
    for i in range(q.size):
        tau[i] = kp[i] * (qd[i] - q[i]) + kd[i] * (vd[i] - v[i])


class _PD(Controller):
    law = pd_law

    def __init__(self, robot, kp=50.0, kd=20.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")


class NoDefaults(_PD):
    """constructible: a gain without a default and no gain rule to give it."""

    def __init__(self, robot, kp, kd=20.0, dt=1e-3):
        super().__init__(robot, kp, kd, dt)


@control_law
def gravity_pd_law(q, v, qd, vd, G, kp, kd, tau):
    for i in range(q.size):
        tau[i] = kp[i] * (qd[i] - q[i]) + kd[i] * (vd[i] - v[i]) + G[i]


class ForgetsItsModel(_PD):
    """constructible: a model-based law (it names G) whose class never keeps self.robot."""

    model_based = True
    law = gravity_pd_law


class ArrayParams(_PD):
    """params-json: params() hands out the gain arrays themselves."""

    def params(self):
        return {"kp": self.kp, "kd": self.kd, "dt": self.dt}


class ForgetsKd(_PD):
    """params-complete: a hand-written params() that forgot an argument."""

    def params(self):
        return {"kp": self.kp.tolist(), "dt": self.dt}


class StoresScaled(_PD):
    """params-rebuild: stores kp in other units under the argument's name."""

    def __init__(self, robot, kp=50.0, kd=20.0, dt=1e-3):
        super().__init__(robot, kp, kd, dt)
        self.kp = self.kp * 180.0 / np.pi  # "per degree", so params() rebuilds another one


@control_law
def pi_law(q, qd, kp, ki, tau, z):
    for i in range(q.size):
        e = qd[i] - q[i]
        z[i] += 1e-3 * e
        tau[i] = kp[i] * e + ki[i] * z[i]


class _PI(Controller):
    law = pi_law
    state_names = ("z",)

    def __init__(self, robot, kp=50.0, ki=20.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kp = as_gain(kp, self.n, "kp")
        self.ki = as_gain(ki, self.n, "ki")
        self.z = np.zeros(self.n)


class KeepsIntegral(_PI):
    """reset: reset() forgets to clear the integral."""

    def reset(self):
        super().reset()  # ... and leaves self.z as it is


class HiddenFilter(Controller):
    """state-roundtrip: a filter memory kept outside state_names (a Python law)."""

    def __init__(self, robot, kp=50.0, kd=20.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kp, self.kd = as_gain(kp, self.n, "kp"), as_gain(kd, self.n, "kd")
        self._v_filtered = np.zeros(self.n)

    def reset(self):
        super().reset()
        self._v_filtered = np.zeros(self.n)

    def _compute(self, t, q, v, qd, vd, ad):
        self._v_filtered += 0.2 * (v - self._v_filtered)
        return self.kp * (qd - q) + self.kd * (vd - self._v_filtered)


class OneTorque(Controller):
    """torque: one torque for the whole arm (a 1-joint habit)."""

    def __init__(self, robot, kp=50.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kp = kp

    def _compute(self, t, q, v, qd, vd, ad):
        return np.array([self.kp * (qd[0] - q[0])])


@control_law
def pd_law_without_its_signal(q, v, qd, vd, kp, kd, tau, u_p):
    for i in range(q.size):
        tau[i] = kp[i] * (qd[i] - q[i]) + kd[i] * (vd[i] - v[i])  # u_p never written


class SilentSignal(_PD):
    """signals: declares the signal u_p and never writes it."""

    signal_names = ("u_p",)
    law = pd_law_without_its_signal


@control_law
def law_with_a_list(q, qd, kp, tau):
    gains = kp.tolist()  # a Python list of the gains: numba has no ndarray.tolist()
    for i in range(q.size):
        tau[i] = gains[i] * (qd[i] - q[i])


class DoesNotCompile(_PD):
    """law-compiles: a law numba cannot compile."""

    law = law_with_a_list


SCALE = np.ones(1)  # a module global: numba freezes its value when it compiles


@control_law
def law_reading_a_global(q, qd, kp, tau):
    for i in range(q.size):
        tau[i] = SCALE[0] * kp[i] * (qd[i] - q[i])


class GlobalGain(_PD):
    """law-matches-python: the gain lives in a global that the compiled law froze."""

    law = law_reading_a_global

    def __init__(self, robot, kp=50.0, kd=20.0, dt=1e-3):
        super().__init__(robot, kp, kd, dt)
        SCALE[0] += 1.0  # each new controller changes it; the compiled law never sees it


class FeedforwardInCall(_PD):
    """engines-agree: a term added in __call__, which the compiled loop never calls."""

    def __call__(self, t, q, v, qd, vd, ad):
        return super().__call__(t, q, v, qd, vd, ad) + 5.0 * np.sin(t)


#: class -> the rule check_controller names.
BROKEN = {
    NoDefaults: "constructible",
    ForgetsItsModel: "constructible",
    ArrayParams: "params-json",
    ForgetsKd: "params-complete",
    StoresScaled: "params-rebuild",
    KeepsIntegral: "reset",
    HiddenFilter: "state-roundtrip",
    OneTorque: "torque",
    SilentSignal: "signals",
    DoesNotCompile: "law-compiles",
    GlobalGain: "law-matches-python",
    FeedforwardInCall: "engines-agree",
}
