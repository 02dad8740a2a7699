"""The blind gain rule: any controller's gains from the arm's own scales.

:func:`gain_scales` measures a :class:`~fsmc_pin.control.gain_rule.GainScales`
on a robot with the sampling of ``fsmc-pin check`` (the same joint-limit and
velocity boxes, the same draws for the same seed): the largest and smallest
diagonal inertia, and the largest |G|, |H| and |N q'| per joint.
:func:`suggest_gains` hands it to the controller class's classmethod
``suggest_params(scales)``; the rule itself and the study that chose the
default bandwidth are in docs/tuning.md ("The blind gain rule").
:func:`checked_gains` (``fsmc-pin gains``) runs the rule for several
controllers and checks each gain set at the sample time and against the
effort limits (:mod:`fsmc_pin.analysis.gains.checks`), lowering a
controller's default bandwidth where a check demands it and warning
(:class:`~fsmc_pin.analysis.gains.checks.GainRiskWarning`) of what remains.
"""

from __future__ import annotations

import inspect
import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ...control.gain_rule import DEFAULT_BANDWIDTH_HZ, GainScales
from ...control.registry import available_controllers, resolve_controller
from ...errors import FsmcError, GainError, PluginError, exit_call, user_code_location
from .checks import (
    ArmProbe,
    GainRiskWarning,
    arm_checks,
    compromise_bandwidth,
    controller_checks,
    gravity_share,
)
from .scales import DEFAULT_SAMPLES, gain_scales, searched_coupling

__all__ = ["suggest_gains", "has_gain_rule", "checked_gains", "GainRuleResult", "RuleGains"]


def has_gain_rule(controller) -> bool:
    """Whether the controller (a spec or class) defines ``suggest_params``."""
    cls = resolve_controller(controller).cls if not isinstance(controller, type) else controller
    return callable(getattr(cls, "suggest_params", None))


def _json_value(value, key: str, name: str):
    """A parameter as a float (equal entries) or a list of floats; other values as they are."""
    if value is None or isinstance(value, (bool, str)):
        return value
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GainError(
            f"controller '{name}': suggest_params gave '{key}' = {value!r}, not a number"
        ) from None
    if not np.all(np.isfinite(arr)):
        raise GainError(f"controller '{name}': suggest_params gave a non-finite '{key}' = {value}")
    if arr.ndim == 0:
        return float(arr)
    flat = arr.ravel()
    if flat.size and np.all(flat == flat[0]):
        return float(flat[0])
    return [float(x) for x in flat]


def suggest_gains(
    robot,
    controller,
    *,
    bandwidth: float = DEFAULT_BANDWIDTH_HZ,
    dt: float = 1e-3,
    scales: GainScales | None = None,
    **sampling,
) -> dict:
    """The constructor parameters of ``controller`` for ``robot`` by the blind gain rule.

    Parameters
    ----------
    robot : Robot
        The arm; for a model-based controller also its nominal model.
    controller : str or type
        A controller spec (registry name, ``module:Class``, ``file.py:Class``)
        or a Controller class; it must define the classmethod
        ``suggest_params(scales) -> dict``.
    bandwidth : float
        Closed-loop bandwidth [Hz] (default :data:`DEFAULT_BANDWIDTH_HZ`).
    dt : float
        Controller sample time [s].
    scales : GainScales, optional
        Scales already measured with :func:`gain_scales` (then ``bandwidth``,
        ``dt`` and ``sampling`` are not used): one sampling for many controllers.
    **sampling
        ``samples``, ``seed``, ``velocity_limits`` of :func:`gain_scales`.

    Returns
    -------
    dict
        Parameter name -> float (the same on every joint) or list of floats
        per joint, JSON- and TOML-ready; ``dt`` is not among them (the
        scenario's ``simulation.dt`` is passed separately).

    Raises
    ------
    GainError
        Naming the controller: it has no ``suggest_params``, or that method
        fails, returns no dict, or names a parameter the constructor does not take.
    InputError
        On a bad bandwidth, sample time or sample count.
    """
    info = resolve_controller(controller)
    name, cls = info.name, info.cls
    rule = getattr(cls, "suggest_params", None)
    if not callable(rule):
        raise GainError(
            f"controller '{name}': no blind gain rule ({cls.__qualname__} defines no classmethod "
            "suggest_params(scales)); give its gains in a [controllers.LABEL] table"
        )
    if scales is None:
        scales = gain_scales(robot, bandwidth=bandwidth, dt=dt, **sampling)
    try:
        params = rule(scales)
    except FsmcError as exc:
        raise GainError(f"controller '{name}': suggest_params: {exc}") from None
    except (Exception, SystemExit) as exc:  # a plugin's own bug: named, never a traceback
        raise _rule_failure(name, exc) from exc
    if not isinstance(params, dict):
        raise GainError(
            f"controller '{name}': suggest_params returned {type(params).__name__}, not a dict"
        )
    accepted = _accepted(cls)
    out = {}
    for key, value in params.items():
        if key == "dt":
            continue  # the caller's sample time, never the rule's
        if accepted is not None and key not in accepted:
            raise GainError(
                f"controller '{name}': suggest_params gave '{key}', which {cls.__qualname__} "
                f"does not take ({', '.join(sorted(accepted))})"
            )
        out[key] = _json_value(value, key, name)
    return out


def _rule_failure(name: str, exc: BaseException) -> GainError:
    """The one-line error of ``suggest_params`` raising ``exc`` (or calling ``sys.exit``).

    A :class:`~fsmc_pin.errors.PluginError` naming the file and line of the
    plugin's code at fault, as every plugin failure does: ``controller 'mine'
    (mine.py:12): suggest_params: KeyError: 'kp'``, ``controller 'mine'
    (mine.py:12) called sys.exit(3) in suggest_params``. An exception of no
    user code (a built-in's rule) stays a GainError.
    """
    where = user_code_location(exc)
    at = f" ({where})" if where else ""
    if isinstance(exc, SystemExit):
        return PluginError(f"controller '{name}'{at} called {exit_call(exc)} in suggest_params")
    text = f": {exc}" if str(exc) else ""
    if where is None:  # not the user's code (a built-in's rule)
        return GainError(f"controller '{name}': suggest_params failed: {type(exc).__name__}{text}")
    return PluginError(f"controller '{name}'{at}: suggest_params: {type(exc).__name__}{text}")


def _accepted(cls) -> set | None:
    """The constructor's parameter names (robot excluded), or None if it takes ``**kwargs``."""
    sig = inspect.signature(cls.__init__)
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return None
    return {p for p in sig.parameters if p not in ("self", "robot")}


@dataclass(frozen=True)
class RuleGains:
    """One controller's gains by :func:`checked_gains`.

    Attributes
    ----------
    spec : str
        The controller spec (a class given: its registry name).
    params : dict
        Its parameters, as :func:`suggest_gains` gives them.
    bandwidth_hz : float
        The bandwidth they were derived at [Hz].
    checks : tuple of GainCheck
        Every check of those gains (empty for a rule the checks do not know).
    lowered_from_hz : float or None
        The bandwidth asked for, if the checks lowered it [Hz].
    reason : str
        Why it was lowered ('' if it was not).
    """

    spec: str
    params: dict
    bandwidth_hz: float
    checks: tuple
    lowered_from_hz: float | None = None
    reason: str = ""

    @property
    def risks(self) -> tuple:
        """The checks that fail."""
        return tuple(c for c in self.checks if not c.passed)


@dataclass(frozen=True)
class GainRuleResult:
    """The checked rule's gains for an arm: :func:`checked_gains`.

    Attributes
    ----------
    robot : str
        The arm's name.
    joints : tuple of str
        Its joints.
    dt : float
        Sample time [s].
    bandwidth_hz : float
        The bandwidth asked for (the default if none was given) [Hz].
    bandwidth_explicit : bool
        Whether it was given (then it is never lowered, only warned about).
    scales : GainScales
        The arm's scales at ``bandwidth_hz``.
    velocity_source : str
        Where the velocity box of the |H| and |N q'| bounds came from.
    controllers : dict
        Spec -> :class:`RuleGains`.
    arm_checks : tuple of GainCheck
        The checks of the arm itself (gravity within the effort limits).
    """

    robot: str
    joints: tuple
    dt: float
    bandwidth_hz: float
    bandwidth_explicit: bool
    scales: GainScales
    velocity_source: str
    controllers: dict
    arm_checks: tuple

    @property
    def gains(self) -> dict:
        """Spec -> parameters (what :func:`suggest_gains` returns, per controller)."""
        return {spec: entry.params for spec, entry in self.controllers.items()}

    @property
    def checks(self) -> tuple:
        """Every check: the arm's, then each controller's."""
        out = list(self.arm_checks)
        for entry in self.controllers.values():
            out += entry.checks
        return tuple(out)

    @property
    def notes(self) -> list[str]:
        """One line per lowered bandwidth, controllers with the same one and reason together."""
        groups: dict[tuple, list[str]] = {}
        for e in self.controllers.values():
            if e.lowered_from_hz is not None:
                key = (e.lowered_from_hz, e.bandwidth_hz, e.reason)
                groups.setdefault(key, []).append(e.spec)
        return [
            f"{', '.join(specs)}: bandwidth lowered from {a:g} Hz to {b:g} Hz: {why}"
            for (a, b, why), specs in groups.items()
        ]

    @property
    def risks(self) -> list[str]:
        """One line per risk the rule could not remove, controllers with the same one together."""
        groups: dict[str, list[str]] = {}
        for c in self.checks:
            if c.passed:
                continue
            text = c.message
            if self.bandwidth_explicit and c.max_bandwidth_hz and not c.hint:
                text += f"; it passes at or below {c.max_bandwidth_hz:g} Hz"
            if self.bandwidth_explicit and c.min_bandwidth_hz and not c.hint:
                text += f"; it passes at or above {c.min_bandwidth_hz:g} Hz"
            if c.hint:
                text += f"; {c.hint}"
            groups.setdefault(text, []).append(c.controller or self.robot)
        return [f"{', '.join(who)}: {text}" for text, who in groups.items()]

    def as_dict(self) -> dict:
        """JSON-ready (numpy arrays as they are: pass through ``json_ready``)."""
        return {
            "bandwidth_explicit": self.bandwidth_explicit,
            "bandwidths_hz": {s: e.bandwidth_hz for s, e in self.controllers.items()},
            "velocity_limit": self.scales.velocity_limit,
            "velocity_source": self.velocity_source,
            "disturbance_bound": self.scales.disturbance_max,
            "notes": self.notes,
            "risks": self.risks,
            "checks": [c.as_dict() for c in self.checks],
        }


#: What else holds an arm whose check of that name bounds the bandwidth from below.
_OTHER_LAWS = {
    "gravity_stiffness": "; smc and ctc hold gravity by their switching gain or model",
    "friction_damping": "; smc and ismc cover the friction error with their switching gain",
}


def _rule_gains(robot, spec, scales: GainScales, probe, asked: float, explicit: bool) -> RuleGains:
    """One controller's rule gains and checks, its bandwidth lowered if a check demands it.

    To the largest bandwidth every check allows (``GainCheck.max_bandwidth_hz``)
    if one fails there. A check that needs a higher bandwidth
    (``min_bandwidth_hz``: gravity's stiffness, friction) is never met by
    raising it; if the upper bounds forbid it, no bandwidth serves both and
    the hint says so; for gravity the bandwidth is then the one at which the
    most sampled poses pass both
    (:func:`~fsmc_pin.analysis.gains.checks.compromise_bandwidth`).
    """
    info = resolve_controller(spec)
    cls, label = info.cls, spec if isinstance(spec, str) else info.name
    params = suggest_gains(robot, spec, scales=scales)
    checks = controller_checks(probe, scales, cls, params, label)
    target, why, checks = _target(probe, scales, cls, params, checks, asked)
    if explicit or target is None or not 0 < target < asked:
        return RuleGains(label, params, asked, tuple(checks))
    lowered = replace(scales, bandwidth_rad_s=2.0 * math.pi * target)
    params = suggest_gains(robot, spec, scales=lowered)
    hints = {c.name: c.hint for c in checks if c.hint}
    checks = [
        c if c.passed else replace(c, hint=hints.get(c.name) or c.hint)
        for c in controller_checks(probe, lowered, cls, params, label)
    ]
    return RuleGains(label, params, target, tuple(checks), asked, "; ".join(why))


def _target(probe, scales, cls, params, checks, asked):
    """``(bandwidth or None, reasons, checks with hints)`` of :func:`_rule_gains`."""
    tops = [c for c in checks if c.max_bandwidth_hz]
    lows = [c for c in checks if c.min_bandwidth_hz]
    cap = min((c.max_bandwidth_hz for c in tops), default=None)
    floor = max((c.min_bandwidth_hz for c in lows), default=None)
    failing = [c for c in tops if not c.passed]
    target = cap if failing else None
    why = [c.message for c in failing]
    low_fails = any(not c.passed for c in lows)
    if floor is None or not (low_fails or (failing and floor > cap)):
        return target, why, checks
    low = max(lows, key=lambda c: c.min_bandwidth_hz)
    if cap is not None and floor > cap:
        first = min(tops, key=lambda c: c.max_bandwidth_hz).name
        hint = f"no bandwidth passes both {first} (at most {cap:g} Hz) and {low.name} (at least "
        hint += f"{floor:g} Hz)"
        share = gravity_share(cls, scales.model_error)
        if share is not None and first == "torque_loop":
            hz, served = compromise_bandwidth(probe, scales, params, share)
            hint += f"; at {hz:g} Hz the most sampled poses pass both ({100 * served:.0f} %)"
            target = hz
        hint += _OTHER_LAWS.get(low.name, "")
        why.append(hint)
        bounded = {c.name for c in failing} | {c.name for c in lows}
    else:
        hint = f"it passes at or above {floor:g} Hz: the rule only lowers a bandwidth"
        bounded = {c.name for c in lows}
    return target, why, [replace(c, hint=hint) if c.name in bounded else c for c in checks]


def checked_gains(
    robot,
    controllers=None,
    *,
    bandwidth: float | None = None,
    dt: float = 1e-3,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    velocity_limits=None,
    disturbance_bound=None,
    warn: bool = True,
) -> GainRuleResult:
    """The blind gain rule for several controllers, each gain set checked (``fsmc-pin gains``).

    Every controller's gains come from :func:`suggest_gains` on one
    :func:`gain_scales`; then the gain checks (:mod:`fsmc_pin.analysis.gains.checks`)
    test them at the sample time dt (the sampled loops over the sampled and
    searched poses, the time-delay controller's contraction) and against
    the effort limits (docs/tuning.md, "Checks at the sample time"). If a
    check fails and a lower bandwidth passes it, that controller's gains are
    derived again at the largest such bandwidth (2 significant digits,
    rounded down), unless ``bandwidth`` was given: then the gains stay and
    the failure is a risk. Each risk left is warned of once
    (:class:`~fsmc_pin.analysis.gains.checks.GainRiskWarning`) and listed in
    :attr:`GainRuleResult.risks`.

    Parameters
    ----------
    robot : Robot
        The arm (its nominal model).
    controllers : sequence of str or type, optional
        Controller specs; default every controller with a gain rule.
    bandwidth : float, optional
        Closed-loop bandwidth [Hz]; None: :data:`DEFAULT_BANDWIDTH_HZ`,
        lowered per controller where a check demands it.
    dt : float
        Sample time [s].
    samples, seed, velocity_limits, disturbance_bound
        As for :func:`gain_scales` (the checks use the same draws).
    warn : bool
        Emit a GainRiskWarning per risk left.

    Returns
    -------
    GainRuleResult

    Raises
    ------
    GainError, InputError
        As :func:`suggest_gains` and :func:`gain_scales` raise them.
    """
    explicit = bandwidth is not None
    asked = DEFAULT_BANDWIDTH_HZ if bandwidth is None else bandwidth
    scales = gain_scales(
        robot,
        bandwidth=asked,
        dt=dt,
        samples=samples,
        seed=seed,
        velocity_limits=velocity_limits,
        disturbance_bound=disturbance_bound,
    )
    probe = ArmProbe(robot, samples, seed, velocity_limits)
    scales = searched_coupling(scales, probe)
    if controllers is None:
        controllers = [i.name for i in available_controllers() if has_gain_rule(i.cls)]
    entries = {}
    for spec in controllers:
        entries[spec] = _rule_gains(robot, spec, scales, probe, float(asked), explicit)
    source = "given" if velocity_limits is not None else "the URDF's velocity limits"
    if velocity_limits is None and probe.dyn.notes:
        source += " (" + "; ".join(probe.dyn.notes) + ")"
    result = GainRuleResult(
        robot=robot.name,
        joints=tuple(robot.joint_names),
        dt=float(scales.dt),
        bandwidth_hz=float(asked),
        bandwidth_explicit=explicit,
        scales=scales,
        velocity_source=source,
        controllers=entries,
        arm_checks=tuple(arm_checks(probe, scales)),
    )
    if warn:
        for line in result.risks:
            warnings.warn(line, GainRiskWarning, stacklevel=2)
    return result
