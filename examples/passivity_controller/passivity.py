"""A user's own model-based controller with state: passivity-based control with integral action.

Written only against fsmc_pin's public API (``fsmc_pin.control``): it is
not part of the library. Beside ``examples/own_controller/`` (model-free,
no state) it shows the rest of the plugin contract:

* a *model-based* controller: ``model_based = True`` and the constructor
  keeps its ``robot`` as ``self.robot``, the controller's own nominal
  model; the law names the protocol's ``M, N, G, H``, which the engine
  computes on ``self.robot`` (never on the plant) at the measured (q, q');
* *state*: ``state_names = ("z",)``, an array the law reads and updates in
  place, cleared by ``reset()``, read and set by ``get_state()`` /
  ``set_state()``;
* a work array (``scratch_shape()``), so that no sample allocates;
* a blind gain rule, ``suggest_params(scales)``, so that it runs on any arm
  (``fsmc-pin gains ROBOT --controller passivity.py:PassivityPI``).

The law. The passivity-based controller of Slotine and Li (J.-J. E.
Slotine and W. Li, "On the adaptive control of robot manipulators",
Int. J. Robotics Research 6(3), 1987), in its non-adaptive form (the
nominal model's terms in place of the estimate), with an integral of the
error in the reference velocity: the integral form of the sliding surface,
s = (d/dt + l)^2 int E for lam = 2 l, lam_i = l^2 (Slotine and Li,
*Applied Nonlinear Control*, Prentice Hall 1991, ch. 7; robot arms: ch. 9;
passivity-based control in general: R. Ortega, A. Loria, P. J. Nicklasson
and H. Sira-Ramirez, *Passivity-based Control of Euler-Lagrange Systems*,
Springer 1998). With E = qd - q and z = int E (clamped, |z_i| <= z_max_i):

    v_r  = qd' + lam E + lam_i z             reference velocity
    a_r  = qd'' + lam E' + lam_i z'          its derivative (z' = E, 0 at the clamp)
    s    = v_r - q' = E' + lam E + lam_i z
    tau  = M(q) a_r + N(q, q') v_r + G(q) + H(q') + kd s

M, N (the Coriolis matrix, M' - 2N skew), G and H (friction) are the
nominal model's. On a perfect model the loop is M s' + (N + kd) s = 0: s
decays (V = s^T M s / 2 gives V' = -s^T kd s, by the skew symmetry), and
on s = 0 the error obeys E'' + lam E' + lam_i E = 0. A constant torque the
model misses, Delta (a wrong gravity, a friction offset: the plant needs
tau + Delta), is taken up by z: at rest no error remains, where the law
without integral (z_max = 0) holds E = Delta / (kd lam).
The clamp z_max bounds the integral's torque ``kd lam_i z`` (anti-windup),
so it can cancel a Delta up to about ``kd lam_i z_max``.

Sampled at dt: sample k uses z from the samples before it, then steps it,
z <- clamp(z + dt E) (explicit Euler, as for the built-in ``ismc``); its
a_r takes for z' that step's own rate, (clamp(z + dt E) - z) / dt: E while
z is inside its clamp, 0 where the clamp holds it, continuous in z.
"""

from __future__ import annotations

import numpy as np

from fsmc_pin.control import Controller, as_gain, control_law

__all__ = ["PassivityPI", "passivity_pi_law"]


@control_law
def passivity_pi_law(
    q, v, qd, vd, ad, M, N, G, H, lam, lam_i, kd, z_max, dt, tau, scratch, s, u_i, z
):  # fmt: skip
    """The law of :class:`PassivityPI` (module docstring), run compiled by both engines."""
    n = q.size
    vr, ar, zv, za, zn = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    for i in range(n):
        e = qd[i] - q[i]
        zn[i] = min(max(z[i] + dt * e, -z_max[i]), z_max[i])  # this sample's Euler step
        zv[i] = lam_i[i] * z[i]
        za[i] = lam_i[i] * (zn[i] - z[i]) / dt  # z' = E, 0 where the clamp holds z
        vr[i] = vd[i] + lam[i] * e + zv[i]
        ar[i] = ad[i] + lam[i] * (vd[i] - v[i]) + za[i]
        s[i] = vr[i] - v[i]
    for i in range(n):
        total = G[i] + H[i] + kd[i] * s[i]
        part = kd[i] * zv[i]  # the torque the integral terms give
        for j in range(n):
            total += M[i, j] * ar[j] + N[i, j] * vr[j]
            part += M[i, j] * za[j] + N[i, j] * zv[j]
        tau[i] = total
        u_i[i] = part
    for i in range(n):
        z[i] = zn[i]


class PassivityPI(Controller):
    """Passivity-based (Slotine-Li) control with integral action, model-based.

    ``tau = M a_r + N v_r + G + H + kd s`` with ``v_r = qd' + lam E + lam_i
    int E`` (module docstring). The defaults are the blind gain rule's
    values (:meth:`suggest_params`) on the paper's two-link arm
    (``two_link_payload``) at 3 Hz, rounded.

    Parameters
    ----------
    robot : Robot
        The nominal model (kept as ``self.robot``): M, N, G, H come from it.
    lam : float or array_like
        Slope of the error in the reference velocity [1/s], > 0.
    lam_i : float or array_like
        Weight of the error's integral in the reference velocity [1/s^2], > 0.
    kd : float or array_like
        Damping on s [N m s/rad or N s/m], > 0.
    z_max : float or array_like
        Clamp of the integral, |z_i| <= z_max_i [rad s or m s], >= 0 (0: no
        integral on that joint, the non-adaptive Slotine-Li law).
    dt : float
        Sample time [s]: the integral's Euler step.

    Notes
    -----
    Signals: ``s`` [rad/s or m/s]; ``u_i`` [N m or N], the part of tau the
    integral terms give, ``M lam_i z' + N lam_i z + kd lam_i z``. State:
    ``z``, the clamped integral of E [rad s or m s].
    """

    name = "passivity_pi"
    model_based = True
    signal_names = ("s", "u_i")
    signal_units = {"s": "rad/s or m/s", "u_i": "N m or N"}
    state_names = ("z",)
    law = passivity_pi_law

    def __init__(
        self,
        robot,
        lam=18.85,
        lam_i=88.83,
        kd=(184.7, 35.81),
        z_max=(0.003078, 0.005523),
        dt=1e-3,
    ):
        super().__init__(robot, dt)
        self.robot = robot
        n = self.n
        self.lam = as_gain(lam, n, "lam")
        self.lam_i = as_gain(lam_i, n, "lam_i")
        self.kd = as_gain(kd, n, "kd")
        self.z_max = as_gain(z_max, n, "z_max", allow_zero=True)
        self.reset()

    def reset(self) -> None:
        """Clear the integral, the signals and the last torque."""
        super().reset()
        self.z = np.zeros(self.n)

    def scratch_shape(self) -> tuple[int, ...]:
        """Five work rows for the law: v_r, a_r, lam_i z, lam_i z' and the next z."""
        return (5, self.n)

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """Parameters from the arm's scales alone (the blind gain rule, docs/tuning.md).

        With ``w = scales.bandwidth_rad_s`` [rad/s] (omega, not Hz):

        * ``lam = w`` [1/s] and ``kd = 2 inertia_max w`` [N m s/rad]: the
          rule's values for the built-in ``slotine_li`` (its torque gains);
        * ``lam_i = w^2 / 4`` [1/s^2]: ``E'' + lam E' + lam_i E`` critically
          damped, a double pole at ``-w / 2`` (``s = (d/dt + w/2)^2 int E``);
        * ``z_max = B / (kd lam_i)`` [rad s] with ``B = friction_max +
          model_error (gravity_max + coriolis_max)`` [N m], the rule's
          bound on what a model-based controller does not model: the
          integral's torque ``kd lam_i z`` can reach B and no more.
        """
        w = float(scales.bandwidth_rad_s)
        inertia = np.asarray(scales.inertia_max, dtype=float)
        e = float(scales.model_error)
        bound = np.asarray(scales.friction_max, dtype=float) + e * (
            np.asarray(scales.gravity_max, dtype=float)
            + np.asarray(scales.coriolis_max, dtype=float)
        )
        lam, lam_i, kd = w, w * w / 4.0, 2.0 * inertia * w
        return {
            "lam": lam,
            "lam_i": lam_i,
            "kd": kd.tolist(),
            "z_max": (bound / (kd * lam_i)).tolist(),
        }
