"""The blind gain rule: any controller's gains from the arm's own scales.

:func:`gain_scales` measures a :class:`~fsmc_pin.control.gain_rule.GainScales`
on a robot with the sampling of ``fsmc-pin check`` (the same joint-limit and
velocity boxes, the same draws for the same seed): the largest and smallest
diagonal inertia, and the largest |G|, |H| and |N q'| per joint.
:func:`suggest_gains` hands it to the controller class's classmethod
``suggest_params(scales)``; the rule itself and the study that chose the
default bandwidth are in docs/tuning.md ("The blind gain rule").
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from .. import limits
from ..control.gain_rule import DEFAULT_BANDWIDTH_HZ, GainScales
from ..control.registry import resolve_controller
from ..errors import FsmcError, GainError, InputError, PluginError, exit_call, user_code_location
from ._dynamics import RobotDynamics
from .closed_form import DEFAULT_VELOCITY

__all__ = ["DEFAULT_BANDWIDTH_HZ", "gain_scales", "suggest_gains", "has_gain_rule"]

#: States sampled by :func:`gain_scales` (``fsmc-pin check``'s default count).
DEFAULT_SAMPLES = 1000


def _positive(value, what: str, unit: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} {value!r}: not a number [{unit}]") from None
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"{what} {value!r}: must be a positive number [{unit}]")
    return x


def gain_scales(
    robot,
    *,
    bandwidth: float = DEFAULT_BANDWIDTH_HZ,
    dt: float = 1e-3,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    velocity_limits=None,
    default_velocity: float = DEFAULT_VELOCITY,
) -> GainScales:
    """The :class:`GainScales` of ``robot``, sampled as ``fsmc-pin check`` samples.

    Parameters
    ----------
    robot : Robot
        The arm (its nominal model).
    bandwidth : float
        Closed-loop bandwidth [Hz], at most the Nyquist rate 1/(2 dt) of the
        sample time; the scales hold omega = 2 pi bandwidth, in rad/s, as
        ``GainScales.bandwidth_rad_s``.
    dt : float
        Controller sample time [s], from :data:`fsmc_pin.limits.MIN_DT_S` to
        :data:`fsmc_pin.limits.MAX_DT_S`.
    samples : int
        States (q, q') drawn uniformly from the joint-limit and velocity boxes
        (the draws of ``check_properties`` with the same seed).
    seed : int
        Seed of ``numpy.random.default_rng``.
    velocity_limits : array_like, optional
        Overrides the velocity box [rad/s or m/s].
    default_velocity : float
        For joints without a velocity limit [rad/s or m/s].

    Returns
    -------
    GainScales
        Maxima (minima) over the samples, and the smallest eigenvalue of M;
        |H| and |N q'| also at the velocity box's corner in the orthant of
        each sample (|H_i| is largest there). These are lower estimates of
        the suprema, as ``check``'s are.
    """
    bw = _positive(bandwidth, "--bandwidth", "Hz")
    dt = _positive(dt, "--dt", "s")
    limits.check_dt(dt, f"--dt {dt:.4g}")
    # A loop sampled every dt cannot act on frequencies above the Nyquist rate
    # 1/(2 dt): a bandwidth above it gives gains that only make the sampled loop unstable.
    nyquist = 0.5 / dt
    if bw > nyquist:
        raise InputError(
            f"--bandwidth {bw:.4g}: must be at most the Nyquist rate 1/(2 dt) = {nyquist:.4g} Hz "
            f"of the sample time dt = {dt:g} s"
        )
    if isinstance(samples, bool) or not limits.is_whole(samples) or samples < 1:
        raise InputError(f"samples={samples!r}: must be an integer >= 1")
    dyn = RobotDynamics(robot, velocity_limits, default_velocity)
    rng = np.random.default_rng(seed)
    # The draw order of analysis._sampling.sample_states: theta, then v.
    TH = rng.uniform(dyn.lo, dyn.hi, (int(samples), dyn.nv))
    V = rng.uniform(-dyn.vlim, dyn.vlim, (int(samples), dyn.nv))
    inertia = np.empty((TH.shape[0], dyn.nv))
    masses = np.empty((TH.shape[0], dyn.nv, dyn.nv))
    grav, fric, cor = (np.zeros(dyn.nv) for _ in range(3))
    eig_min = math.inf
    for i, (th, v) in enumerate(zip(TH, V)):
        m = masses[i] = dyn.M(th)
        inertia[i] = np.diag(m)
        eig_min = min(eig_min, float(np.linalg.eigvalsh(m)[0]))
        grav = np.maximum(grav, np.abs(dyn.G(th)))
        corner = np.where(v >= 0, dyn.vlim, -dyn.vlim)
        for vel in (v, corner):
            cor = np.maximum(cor, np.abs(dyn.N(th, vel) @ vel))
            fric = np.maximum(fric, np.abs(dyn.H(vel)))
    # M^-1 D with D = diag(inertia_min) is similar to a symmetric positive definite
    # matrix: its eigenvalues are real and positive.
    d = np.diag(inertia.min(axis=0))
    lam = np.linalg.eigvals(np.linalg.solve(masses, d[None, :, :])).real
    return GainScales(
        coupling_range=(float(lam.min()), float(lam.max())),
        bandwidth_rad_s=2.0 * math.pi * bw,
        inertia_max=inertia.max(axis=0),
        inertia_min=inertia.min(axis=0),
        gravity_max=grav,
        friction_max=fric,
        coriolis_max=cor,
        dt=dt,
        effort_limit=np.asarray(robot.effort_limits, dtype=float).copy(),
        velocity_limit=dyn.vlim.copy(),
        eig_min=eig_min,
    )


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
