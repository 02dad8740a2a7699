"""A user's own controller for fsmc_pin: a nonsingular terminal sliding-mode controller.

Written only against fsmc_pin's public API (``fsmc_pin.control``): it is
not part of the library. It shows the whole plugin contract:

* a :class:`~fsmc_pin.control.Controller` subclass: ``__init__(robot, ...,
  dt)``, ``signal_names`` filled in ``self.signals``, ``_compute``,
  ``params()``; here model-free (it reads only the joint count);
* a compiled kernel: a step function decorated with ``@kernel_step`` and a
  ``kernel()`` method that packs the parameters, so that the compiled
  engine runs it at the built-ins' speed;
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

from fsmc_pin.control import Controller, Kernel, as_gain, kernel_step

__all__ = ["TerminalSMC", "terminal_smc_step"]


@kernel_step
def terminal_smc_step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig):
    """The kernel: the operations of TerminalSMC._compute, on flat parameters.

    params = kp, kd, k, 1/beta, gamma, 1/phi (nv each); signals s, u_r.
    """
    n = q.size
    for i in range(n):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        p = abs(de) ** params[4 * n + i]
        s = e + params[3 * n + i] * (p if de >= 0 else -p)
        sat = min(max(s * params[5 * n + i], -1.0), 1.0)
        u_r = params[2 * n + i] * sat
        sig[0, i] = s
        sig[1, i] = u_r
        tau[i] = params[i] * e + params[n + i] * de + u_r
    return 0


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

    def _compute(self, t, q, v, qd, vd, ad):
        e = np.asarray(qd, dtype=float) - q
        de = np.asarray(vd, dtype=float) - v
        s = e + np.sign(de) * np.abs(de) ** self.gamma / self.beta
        u_r = self.k * np.clip(s / self.phi, -1.0, 1.0)
        self.signals["s"][:] = s
        self.signals["u_r"][:] = u_r
        return self.kp * e + self.kd * de + u_r

    def kernel(self) -> Kernel:
        params = [self.kp, self.kd, self.k, 1.0 / self.beta, self.gamma, 1.0 / self.phi]
        return Kernel(terminal_smc_step, np.concatenate(params))

    def params(self) -> dict:
        names = ("kp", "kd", "k", "beta", "gamma", "phi")
        return {"dt": self.dt, **{n: getattr(self, n).tolist() for n in names}}
