"""A user's own controller for fsmc_pin: a nonsingular terminal sliding-mode controller.

Written only against fsmc_pin's public API (``fsmc_pin.control``): it is
not part of the library. It shows the whole plugin contract:

* a :class:`~fsmc_pin.control.Controller` subclass: ``__init__(robot, ...,
  dt)`` that keeps each argument under its own name, ``signal_names`` (and
  their units); here model-free (it reads only the joint count);
* its law, written once: a function decorated with ``@control_law`` whose
  arguments are named (the protocol's inputs, the controller's attributes,
  its signals and ``tau``), run compiled by both engines at the built-ins'
  speed; ``params()`` comes from the constructor;
* usable from a scenario (``controller = "terminal_smc.py:TerminalSMC"``),
  on the command line (``fsmc-pin run SCENARIO --controller
  terminal_smc.py:TerminalSMC``) and, once this folder is pip-installed,
  by its entry-point name ``terminal_smc``.

The law. With E = qd - q and sig(x)^g = |x|^g sgn(x), the nonsingular
terminal sliding surface (Feng, Yu and Man, Automatica 38, 2002) is

    s = E + (1 / beta) sig(E')^gamma,        1 < gamma < 2,

on which E reaches 0 in finite time, and, without a model,

    tau = kp E + kd E' + k sat(s / phi).

The terminal surface never needs a negative power of E (hence
"nonsingular"); the boundary layer phi keeps the torque continuous.
"""

from __future__ import annotations

import numpy as np

from fsmc_pin.control import Controller, as_gain, control_law

__all__ = ["TerminalSMC", "terminal_smc_law"]


@control_law
def terminal_smc_law(q, v, qd, vd, kp, kd, k, beta, gamma, phi, tau, s, u_r):
    """The law, run compiled by both engines (plain Python with engine="debug")."""
    for i in range(q.size):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        p = abs(de) ** gamma[i]
        s[i] = e + (p if de >= 0 else -p) / beta[i]
        u_r[i] = k[i] * min(max(s[i] / phi[i], -1.0), 1.0)
        tau[i] = kp[i] * e + kd[i] * de + u_r[i]


class TerminalSMC(Controller):
    """Nonsingular terminal SMC, model-free: tau = kp E + kd E' + k sat(s / phi).

    Parameters
    ----------
    robot : Robot
        Read for the joint count and names only.
    kp : float or array_like
        Proportional gain [N m/rad or N/m].
    kd : float or array_like
        Derivative gain [N m s/rad or N s/m].
    k : float or array_like
        Robust (switching) gain [N m or N].
    beta : float or array_like
        Surface gain of the E' term [(rad/s)^gamma / rad]: larger weighs E more.
    gamma : float or array_like
        Power of the E' term, strictly between 1 and 2 [-].
    phi : float or array_like
        Boundary-layer width of s [rad].
    dt : float
        Sample time [s].
    """

    name = "terminal_smc"
    signal_names = ("s", "u_r")
    signal_units = {"s": "rad", "u_r": "N m"}
    law = terminal_smc_law

    def __init__(self, robot, kp=55.0, kd=22.0, k=50.0, beta=10.0, gamma=5 / 3, phi=0.05, dt=1e-3):
        super().__init__(robot, dt)
        n = self.n
        self.kp = as_gain(kp, n, "kp")
        self.kd = as_gain(kd, n, "kd")
        self.k = as_gain(k, n, "k")
        self.beta = as_gain(beta, n, "beta")
        self.gamma = as_gain(gamma, n, "gamma")
        if np.any(self.gamma <= 1) or np.any(self.gamma >= 2):
            raise ValueError(f"gain 'gamma': {self.gamma.tolist()} must be in (1, 2)")
        self.phi = as_gain(phi, n, "phi")
