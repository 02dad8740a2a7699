"""Checks of the blind gain rule's gains at the sample time, and against the effort limits.

The rule (:mod:`fsmc_pin.control.gain_rule`) designs continuous-time loops;
the simulator holds each torque over a sample (zero-order hold, the plant
integrated between samples, :mod:`fsmc_pin.sim.simulate`). Frozen at a pose
q, with M(q) constant and the rest of the dynamics constant over a few
samples, each loop decouples into scalar modes whose sampled characteristic
polynomials are closed forms (docs/tuning.md, "Checks at the sample time"):

* *Torque gains* ``M q'' = -Kp q - Kd q'`` with ``Kp = (omega / 2) Kd`` (the
  rule's :func:`~fsmc_pin.control.gain_rule.torque_gains`): one mode per
  eigenvalue nu of ``M(q)^-1 Kd``, ``b = nu dt``, ``a = (omega / 2) dt b``,
  polynomial :func:`zoh_pd_polynomial` ``z^2 - (2 - a/2 - b) z + (1 + a/2 -
  b)``, stable iff ``a/2 < b < 2`` (Jury). Scaling the plant's inverse
  inertia by g scales a and b alike: the gain margin is ``2 / b``. The
  check asks for :data:`GAIN_MARGIN` = 2 (6 dB) at every pose: ``dt max_q
  nu <= 1``, the fast sampled pole ``1 - b`` on the positive real axis.
* *Time-delay control* (:mod:`fsmc_pin.control.tdc`, error gains ``kp =
  omega^2``, ``kd = 2 omega`` on every joint): the measured acceleration of
  sample k is exactly the one commanded at k-1, so the realized acceleration
  follows the desired one through ``u_k = (1 - mu) u_{k-1} + mu a_k``, one
  mode per eigenvalue mu of ``M(q)^-1 Mbar``; polynomial
  :func:`zoh_tdc_polynomial`, stable iff ``2 A / (A + 2 B) < mu < 4 / (2 +
  B)`` with ``A = kp dt^2``, ``B = kd dt`` (:func:`tdc_stable_interval`).
  The upper bound is Youcef-Toumi and Ito's ``mu < 2`` corrected for the
  sample; the lower one is new: an estimate that lags too much
  (``mu`` small) destabilizes the loop closed around it. Checked on plants
  whose M is the model error ``e`` lighter or heavier (``mu / (1 -+ e)``),
  the band the rule's Mbar is designed for; the contraction margin ``1 -
  max |1 - mu|`` on the nominal model is reported too.
* *Gravity's stiffness* (the torque-gain laws that leave gravity, or the
  model error's share of it, to Kp): ``Kp + s dG/dq`` positive definite,
  with a gain margin of 2; it bounds the bandwidth from below.
* *Friction over-compensation* (ctc, slotine_li): on a plant with ``e``
  less viscous friction, ``e F_v`` of negative damping against the law's
  own, at most half of it; a lower bound on the bandwidth too.
* *Resolution*: ``omega dt <= OMEGA_DT_MAX`` for every family.
* *Effort at rest*: a reaching gain k must fit the effort limit at rest:
  ``|G| + k`` for a model-based law (it adds its nominal gravity), ``k``
  for a model-free one (its reaching term holds gravity itself).

The poses (:class:`~fsmc_pin.analysis.gains.probe.ArmProbe`) are the draws
of :func:`~fsmc_pin.analysis.gains.gain_scales` (the same seed), the neutral
pose, and a compass search from the three most extreme draws: the extremes
are at least the sampled ones, still lower estimates of the suprema.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ...control.gain_rule import OMEGA_DT_MAX
from ...control.registry import resolve_controller
from .probe import ArmProbe

__all__ = [
    "GAIN_MARGIN",
    "GainRiskWarning",
    "GainCheck",
    "zoh_pd_polynomial",
    "pd_loop_stable",
    "zoh_tdc_polynomial",
    "tdc_stable_interval",
    "floor_bandwidth",
    "compromise_bandwidth",
    "loop_family",
    "gravity_share",
    "controller_checks",
    "arm_checks",
]

#: Gain margin asked of the sampled torque-gain loop at every pose: 2 (6 dB).
GAIN_MARGIN = 2.0
#: Significant digits a lowered bandwidth is rounded down to.
BANDWIDTH_DIGITS = 2


class GainRiskWarning(UserWarning):
    """A risk of the gain rule's gains on this arm that the rule could not remove."""


@dataclass(frozen=True)
class GainCheck:
    """One check of a gain set: passed when ``value < limit`` (``<=`` for ``resolution``).

    Attributes
    ----------
    name : str
        ``resolution`` (omega dt), ``torque_loop`` (dt max nu), ``tdc_lag``
        and ``tdc_nyquist`` (the sampled TDC loop's two bounds, as a ratio),
        ``tdc_contraction`` (max |1 - mu|), ``effort_at_rest`` and
        ``gravity`` (torque / effort limit) [1].
    passed : bool
        Whether the check holds.
    value, limit : float
        What was measured and the bound it is held to [1].
    message : str
        One line: what was checked, the numbers, the pose and joint.
    controller : str
        The controller spec ('' for a check of the arm itself).
    joint : str or None
        The joint at fault (the largest entry of the worst mode).
    pose : tuple of float or None
        Joint coordinates of the worst pose [rad or m].
    max_bandwidth_hz : float or None
        The largest bandwidth at which the check passes, rounded down to
        2 significant digits [Hz]; None if the bandwidth does not bound it
        from above or no bandwidth makes it pass.
    min_bandwidth_hz : float or None
        The smallest bandwidth at which it passes, rounded up [Hz]; None if
        the bandwidth does not bound it from below.
    hint : str
        What would remove the risk, if the check fails ('' if nothing known).
    """

    name: str
    passed: bool
    value: float
    limit: float
    message: str
    controller: str = ""
    joint: str | None = None
    pose: tuple | None = None
    max_bandwidth_hz: float | None = None
    min_bandwidth_hz: float | None = None
    hint: str = ""

    def as_dict(self) -> dict:
        """JSON-ready."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["pose"] = None if self.pose is None else list(self.pose)
        return out


# -- closed forms ------------------------------------------------------------------


def zoh_pd_polynomial(a: float, b: float) -> np.ndarray:
    """Characteristic polynomial ``[1, c1, c0]`` of ``I q'' = -kp q - kd q'`` sampled with a ZOH.

    ``a = kp dt^2 / I``, ``b = kd dt / I``: the exact ZOH discretization of
    the double integrator, ``x_{k+1} = ([[1, dt], [0, 1]] - [dt^2/(2 I), dt/I]
    [kp, kd]) x_k``, has ``z^2 - (2 - a/2 - b) z + (1 + a/2 - b)``.
    """
    return np.array([1.0, a / 2.0 + b - 2.0, 1.0 + a / 2.0 - b])


def pd_loop_stable(a: float, b: float) -> bool:
    """Jury's test on :func:`zoh_pd_polynomial`: ``a > 0`` and ``a / 2 < b < 2``."""
    return bool(a > 0 and a / 2.0 < b < 2.0)


def zoh_tdc_polynomial(mu: float, a: float, b: float) -> np.ndarray:
    """Characteristic polynomial of one mode of the sampled TDC loop (module docstring).

    ``mu`` an eigenvalue of ``M^-1 Mbar``, ``a = kp dt^2``, ``b = kd dt``:
    ``(z - 1)^2 (z - 1 + mu) + mu z ((a/2 + b) z + a/2 - b)``.
    """
    return np.array(
        [
            1.0,
            mu * (1.0 + a / 2.0 + b) - 3.0,
            3.0 - 2.0 * mu + mu * (a / 2.0 - b),
            mu - 1.0,
        ]
    )


def tdc_stable_interval(a: float, b: float) -> tuple[float, float]:
    """``(2 a / (a + 2 b), 4 / (2 + b))``: the mu of a stable :func:`zoh_tdc_polynomial` (Jury)."""
    return 2.0 * a / (a + 2.0 * b), 4.0 / (2.0 + b)


def floor_bandwidth(hz: float, digits: int = BANDWIDTH_DIGITS, up: bool = False) -> float:
    """``hz`` rounded down (``up``: up) to ``digits`` significant digits (0.1734 -> 0.17)."""
    if not (math.isfinite(hz) and hz > 0):
        return 0.0
    step = 10.0 ** (math.floor(math.log10(hz)) - digits + 1)
    if up:
        return round(math.ceil(hz / step * (1.0 - 1e-12)) * step, 12)
    return round(math.floor(hz / step * (1.0 + 1e-12)) * step, 12)


def _pose_text(pose) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in pose) + "]"


# -- families ------------------------------------------------------------------------

#: Built-in rules by registry name: the loop their gains close, and their reaching gain.
_FAMILIES = {
    "pd": ("torque", None),
    "smc": ("torque", "k"),
    "smc_bl": ("torque", "k"),
    "fsmc": ("torque", "k"),
    "fuzzy_smc": ("torque", "kr"),
    "fsmc_i": ("torque", "k"),
    "sta": ("torque", None),
    "slotine_li": ("torque", None),
    "ctc": ("error", None),
    "ismc": ("error", "k"),
    "tdc": ("tdc", None),
}


def _rule_of(cls) -> str | None:
    """The registry name of the built-in whose ``suggest_params`` ``cls`` uses, or None."""
    func = getattr(getattr(cls, "suggest_params", None), "__func__", None)
    for name in _FAMILIES:
        base = resolve_controller(name).cls
        if func is not None and getattr(base.suggest_params, "__func__", None) is func:
            return name
    return None


def loop_family(cls) -> tuple[str | None, str | None]:
    """``(family, reaching gain name)`` of a controller class by the rule it uses.

    A class whose ``suggest_params`` is a built-in's own (itself, or a
    subclass that inherits it: pd_gravity from pd) gets that built-in's
    checks; any other rule ``(None, None)``: no check of its loop.
    """
    name = _rule_of(cls)
    return (None, None) if name is None else _FAMILIES[name]


def gravity_share(cls, model_error: float) -> float | None:
    """The fraction of gravity a torque-gain law leaves to its Kp, or None (it holds it).

    1 for a law that does not model gravity and has no switching term that
    holds it (pd, and the FSMC family and STA, whose robust terms hold it only
    at a standing error); the model error for the PD with gravity
    compensation (its nominal G is off by that much); None for the SMC family
    (its switching gain covers the model error) and Slotine-Li (it adapts).
    """
    name = _rule_of(cls)
    if name is None or _FAMILIES[name][0] != "torque" or name in ("smc", "smc_bl", "slotine_li"):
        return None
    return float(model_error) if getattr(cls, "model_based", False) else 1.0


def _vector(value, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


def _hz(omega: float) -> float:
    return omega / (2.0 * math.pi)


def _resolution(scales) -> GainCheck:
    x = float(scales.bandwidth_rad_s) * float(scales.dt)
    ok = x <= OMEGA_DT_MAX * (1.0 + 1e-12)
    verb = "resolves" if ok else "does not resolve"
    return GainCheck(
        "resolution",
        ok,
        x,
        OMEGA_DT_MAX,
        f"resolution: omega dt = {x:.3g} {'<=' if ok else '>'} {OMEGA_DT_MAX:g}: the sampled "
        f"loop {verb} the designed error dynamics at dt = {scales.dt:g} s",
        max_bandwidth_hz=floor_bandwidth(_hz(OMEGA_DT_MAX / float(scales.dt))),
    )


def _torque_loop(probe: ArmProbe, scales, params) -> GainCheck:
    """dt max_q nu, nu the eigenvalues of M(q)^-1 Kd: the sampled loop's gain margin is 2 / that."""
    kd = _vector(params["kd"], scales.nv)
    nu, pose, joint = probe.extreme(kd)
    b = nu * float(scales.dt)
    limit = 2.0 / GAIN_MARGIN
    ok = b <= limit
    i = probe.names.index(joint)
    m_ii = float(probe.dyn.M(np.asarray(pose))[i, i])
    margin = 2.0 / b if b > 0 else math.inf
    message = (
        f"sampled torque-gain loop: gain margin {margin:.3g} ({'>=' if ok else '<'} "
        f"{GAIN_MARGIN:g}; below 1 it diverges): dt times the largest eigenvalue of M(q)^-1 Kd "
        f"is {b:.3g} at q = {_pose_text(pose)}, joint '{joint}' (kd = {kd[i]:.3g}, sized for its "
        f"largest sampled inertia {scales.inertia_max[i]:.3g}, there M_ii = {m_ii:.3g})"
    )
    # b is proportional to omega (kd = 2 I_max omega): the margin is met at omega limit / b.
    hz = floor_bandwidth(_hz(float(scales.bandwidth_rad_s)) * limit / b) if b > 0 else None
    return GainCheck("torque_loop", ok, b, limit, message, joint=joint, pose=pose,
                     max_bandwidth_hz=hz)  # fmt: skip


def _gravity_stiffness(probe: ArmProbe, scales, params, share: float) -> GainCheck:
    """Kp against the negative stiffness of the gravity it leaves to Kp (``share`` of G).

    Linearized at a pose, ``M E'' + Kd E' + (Kp + s dG/dq) E = 0`` is stable
    iff ``Kp + s dG/dq`` is positive definite: the largest eigenvalue g of
    ``s Kp^-1/2 (-dG/dq) Kp^-1/2`` below 1. Asked: g <= 1 / GAIN_MARGIN.
    ``Kp = I_max omega^2`` makes g fall as ``1 / omega^2``: the check bounds
    the bandwidth from below.
    """
    kp = _vector(params["kp"], scales.nv)
    g, pose, joint = probe.gravity_stiffness(kp)
    g *= share
    limit = 1.0 / GAIN_MARGIN
    ok = g <= limit
    hz = _hz(float(scales.bandwidth_rad_s))
    need = floor_bandwidth(hz * math.sqrt(g / limit), up=True) if g > 0 else None
    what = "gravity" if share == 1 else f"the {100 * share:g} % of gravity its model misses"
    message = (
        f"gravity stiffness: the negative stiffness of {what} is {g:.3g} of Kp at q = "
        f"{_pose_text(pose)}, joint '{joint}' ({'<=' if ok else '>'} {limit:g}; above 1 the arm "
        "falls away from a pose it is held at)"
    )
    return GainCheck("gravity_stiffness", ok, g, limit, message, joint=joint, pose=pose,
                     min_bandwidth_hz=need)  # fmt: skip


#: Rules whose law cancels the nominal viscous friction with no switching term to spare.
_FRICTION_CANCELLING = ("ctc", "slotine_li")


def _friction_damping(probe: ArmProbe, scales, params, name: str) -> GainCheck | None:
    """The negative damping a law's friction compensation leaves on a plant e less viscous.

    The law adds its nominal ``F_v q'``; on a plant whose viscous friction is
    the model error ``e`` lower that is ``e F_v`` of negative damping, which
    the law's own damping must exceed (continuous time): ``M(q) kd`` for the
    computed torque (``e max_q eig(M^-1 F_v) / kd``), ``KD`` for Slotine-Li
    (``e max F_v / KD``). Asked: at most ``1 / GAIN_MARGIN``. kd grows as
    omega: the check bounds the bandwidth from below. None without viscous
    friction.
    """
    fv = np.asarray(probe.dyn.viscous, dtype=float)
    if not np.any(fv > 0):
        return None
    e, kd = float(scales.model_error), _vector(params["kd"], scales.nv)
    if name == "ctc":
        rate, pose, joint = probe.extreme(fv)
        value = e * rate / float(np.min(kd))
    else:
        ratio = fv / kd
        i = int(np.argmax(ratio))
        value, pose, joint = e * float(ratio[i]), None, probe.names[i]
    limit = 1.0 / GAIN_MARGIN
    ok = value <= limit
    need = floor_bandwidth(_hz(float(scales.bandwidth_rad_s)) * value / limit, up=True)
    where = "" if pose is None else f" at q = {_pose_text(pose)}"
    message = (
        f"friction over-compensation: on a plant with {100 * e:g} % less viscous friction the "
        f"law's compensation leaves a negative damping of {value:.3g} of its own{where}, joint "
        f"'{joint}' ({'<=' if ok else '>'} {limit:g}; above 1 it diverges)"
    )
    return GainCheck("friction_damping", ok, value, limit, message, joint=joint, pose=pose,
                     min_bandwidth_hz=need)  # fmt: skip


def compromise_bandwidth(probe: ArmProbe, scales, params, share: float) -> tuple[float, float]:
    """``(hz, fraction)``: where the most poses pass both the sampled loop and gravity's stiffness.

    For a torque-gain law that does not model gravity, when no bandwidth
    passes both checks at every pose: at pose i the sampled loop passes up
    to ``f b_lim / b_i`` and gravity from ``f (g_i / g_lim)^(1/2)`` (``b``
    grows as omega, ``g`` falls as omega^-2; f the asked bandwidth). The
    largest bandwidth at most f inside the most such intervals, rounded down
    to 2 significant digits, and the fraction of the poses it serves.
    """
    hz0 = _hz(float(scales.bandwidth_rad_s))
    b = float(scales.dt) * probe.pose_values(_vector(params["kd"], scales.nv))
    g = share * probe.pose_values(kp=_vector(params["kp"], scales.nv))
    hi = hz0 * (2.0 / GAIN_MARGIN) / np.maximum(b, 1e-300)
    lo = hz0 * np.sqrt(np.maximum(g, 0.0) * GAIN_MARGIN)

    def served(f):
        return (lo[:, None] <= f * (1 + 1e-12)) & (f <= hi[:, None] * (1 + 1e-12))

    cands = np.unique(np.concatenate([hi, lo, [hz0]]))
    cands = cands[(cands > 0) & (cands <= hz0)]
    count = served(cands).sum(axis=0)
    hz = floor_bandwidth(float(cands[count == count.max()].max()))
    return hz, float(served(np.array([hz])).mean())


def _tdc_checks(probe: ArmProbe, scales, params) -> list[GainCheck]:
    """The sampled TDC loop on plants e lighter and heavier, and the contraction margin.

    The rule's gains are ``kp = omega^2``, ``kd = 2 omega`` on every joint, so
    with ``x = omega dt`` the interval of :func:`tdc_stable_interval` is
    ``(2 x / (x + 4), 2 / (1 + x))``; Mbar does not depend on omega.
    """
    n, dt, e = scales.nv, float(scales.dt), float(scales.model_error)
    mbar = _vector(params["mbar"], n)
    kp, kd = float(np.max(params["kp"])), float(np.max(params["kd"]))
    a, b = kp * dt * dt, kd * dt
    low, high = tdc_stable_interval(a, b)
    mu_min, pose_min, joint_min = probe.extreme(mbar, largest=False)
    mu_max, pose_max, joint_max = probe.extreme(mbar, largest=True)
    m1, m2 = mu_min / (1.0 + e), mu_max / (1.0 - e)
    lag, nyquist = low / m1, m2 / high
    lag_hz = floor_bandwidth(_hz(4.0 * m1 / (2.0 - m1) / dt)) if m1 < 2.0 else None
    nyq_hz = floor_bandwidth(_hz((2.0 / m2 - 1.0) / dt)) if m2 < 2.0 else None
    pct = f"{100 * e:g} %"
    lag_msg = (
        f"sampled TDC loop, lag side: the smallest eigenvalue of M(q)^-1 Mbar is {mu_min:.3g} "
        f"at q = {_pose_text(pose_min)}, joint '{joint_min}' (the estimate converges in dt / mu "
        f"= {dt / mu_min:.3g} s); on a plant {pct} heavier, {m1:.5g}, the loop closed around it "
        f"needs more than 2 kp dt^2 / (kp dt^2 + 2 kd dt) = {low:.5g}"
    )
    nyq_msg = (
        f"sampled TDC loop, sample-rate side: the largest eigenvalue of M(q)^-1 Mbar is "
        f"{mu_max:.4g} at q = {_pose_text(pose_max)}, joint '{joint_max}'; on a plant {pct} "
        f"lighter, {m2:.5g}, the loop needs less than 4 / (2 + kd dt) = {high:.5g}"
    )
    hint = (
        ""
        if nyq_hz
        else "no bandwidth removes it (the bound rises to 2 only as omega -> 0): a smaller Mbar "
        "would (the rule's c, docs/tuning.md)"
    )
    rho = max(abs(1.0 - mu_min), abs(1.0 - mu_max))
    contraction = (
        f"TDC contraction (Youcef-Toumi and Ito): max |1 - mu| over the poses = {rho:.4g} "
        f"{'<' if rho < 1 else '>='} 1, margin {1.0 - rho:.3g}"
    )
    return [
        GainCheck("tdc_lag", lag < 1.0, lag, 1.0, lag_msg, joint=joint_min, pose=pose_min,
                  max_bandwidth_hz=lag_hz),
        GainCheck("tdc_nyquist", nyquist < 1.0, nyquist, 1.0, nyq_msg, joint=joint_max,
                  pose=pose_max, max_bandwidth_hz=nyq_hz, hint=hint),
        GainCheck("tdc_contraction", rho < 1.0, rho, 1.0, contraction),
    ]  # fmt: skip


def _limited(scales) -> np.ndarray:
    eff = scales.effort_limit
    if eff is None:
        return np.zeros(scales.nv, dtype=bool)
    eff = np.asarray(eff, dtype=float)
    return np.isfinite(eff) & (eff > 0)


def _rest_torque(scales, cls, key: str) -> np.ndarray:
    k = _vector(cls.suggest_params(scales)[key], scales.nv)
    if getattr(cls, "model_based", False):
        return k + np.asarray(scales.gravity_max, dtype=float)
    return k


def _fitting_velocity(probe: ArmProbe, scales, cls, key: str):
    """The largest velocity box ``s v`` (s <= 1) at which the rest torque fits, or None.

    ``|N q'|`` is quadratic in the velocity (the same draws scaled: ``s^2``
    times the bound) and ``|H|`` is taken at the box's corner, as
    :func:`~fsmc_pin.analysis.gains.gain_scales` takes them.
    """
    v = np.asarray(scales.velocity_limit, dtype=float)
    lim = _limited(scales)
    eff = np.asarray(scales.effort_limit, dtype=float)

    def fits(s: float) -> bool:
        sc = replace(
            scales,
            velocity_limit=s * v,
            coriolis_max=np.asarray(scales.coriolis_max) * s * s,
            friction_max=np.abs(probe.dyn.H(s * v)),
        )
        return bool(np.all(_rest_torque(sc, cls, key)[lim] <= eff[lim]))

    if not fits(0.0):
        return None
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return [floor_bandwidth(x) for x in lo * v]  # 2 significant digits, rounded down


def _effort_at_rest(probe: ArmProbe, scales, cls, key: str) -> GainCheck:
    rest = _rest_torque(scales, cls, key)
    lim = _limited(scales)
    eff = np.asarray(scales.effort_limit if scales.effort_limit is not None else rest, dtype=float)
    ratio = np.where(lim, rest / np.where(lim, eff, 1.0), 0.0)
    i = int(np.argmax(ratio))
    ok = bool(ratio[i] <= 1.0)
    joint = probe.names[i]
    what = f"|G| + {key}" if getattr(cls, "model_based", False) else key
    v = np.asarray(scales.velocity_limit, dtype=float)
    message = (
        f"effort at rest: {what} = {rest[i]:.3g} on joint '{joint}' "
        f"{'within' if ok else 'exceeds'} its effort limit {eff[i]:.3g} N m or N "
        f"(|G| {scales.gravity_max[i]:.3g}, |H| {scales.friction_max[i]:.3g}, |N q'| "
        f"{scales.coriolis_max[i]:.3g} with velocities in +-{v[i]:.3g} rad/s or m/s)"
    )
    if not lim.any():
        message = f"effort at rest: no joint has an effort limit ({what} up to {rest.max():.3g})"
    hint = ""
    if not ok:
        fit = _fitting_velocity(probe, scales, cls, key)
        if fit is None:
            hint = "no velocity limit brings it within (gravity and Coulomb friction do not fit)"
        else:
            same = all(x == fit[0] for x in fit)
            text = f"{fit[0]:g}" if same else ",".join(f"{x:g}" for x in fit)
            hint = f"--velocity-limit {text} would bring it within (|N q'| falls as v^2)"
    return GainCheck("effort_at_rest", ok, float(ratio[i]), 1.0, message, joint=joint, hint=hint)


def arm_checks(probe: ArmProbe, scales) -> list[GainCheck]:
    """The checks of the arm itself: gravity within the effort limits at the sampled poses."""
    lim = _limited(scales)
    if not lim.any():
        return []
    g = np.asarray(scales.gravity_max, dtype=float)
    eff = np.asarray(scales.effort_limit, dtype=float)
    ratio = np.where(lim, g / np.where(lim, eff, 1.0), 0.0)
    i = int(np.argmax(ratio))
    ok = bool(ratio[i] < 1.0)
    message = (
        f"gravity: max |G| over the sampled poses = {g[i]:.3g} on joint '{probe.names[i]}', "
        f"{'within' if ok else 'beyond'} its effort limit {eff[i]:.3g} N m or N"
        + ("" if ok else ": no controller holds the arm at every sampled pose")
    )
    return [GainCheck("gravity", ok, float(ratio[i]), 1.0, message, joint=probe.names[i])]


def controller_checks(probe: ArmProbe, scales, cls, params: dict, spec: str) -> list[GainCheck]:
    """Every check of one controller's rule gains ``params`` (empty for an unknown rule)."""
    family, key = loop_family(cls)
    if family is None:
        return []
    checks = [_resolution(scales)]
    if family == "torque":
        checks.append(_torque_loop(probe, scales, params))
        share = gravity_share(cls, scales.model_error)
        if share is not None:
            checks.append(_gravity_stiffness(probe, scales, params, share))
    elif family == "tdc":
        checks += _tdc_checks(probe, scales, params)
    if _rule_of(cls) in _FRICTION_CANCELLING:
        check = _friction_damping(probe, scales, params, _rule_of(cls))
        checks += [] if check is None else [check]
    if key is not None and key in params:
        checks.append(_effort_at_rest(probe, scales, cls, key))
    return [replace(c, controller=spec) for c in checks]
