"""The arm's scales for the blind gain rule: :func:`gain_scales`.

:func:`gain_scales` samples a robot as ``fsmc-pin check`` does and returns
the :class:`~fsmc_pin.control.gain_rule.GainScales` a controller's
``suggest_params`` reads; :func:`searched_coupling` widens its coupling
range (and the boundary layer's inertia scale) to the extremes the checks'
compass search finds, for :func:`fsmc_pin.analysis.gains.checked_gains`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ... import limits
from ...control.gain_rule import DEFAULT_BANDWIDTH_HZ, GainScales
from ...errors import InputError
from .._dynamics import RobotDynamics
from ..closed_form import DEFAULT_VELOCITY
from .probe import ArmProbe

__all__ = ["DEFAULT_SAMPLES", "gain_scales", "searched_coupling"]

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
    disturbance_bound=None,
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
    disturbance_bound : float or array_like, optional
        A bound on the external disturbance per joint [N m or N] that the
        switching gains must also cover (``GainScales.disturbance_max``).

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
    disturbance = _disturbance_bound(disturbance_bound, dyn.nv)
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
    layer = _layer_inertia(masses, inertia.min(axis=0) / lam.max(), eig_min)
    return GainScales(
        layer_inertia=layer,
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
        disturbance_max=disturbance,
    )


def _layer_inertia(masses, per_joint, eig_min) -> np.ndarray:
    """The boundary layer's inertia scale ``m`` per joint [kg m^2 or kg].

    Two choices keep every eigenvalue of ``M(q)^-1 diag(m)`` at most 1:
    ``m_i = eig_min`` on every joint (the smc_bl study's scale) and ``m_i =
    I_min,i / lambda_max`` (``per_joint``, lambda_max that of ``M^-1
    diag(I_min)``); each joint takes the larger, and the vector is divided
    by the largest eigenvalue of ``M^-1 diag(m)`` over the sampled poses so
    that the bound holds there again.
    """
    m = np.maximum(np.asarray(per_joint, dtype=float), float(eig_min))
    top = np.linalg.eigvals(np.linalg.solve(masses, np.diag(m)[None, :, :])).real.max()
    return m / float(top)


def searched_coupling(scales: GainScales, probe: ArmProbe) -> GainScales:
    """``coupling_range`` widened to the extremes the checks' compass search finds.

    The sampled range is a lower estimate; the checks search past it, so
    the rule (TDC's Mbar, the boundary layer's ``layer_inertia``) is sized
    for what they test.
    """
    if scales.coupling_range is None:
        return scales
    diag = np.asarray(scales.inertia_min, dtype=float)
    lo = min(scales.coupling_range[0], probe.extreme(diag, largest=False)[0])
    hi = max(scales.coupling_range[1], probe.extreme(diag, largest=True)[0])
    layer = scales.layer_inertia
    if layer is not None:
        layer = layer / max(1.0, probe.extreme(layer, largest=True)[0])
    return replace(scales, coupling_range=(float(lo), float(hi)), layer_inertia=layer)


def _disturbance_bound(value, nv: int):
    """``disturbance_bound`` as nv finite values >= 0 [N m or N], or None."""
    if value is None:
        return None
    try:
        d = np.broadcast_to(np.asarray(value, dtype=float), (nv,)).copy()
    except (TypeError, ValueError):
        raise InputError(
            f"disturbance bound {value!r}: give one number or {nv} (one per joint) [N m or N]"
        ) from None
    if not np.all(np.isfinite(d) & (d >= 0)):
        raise InputError(f"disturbance bound {value!r}: must be finite and >= 0 [N m or N]")
    return d
