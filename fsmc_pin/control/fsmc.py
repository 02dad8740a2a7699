"""The paper's adaptive fuzzy sliding-mode controller (Sec. 3, eq. 8-15) and its variant.

With ``E = qd - q`` and ``C = kd^-1 kp`` (eq. 25):

    s     = C E + E'                                   (eq. 13-15)
    u_eq  = kp E + kd E'          (= kd s exactly)     (eq. 9)
    u_f   = -fsmc_table(s / s_scale, s' / ds_scale)    (eq. 12, sign: docs/paper.md E1)
    kr    = k * supervisor_gain(s / s_sup_scale)       (supervisor, kr = k kf)
    tau   = u_eq - kr u_f                              (eq. 8, 10)

so that ``tau = kp E + kd E' + kr * table``: the robust term pushes along
``s`` (``s_i u_fi <= 0`` wherever eq. 27 can hold).

Both controllers are model-free: they read only the joint count from the
robot. What the paper leaves open is a named parameter:

* ``s_scale`` [rad/s or m/s], ``ds_scale`` [rad/s^2 or m/s^2]: divide ``s``
  and ``s'`` before the table (its universe is [-1, 1], beyond it the outer
  sets saturate); ``s_sup_scale`` does the same for the supervisor.
* ``s'`` without the acceleration: a backward difference of ``s`` over the
  sample time, ``(s_k - s_{k-1}) / dt``, through a first-order low-pass of
  cut-off ``ds_cutoff_hz``, discretized exactly for a piecewise-constant
  input: ``y_k = y_{k-1} + a (d_k - y_{k-1})``, ``a = 1 - exp(-2 pi fc dt)``.
  At the first call after construction or :meth:`reset` no difference
  exists: ``s'`` is 0 there. ``ds_init="zero"`` then starts the filter from
  0; ``ds_init="difference"`` sets its state to the first difference (second
  call), which avoids the filter's lag on the first samples.

The defaults come from the tuning study (docs/tuning.md, ``fsmc-pin tune``).
The controller must be called once per sample period ``dt`` (the simulator
does): the difference uses ``dt``, not the spacing of the times it is given.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GainError
from .base import Controller, as_gain
from .gain_rule import LAYER_WIDTH_PER_GAIN, derivative_cutoff_hz, model_free_bound, torque_gains
from .kernel import lazy_law

__all__ = [
    "AdaptiveFSMC",
    "FuzzySMC",
    "S_SCALE_PER_GAIN",
    "DS_SCALE_PER_GAIN",
    "SI_S_SCALE",
    "SI_DS_SCALE",
    "DEFAULT_DS_CUTOFF_HZ",
]

# Defaults, chosen by the tuning study (docs/tuning.md, `fsmc-pin tune`):
# the normalizations are relative to the gains, so that they carry over from
# one arm to another (k differs by 10x between the paper's two arms and no
# single SI value suits both). With u_eq = kd s, s_scale = 0.2 k / kd means
# that the table saturates where the PD part reaches 20 % of the reaching
# gain bound k.
#: s_scale = S_SCALE_PER_GAIN * k / kd [rad/s or m/s] when none is given; the
#: gain rule gives the boundary-layer SMCs the same width per switching gain and kd
#: (gain_rule.LAYER_WIDTH_PER_GAIN), so the same gain on s inside the layer.
S_SCALE_PER_GAIN = LAYER_WIDTH_PER_GAIN
#: ds_scale = DS_SCALE_PER_GAIN * k kp / kd^2 [rad/s^2 or m/s^2] when none is given
#: (large: the s' input of Table 1 stays small, see docs/tuning.md).
DS_SCALE_PER_GAIN = 1000.0
#: The best single SI set of the same study, for callers who want fixed values
#: (worse on the two-link arm: docs/tuning.md).
SI_S_SCALE = 3.0
SI_DS_SCALE = 10000.0
#: Cut-off [Hz] of the low-pass on the backward difference of s (docs/tuning.md).
DEFAULT_DS_CUTOFF_HZ = 50.0

_DS_INIT = ("zero", "difference")


class _FuzzySliding(Controller):
    """Shared part: s, the s' estimate, the normalizations and u_eq."""

    signal_names = ("s", "ds", "u_eq", "u_f", "kr", "u_r")
    signal_units = {
        "s": "rad/s or m/s",
        "ds": "rad/s^2 or m/s^2",
        "u_eq": "N m or N",
        "u_f": "-",
        "kr": "N m or N",
        "u_r": "N m or N",
    }
    #: s_prev: s at the previous sample [rad/s or m/s]; ds_filtered: the filtered s'
    #: [rad/s^2 or m/s^2]; samples: how many samples the controller has run since reset.
    state_names = ("s_prev", "ds_filtered", "samples")

    def __init__(
        self,
        robot,
        kp,
        kd,
        dt: float = 1e-3,
        *,
        reaching_gain=None,
        s_scale=None,
        ds_scale=None,
        s_sup_scale=None,
        ds_cutoff_hz: float | None = DEFAULT_DS_CUTOFF_HZ,
        ds_init: str = "zero",
    ):
        super().__init__(robot, dt)
        n = self.n
        self.kp = as_gain(kp, n, "kp")
        self.kd = as_gain(kd, n, "kd")
        self.C = self.kp / self.kd  # eq. (25): C = kd^-1 kp
        if s_scale is None:
            s_scale = S_SCALE_PER_GAIN * reaching_gain / self.kd
        if ds_scale is None:
            ds_scale = DS_SCALE_PER_GAIN * reaching_gain * self.kp / self.kd**2
        self.s_scale = as_gain(s_scale, n, "s_scale")
        self.ds_scale = as_gain(ds_scale, n, "ds_scale")
        self.s_sup_scale = (
            self.s_scale.copy() if s_sup_scale is None else as_gain(s_sup_scale, n, "s_sup_scale")
        )
        if ds_cutoff_hz is None:
            fc = math.inf
        else:
            try:
                fc = float(ds_cutoff_hz)
            except (TypeError, ValueError):
                raise GainError(
                    f"parameter 'ds_cutoff_hz': {ds_cutoff_hz!r} is not a number"
                ) from None
            if math.isnan(fc) or fc <= 0:
                raise GainError(
                    f"parameter 'ds_cutoff_hz': {fc} must be a positive cut-off [Hz] "
                    "(None or inf: no filter)"
                )
        self.ds_cutoff_hz = fc
        # Exact discretization of 1 / (1 + p / (2 pi fc)) for a held input.
        self.alpha = 1.0 if math.isinf(fc) else -math.expm1(-2.0 * math.pi * fc * self.dt)
        if ds_init not in _DS_INIT:
            raise GainError(
                f"parameter 'ds_init': {ds_init!r} is not one of " + ", ".join(_DS_INIT)
            )
        self.ds_init = ds_init
        self._difference = ds_init == "difference"
        self._inv_s = 1.0 / self.s_scale
        self._inv_ds = 1.0 / self.ds_scale
        self._inv_sup = 1.0 / self.s_sup_scale
        self._gain = np.asarray(reaching_gain, dtype=float) * np.ones(n)
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.s_prev = np.zeros(self.n)
        self.ds_filtered = np.zeros(self.n)
        self.samples = 0

    def _norm_params(self) -> dict:
        return {
            "dt": self.dt,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "s_scale": self.s_scale.tolist(),
            "ds_scale": self.ds_scale.tolist(),
            "s_sup_scale": self.s_sup_scale.tolist(),
            "ds_cutoff_hz": None if math.isinf(self.ds_cutoff_hz) else self.ds_cutoff_hz,
            "ds_init": self.ds_init,
        }


class AdaptiveFSMC(_FuzzySliding):
    """The paper's adaptive fuzzy SMC: Table 1 plus the kr supervisor (model-free).

    ``tau = kp E + kd E' - kr u_f`` with ``u_f = -fsmc_table(s / s_scale,
    s' / ds_scale)`` and ``kr = k * supervisor_gain(s / s_sup_scale)``, so
    ``kr`` ranges over ``[k / 9, 8 k / 9]`` (eq. 28: ``kr_min ~ 0.1 k``).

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
    s_scale : float or array_like, optional
        Normalization of ``s`` for the table [rad/s or m/s]; default
        ``S_SCALE_PER_GAIN * k / kd`` = 0.2 k / kd (tuning study).
    ds_scale : float or array_like, optional
        Normalization of ``s'`` [rad/s^2 or m/s^2]; default
        ``DS_SCALE_PER_GAIN * k kp / kd^2`` = 1000 k kp / kd^2.
    s_sup_scale : float or array_like, optional
        Normalization of ``s`` for the supervisor [rad/s or m/s]; default
        ``s_scale``.
    ds_cutoff_hz : float or None
        Cut-off [Hz] of the low-pass on the backward difference of ``s``;
        None or inf: no filter (tuned default :data:`DEFAULT_DS_CUTOFF_HZ`).
    ds_init : {"zero", "difference"}
        Initial state of that filter (see the module docstring).

    Notes
    -----
    Signals: ``s`` (sliding surface), ``ds`` (its filtered rate), ``u_eq``,
    ``u_f`` (= -table), ``kf`` (supervisor output), ``kr`` (= k kf) and
    ``u_r`` (= kr u_f), each an nv-vector.
    """

    name = "fsmc"
    signal_names = ("s", "ds", "u_eq", "u_f", "kf", "kr", "u_r")
    signal_units = {**_FuzzySliding.signal_units, "kf": "-"}
    law = lazy_law("fsmc_pin.control.fsmc_kernel:adaptive_fsmc_law")

    def __init__(
        self,
        robot,
        kp,
        kd,
        k,
        dt: float = 1e-3,
        *,
        s_scale=None,
        ds_scale=None,
        s_sup_scale=None,
        ds_cutoff_hz: float | None = DEFAULT_DS_CUTOFF_HZ,
        ds_init: str = "zero",
    ):
        k = as_gain(k, getattr(robot, "nv", 0) or np.size(k), "k")
        super().__init__(
            robot,
            kp,
            kd,
            dt,
            reaching_gain=k,
            s_scale=s_scale,
            ds_scale=ds_scale,
            s_sup_scale=s_sup_scale,
            ds_cutoff_hz=ds_cutoff_hz,
            ds_init=ds_init,
        )
        self.k = k

    def params(self) -> dict:
        return {**self._norm_params(), "k": self.k.tolist()}

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """The blind gain rule (docs/tuning.md): torque gains, k = the model-free bound.

        ``ds_cutoff_hz``: the s' filter at :data:`~.gain_rule.DS_CUTOFF_PER_BANDWIDTH`
        times the bandwidth (:func:`~.gain_rule.derivative_cutoff_hz`).
        """
        kp, kd = torque_gains(scales)
        k = model_free_bound(scales)
        return {"kp": kp, "kd": kd, "k": k, "ds_cutoff_hz": derivative_cutoff_hz(scales)}


class FuzzySMC(_FuzzySliding):
    """The FSMC of Table 1 with a fixed reaching gain kr (no supervisor; model-free).

    ``tau = kp E + kd E' + kr * fsmc_table(s / s_scale, s' / ds_scale)``:
    isolates the effect of the supervisor of :class:`AdaptiveFSMC`.

    Parameters
    ----------
    robot : Robot
        Read for the joint count and names only.
    kp : float or array_like
        Proportional gain [N m/rad or N/m], scalar or one per joint.
    kd : float or array_like
        Derivative gain [N m s/rad or N s/m]; ``C = kp / kd`` [1/s].
    kr : float or array_like
        Fixed reaching gain [N m or N].
    dt : float
        Sample time [s].
    s_scale : float or array_like, optional
        Normalization of ``s`` for the table [rad/s or m/s]; default
        ``S_SCALE_PER_GAIN * kr / kd``.
    ds_scale : float or array_like, optional
        Normalization of ``s'`` [rad/s^2 or m/s^2]; default
        ``DS_SCALE_PER_GAIN * kr kp / kd^2``.
    ds_cutoff_hz : float or None
        Cut-off [Hz] of the low-pass on the backward difference of ``s``.
    ds_init : {"zero", "difference"}
        Initial state of that filter (see the module docstring).

    There is no ``s_sup_scale``: no supervisor (that is :class:`AdaptiveFSMC`).
    """

    name = "fuzzy_smc"
    law = lazy_law("fsmc_pin.control.fsmc_kernel:fuzzy_smc_law")

    def scratch_shape(self) -> tuple[int, ...]:
        return (1, self.n)  # stands in for the supervisor's arrays

    def __init__(
        self,
        robot,
        kp,
        kd,
        kr,
        dt: float = 1e-3,
        *,
        s_scale=None,
        ds_scale=None,
        ds_cutoff_hz: float | None = DEFAULT_DS_CUTOFF_HZ,
        ds_init: str = "zero",
    ):
        kr = as_gain(kr, getattr(robot, "nv", 0) or np.size(kr), "kr")
        super().__init__(
            robot,
            kp,
            kd,
            dt,
            reaching_gain=kr,
            s_scale=s_scale,
            ds_scale=ds_scale,
            ds_cutoff_hz=ds_cutoff_hz,
            ds_init=ds_init,
        )
        self.kr = kr

    def params(self) -> dict:
        p = self._norm_params()
        del p["s_sup_scale"]
        return {**p, "kr": self.kr.tolist()}

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """The blind gain rule (docs/tuning.md): torque gains, kr = the model-free bound.

        ``ds_cutoff_hz`` as for :class:`AdaptiveFSMC`.
        """
        kp, kd = torque_gains(scales)
        kr = model_free_bound(scales)
        return {"kp": kp, "kd": kd, "kr": kr, "ds_cutoff_hz": derivative_cutoff_hz(scales)}
