"""The paper's adaptive FSMC with an integral sliding surface (model-free): no gravity offset.

The plain FSMC (:class:`~fsmc_pin.control.fsmc.AdaptiveFSMC`) is PD plus a
bounded robust term: a constant load such as gravity is held only by a
standing error (about 0.13 rad on joint 1 of ``paper_two_link``). The
smallest change that removes it is one integral term, put *in the
surface*, with ``C = kp / kd``, ``Ci = ki / kd``:

    s     = C E + E' + Ci int_0^t E dtau
    u_eq  = kd s = kp E + kd E' + ki int_0^t E dtau
    u_f, kf, kr, tau: exactly as the FSMC's (Table 1 on s / s_scale, s' / ds_scale;
                      kr = k kf(s / s_sup_scale); tau = u_eq - kr u_f)

Why the surface and not only ``u_eq``: (1) the paper's identity
``u_eq = kd s`` (eq. 26) and its Lyapunov argument, written in ``s``, carry
over unchanged; (2) the fuzzy term and its supervisor see the integral, so
they too push against a standing error, where with ``s = C E + E'`` they are
idle once the error is constant; (3) on ``paper_two_link`` (20 s, paper
gains) the mean error of the last 5 s was 0.0025 / 0.0033 rad this way
against 0.0096 / 0.0046 rad with ``ki int E`` added to ``u_eq`` only (and
0.136 / 0.063 rad without an integral).

Default ``ki = kp^2 / (4 kd)`` (:data:`KI_PER_GAIN`): on ``s = 0``, with
``w = int E``, ``w'' + C w' + Ci w = 0`` is then critically damped (double
root ``-C / 2``), whatever the inertia. The implementation shifts the
reference velocity, ``qd' -> qd' + Ci int E``, and runs the FSMC's own
code (Python) or kernel helper (compiled) on it: ``E' + Ci int E`` is what
the FSMC sees as ``E'``, so nothing of the FSMC is copied.

``int E`` is a left Riemann sum: sample k uses the sum up to ``t_{k-1}``,
then adds ``dt E_k``. Anti-windup: none by default, as none is needed on
the paper arms (their effort limits are not reached; the overshoot on
``paper_two_link`` is 0.07 rad after an initial error of 0.5 rad). With
tight effort limits, ``integral_limit`` clamps ``|ki int E|``.
"""

from __future__ import annotations

import numpy as np

from .base import as_gain
from .fsmc import DEFAULT_DS_CUTOFF_HZ, AdaptiveFSMC
from .kernel import lazy_law

__all__ = ["IntegralFSMC", "KI_PER_GAIN"]

#: ki = KI_PER_GAIN kp^2 / kd [N m/(rad s)] when none is given (critically damped surface).
KI_PER_GAIN = 0.25


class IntegralFSMC(AdaptiveFSMC):
    """The paper's adaptive FSMC on the integral surface ``s = C E + E' + (ki / kd) int E``.

    ``tau = kp E + kd E' + ki int E - kr u_f`` (model-free); equations,
    the choice of surface and the default ``ki``: module docstring.

    Parameters
    ----------
    robot : Robot
        Read for the joint count and names only.
    kp : float or array_like
        Proportional gain [N m/rad or N/m], scalar or one per joint (eq. 9).
    kd : float or array_like
        Derivative gain [N m s/rad or N s/m]; ``C = kp / kd`` [1/s].
    k : float or array_like
        Reaching gain bound [N m or N]: ``kr = k kf``.
    dt : float
        Sample time [s].
    ki : float or array_like, optional
        Integral gain [N m/(rad s) or N/(m s)]; ``Ci = ki / kd`` [1/s^2].
        Default ``kp^2 / (4 kd)`` (critically damped surface).
    integral_limit : float or array_like, optional
        Anti-windup: bound on ``|ki int E|`` [N m or N]; None (default): no bound.
    s_scale : float or array_like, optional
        Normalization of ``s`` for the table [rad/s or m/s]; default ``0.2 k / kd``.
    ds_scale : float or array_like, optional
        Normalization of ``s'`` [rad/s^2 or m/s^2]; default ``1000 k kp / kd^2``.
    s_sup_scale : float or array_like, optional
        Normalization of ``s`` for the supervisor [rad/s or m/s]; default ``s_scale``.
    ds_cutoff_hz : float or None
        Cut-off [Hz] of the low-pass on the backward difference of ``s``.
    ds_init : {"zero", "difference"}
        Initial state of that filter [-] (:mod:`fsmc_pin.control.fsmc`).

    Notes
    -----
    Signals: those of ``fsmc`` (``u_eq = kd s`` includes the integral) and
    ``u_i`` (``ki int E``, the part of ``u_eq`` the integral gives). State:
    that of ``fsmc`` and ``integral`` (``int E``) [rad s or m s].
    """

    name = "fsmc_i"
    signal_names = AdaptiveFSMC.signal_names + ("u_i",)
    #: As fsmc's, and integral: the running int_0^t E [rad s or m s].
    state_names = AdaptiveFSMC.state_names + ("integral",)
    signal_units = {**AdaptiveFSMC.signal_units, "u_i": "N m or N"}
    law = lazy_law("fsmc_pin.control.fsmc_i_kernel:integral_fsmc_law")

    def __init__(
        self,
        robot,
        kp,
        kd,
        k,
        dt: float = 1e-3,
        *,
        ki=None,
        integral_limit=None,
        s_scale=None,
        ds_scale=None,
        s_sup_scale=None,
        ds_cutoff_hz: float | None = DEFAULT_DS_CUTOFF_HZ,
        ds_init: str = "zero",
    ):
        super().__init__(
            robot,
            kp,
            kd,
            k,
            dt,
            s_scale=s_scale,
            ds_scale=ds_scale,
            s_sup_scale=s_sup_scale,
            ds_cutoff_hz=ds_cutoff_hz,
            ds_init=ds_init,
        )
        if ki is None:
            ki = KI_PER_GAIN * self.kp**2 / self.kd
        self.ki = as_gain(ki, self.n, "ki")
        self.Ci = self.ki / self.kd
        if integral_limit is None:
            self.integral_limit = None
            self._i_bound = np.full(self.n, np.inf)
        else:
            self.integral_limit = as_gain(integral_limit, self.n, "integral_limit")
            self._i_bound = self.integral_limit / self.ki
        self._use_bound = self.integral_limit is not None
        self._i_bound = np.where(np.isinf(self._i_bound), 0.0, self._i_bound)

    def reset(self) -> None:
        super().reset()
        self.integral = np.zeros(self.n)

    def params(self) -> dict:
        limit = None if self.integral_limit is None else self.integral_limit.tolist()
        return {**super().params(), "ki": self.ki.tolist(), "integral_limit": limit}

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """Parameters from the arm's scales (:class:`~fsmc_pin.control.gain_rule.GainScales`).

        The FSMC's blind gain rule (docs/tuning.md) plus the default ``ki``,
        with ``w = scales.bandwidth_rad_s`` [rad/s] and ``m = inertia_max``:

        * ``kp = m w^2``, ``kd = 2 m w``: ``m E'' + kd E' + kp E`` critically
          damped at w (:func:`~fsmc_pin.control.gain_rule.torque_gains`);
        * ``k = gravity_max + friction_max + coriolis_max`` [N m]: what a
          model-free controller does not model
          (:func:`~fsmc_pin.control.gain_rule.model_free_bound`);
        * ``ki = kp^2 / (4 kd) = m w^3 / 8`` [N m/(rad s)]: the critically
          damped surface (module docstring);
        * ``ds_cutoff_hz``: the s' filter at
          :data:`~fsmc_pin.control.gain_rule.DS_CUTOFF_PER_BANDWIDTH` times
          the bandwidth (:func:`~fsmc_pin.control.gain_rule.derivative_cutoff_hz`).
        """
        params = super().suggest_params(scales)  # kp, kd, k, ds_cutoff_hz
        cutoff = params.pop("ds_cutoff_hz")  # after ki, in the order the tables print
        params["ki"] = KI_PER_GAIN * params["kp"] ** 2 / params["kd"]
        params["ds_cutoff_hz"] = cutoff
        return params
