"""Super-twisting sliding-mode control (second-order sliding mode, continuous torque; model-free).

With ``E = qd - q``, ``E' = qd' - q'`` and ``C = kd^-1 kp`` (the paper's
convention, eq. 25, so that ``kp E + kd E' = kd s``):

    s    = E' + C E
    tau  = kp E + kd E' + k1 |s|^(1/2) sgn(s) + z
    z'   = k2 sgn(s)

``sgn(0) = 0``. The torque is continuous in time (the discontinuity sits in
``z'``), and on the arm ``M s' = rho - tau`` with ``rho`` the torque the
controller does not model (gravity, friction, Coriolis, disturbance and
the reference's acceleration): the super-twisting algorithm (Levant 1993)
brings ``s`` and ``s'`` to zero in finite time if ``|rho'|`` is bounded,
and ``z`` then takes over ``rho`` (a constant disturbance torque ``d`` of
the simulator, which opposes the applied torque, gives ``z -> d``).

Sampled at ``dt``, ``z`` is integrated by forward Euler: the torque of
sample k uses ``z_k``, then ``z_{k+1} = z_k + dt k2 sgn(s_k)``. The
sampled STA keeps ``|s| = O(dt^2)``, ``|s'| = O(dt)`` (Levant 1993).

Default gains: Levant's rule ``lambda = 1.5 sqrt(L)``, ``alpha = 1.1 L``
for the unit-gain STA ``s' = -lambda |s|^(1/2) sgn(s) - int alpha sgn(s) +
rho / m`` with ``|rho' / m| <= L / m`` (A. Levant, "Robust exact
differentiation via sliding mode technique", Automatica 34(3), 1998,
379-384; "Higher-order sliding modes, differentiation and output-feedback
control", Int. J. Control 76(9-10), 2003, 924-941). In torque units, for a
joint of inertia m: ``k1 = 1.5 sqrt(m L)``, ``k2 = 1.1 L``.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GainError
from .base import Controller, as_gain
from .gain_rule import model_free_bound, torque_gains
from .kernel import control_law

__all__ = ["SuperTwistingController", "sta_law", "LEVANT_K1", "LEVANT_K2"]

#: Levant's rule (Automatica 1998, IJC 2003): k1 = LEVANT_K1 sqrt(inertia L).
LEVANT_K1 = 1.5
#: Levant's rule: k2 = LEVANT_K2 L.
LEVANT_K2 = 1.1


@control_law
def sta_law(q, v, qd, vd, kp, kd, C, k1, k2, dt, tau, z_next, s, u_eq, u_st, z):
    """The law of :class:`SuperTwistingController` (module docstring)."""
    for i in range(q.size):
        e = qd[i] - q[i]
        de = vd[i] - v[i]
        si = C[i] * e + de
        ueq = kp[i] * e + kd[i] * de
        sg = 1.0 if si > 0 else (-1.0 if si < 0 else (0.0 if si == 0 else si))  # np.sign
        ust = k1[i] * math.sqrt(abs(si)) * sg
        zi = z_next[i]
        s[i] = si
        u_eq[i] = ueq
        u_st[i] = ust
        z[i] = zi
        tau[i] = ueq + ust + zi
        z_next[i] = zi + dt * k2[i] * sg


class SuperTwistingController(Controller):
    """Super-twisting SMC: ``tau = kp E + kd E' + k1 |s|^(1/2) sgn(s) + z``, ``z' = k2 sgn(s)``.

    Model-free (reads the joint count only). The equations, the sampling
    and the default gains (Levant's rule) are in the module docstring.

    Parameters
    ----------
    robot : Robot
        Read for the joint count and names only.
    kp : float or array_like
        Proportional gain [N m/rad or N/m], scalar or one per joint (as the paper's).
    kd : float or array_like
        Derivative gain [N m s/rad or N s/m]; ``C = kp / kd`` [1/s].
    k1 : float or array_like, optional
        Gain of the ``|s|^(1/2) sgn(s)`` term [N m s^0.5/rad^0.5 or N s^0.5/m^0.5];
        default ``1.5 sqrt(inertia L)`` (needs ``L``).
    k2 : float or array_like, optional
        Rate of the integral term ``z' = k2 sgn(s)`` [N m/s or N/s]; default
        ``1.1 L`` (needs ``L``).
    dt : float
        Sample time [s].
    L : float or array_like, optional
        Bound on the rate of change of the torque the controller does not
        model, ``|rho'|`` [N m/s or N/s]; used only for the defaults of ``k1``, ``k2``.
    inertia : float or array_like
        Inertia scale of each joint [kg m^2 or kg] for the default ``k1``
        (the largest ``M_ii`` is the safe choice); 1 is Levant's unit-gain form.

    Notes
    -----
    Signals: ``s``, ``u_eq`` (``kp E + kd E'``), ``u_st`` (``k1 |s|^(1/2)
    sgn(s)``), ``z`` (the value used at that sample). State: ``z_next`` [N m or N].
    """

    name = "sta"
    signal_names = ("s", "u_eq", "u_st", "z")
    signal_units = {"s": "rad/s or m/s", "u_eq": "N m or N", "u_st": "N m or N", "z": "N m or N"}
    law = sta_law
    #: z_next: the integral term [N m or N] the next sample uses.
    state_names = ("z_next",)

    def __init__(self, robot, kp, kd, k1=None, k2=None, dt: float = 1e-3, *, L=None, inertia=1.0):
        super().__init__(robot, dt)
        n = self.n
        self.kp = as_gain(kp, n, "kp")
        self.kd = as_gain(kd, n, "kd")
        self.C = self.kp / self.kd
        if (k1 is None or k2 is None) and L is None:
            missing = "k1" if k1 is None else "k2"
            raise GainError(
                f"gain '{missing}': give it, or 'L' (bound on |rho'| [N m/s]) for Levant's rule"
            )
        self.L = None if L is None else as_gain(L, n, "L")
        self.inertia = as_gain(inertia, n, "inertia")
        if k1 is None:
            k1 = LEVANT_K1 * np.sqrt(self.inertia * self.L)
        if k2 is None:
            k2 = LEVANT_K2 * self.L
        self.k1 = as_gain(k1, n, "k1")
        self.k2 = as_gain(k2, n, "k2")
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.z_next = np.zeros(self.n)

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """Parameters from the arm's scales (:class:`~fsmc_pin.control.gain_rule.GainScales`).

        The blind gain rule (docs/tuning.md), with ``w = scales.bandwidth_rad_s``
        [rad/s], ``m = inertia_max`` and ``D = gravity_max + friction_max +
        coriolis_max`` [N m], what a model-free controller does not model:

        * ``kp = m w^2``, ``kd = 2 m w``: ``m E'' + kd E' + kp E`` critically
          damped at w (:func:`~fsmc_pin.control.gain_rule.torque_gains`);
        * ``L = w D`` [N m/s]: that torque taken to vary at the bandwidth;
        * Levant's rule: ``k1 = 1.5 sqrt(m L)``, ``k2 = 1.1 L``.
        """
        kp, kd = torque_gains(scales)
        m = np.asarray(scales.inertia_max, dtype=float)
        rate = float(scales.bandwidth_rad_s) * model_free_bound(scales)
        return {
            "kp": kp,
            "kd": kd,
            "k1": LEVANT_K1 * np.sqrt(m * rate),
            "k2": LEVANT_K2 * rate,
        }
