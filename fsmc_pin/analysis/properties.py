"""Numerical checks of the dynamics properties the paper's proof rests on.

The stability argument of the paper (Sec. 2 and 4) assumes, for the model

    M(q) q'' + N(q, q') q' + G(q) + H(q') + tau_d = tau          (eq. 1)

Properties 1-6 (eq. 2-7) and the linear parameterization of eq. (18).
:func:`check_properties` estimates the bounds and tests the identities for a
:class:`~fsmc_pin.model.robot.Robot` or for closed-form equations typed in Python
(:class:`ClosedFormModel`), so that printed equations can be checked too.

Every bound is an *estimate*: the maximum over seeded random samples of the
joint-limit box (continuous joints: the whole circle) and the velocity box,
refined by a bounded local maximization (compass search) from the worst samples.
It is a lower estimate of the true supremum, not a certificate.

Norms: the Euclidean norm for vectors, the induced 2-norm (largest singular
value) for matrices.

Independence of the checks (the point of the exercise):

- Property 1: for a Robot, M is rebuilt column by column from RNEA,
  ``M e_j = rnea(q, 0, e_j) - G(q)``, which is not symmetric by
  construction (CRBA only fills one triangle), and compared with
  :meth:`Robot.mass_matrix`.
- Property 2: N(q, q') q' is compared with the Euler-Lagrange Coriolis
  vector ``M' q' - 1/2 d(q'^T M q')/dq`` obtained from M alone by central
  finite differences.
- Property 6: M' is the central finite difference of M along the motion,
  ``(M(q + h q') - M(q - h q')) / 2h``, never N + N^T.
- Linear parameterization (c): the Slotine-Li regressor of eq. (18) is built
  column by column by evaluating M ar + N vr + G + H on models whose
  parameters are unit vectors (offset from a base point), and compared with
  the nominal model's own M, N, G, H; linearity is tested on random
  parameter vectors.

This module is the public entry point: :func:`check_properties` runs the
checks in order, and the public names of the modules it is built from are
re-exported here (:mod:`.closed_form`, :mod:`.report`, :mod:`.reaching`; the
internals are in ``_dynamics``, ``_sampling``, ``_checks``, ``_regressor`` and
``_numerics``).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..control.base import as_gain
from ..errors import InputError
from ._checks import (
    check_property_1,
    check_property_2,
    check_property_3,
    check_property_4,
    check_property_5,
    check_property_6,
)
from ._dynamics import ClosedFormDynamics as _ClosedFormDynamics
from ._dynamics import RobotDynamics as _RobotDynamics
from ._numerics import FD_STEP, REFINE_STARTS
from ._regressor import check_linear_parameterization
from ._sampling import available_memory, model_terms, sample_bytes, sample_states
from .closed_form import DEFAULT_VELOCITY, ClosedFormModel
from .reaching import KF_MIN, check_reaching_gain, reaching_gain_margin
from .report import PropertyReport, PropertyResult, format_report

__all__ = [
    "ClosedFormModel",
    "PropertyResult",
    "PropertyReport",
    "TOLERANCES",
    "KF_MIN",
    "MAX_CHECK_SECONDS",
    "check_properties",
    "format_report",
    "reaching_gain_margin",
]

#: Relative tolerances of the identity checks. Finite differences (Property
#: 2 consistency, Property 6) carry a relative error below ~1e-10 with the stencil
#: used here; the other identities are exact up to rounding.
TOLERANCES = {
    "symmetry": 1e-9,
    "crba_vs_rnea": 1e-9,
    "coriolis_consistency": 1e-6,
    "friction_bound": 1e-12,
    "gravity_vs_rnea": 1e-9,
    "skew": 1e-6,
    "regressor": 1e-9,
    "regressor_friction": 1e-9,
    "slotine_li": 1e-8,
}


#: Longest property check accepted [s], estimated before any state is sampled.
MAX_CHECK_SECONDS = 3600.0
# Robot checks add RNEA columns and regressors to the model terms of a state.
_ROBOT_TERMS_FACTOR = 1.5


def check_properties(
    model,
    *,
    samples: int = 1000,
    seed: int = 0,
    disturbance_bound: float | None = None,
    reaching_gain=None,
    acceleration_bound: float = 0.0,
    velocity_limits=None,
    default_velocity: float = DEFAULT_VELOCITY,
    slotine_li_samples: int = 64,
    refine: bool = True,
    tolerances: dict | None = None,
) -> PropertyReport:
    """Check Properties 1-6 and the linear parameterization (eq. 18) of a model.

    Parameters
    ----------
    model : Robot or ClosedFormModel
        The arm to check.
    samples : int
        Number of random states (q, q') drawn from the joint-limit and
        velocity boxes.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same
        report.
    disturbance_bound : float, optional
        D+ of Property 5 [N m], an assumption reported beside the others.
    reaching_gain : float or array_like, optional
        Reaching gain k of the FSMC; reports the margin of eq. (31),
        ``min(k) / 9 - (rho + D+)``.
    acceleration_bound : float
        Bound A of ||q_r''|| [rad/s^2] used in rho = k1 A + (k2 + k3) V + H0 + k4
        with V the norm of the velocity limits (0: a slow reference).
    velocity_limits : array_like, optional
        Overrides the velocity box [rad/s or m/s].
    default_velocity : float
        Used for joints whose URDF velocity limit is 0 or missing [rad/s or m/s].
    slotine_li_samples : int
        Samples used by the column-by-column Slotine-Li regressor (each one
        costs p + 1 model evaluations); at most ``samples``.
    refine : bool
        Refine the bound estimates by local maximization from the 3 worst samples.
    tolerances : dict, optional
        Overrides entries of :data:`TOLERANCES`.

    Returns
    -------
    PropertyReport

    Raises
    ------
    InputError
        On a bad sample count, seed, bound or closed-form callable output, or
        a sample count whose sampled terms would not fit in half the memory
        available or whose estimated run time exceeds :data:`MAX_CHECK_SECONDS`
        (the message gives the estimate and the largest count that fits).
    GainError
        On a bad reaching gain.
    """
    tol = _tolerances(tolerances)
    d_plus, accel = _checked_arguments(
        samples, seed, disturbance_bound, acceleration_bound, default_velocity
    )
    dyn = _provider(model, velocity_limits, default_velocity)
    _check_cost(dyn, int(samples))
    k_gain = None if reaching_gain is None else as_gain(reaching_gain, dyn.nv, "reaching gain k")
    rng = np.random.default_rng(seed)
    smp = sample_states(dyn, samples, rng)
    results = [
        check_property_1(dyn, smp, tol, refine),
        check_property_2(dyn, smp, tol, refine),
        check_property_3(dyn, smp, tol),
        check_property_4(dyn, smp, tol, refine),
        check_property_5(d_plus),
        check_property_6(smp, tol),
    ]
    # After the sampling: the Slotine-Li check draws its test vectors from the same rng.
    results += check_linear_parameterization(dyn, smp, rng, slotine_li_samples, tol)
    notes = [*dyn.notes, _sampling_note(refine)]
    if k_gain is not None:
        results.append(check_reaching_gain(results, dyn.vlim, k_gain, accel, d_plus, smp.size))
        if d_plus is None:
            notes.append("reaching gain: no D+ given, taken as 0")
    return PropertyReport(dyn.name, smp.size, int(seed), results, notes)


def _check_cost(dyn, samples: int) -> None:
    """Refuse a sample count that would exhaust the memory or run for hours."""
    n_params = len(dyn.parameter_names()) if dyn.kind == "robot" else 0
    per_state = sample_bytes(dyn.nv, n_params)
    avail = available_memory()
    if avail is not None and samples * per_state > avail // 2:
        raise InputError(
            f"samples={samples}: the check would hold about {samples * per_state / 1e9:.3g} GB "
            f"of sampled model terms ({per_state} bytes a state), more than half the memory "
            f"available ({avail / 1e9:.3g} GB): use at most {avail // 2 // per_state} samples"
        )
    # Time one state's model terms (the bulk of the work), at the centre of the box.
    th = np.atleast_2d(0.5 * (dyn.lo + dyn.hi))
    v = np.atleast_2d(0.5 * dyn.vlim)
    best = math.inf
    for _ in range(2):
        t0 = time.perf_counter()
        model_terms(dyn, th, v, FD_STEP)
        best = min(best, time.perf_counter() - t0)
    per_sample = best * (_ROBOT_TERMS_FACTOR if dyn.kind == "robot" else 1.0)
    if samples * per_sample > MAX_CHECK_SECONDS:
        raise InputError(
            f"samples={samples}: the check would take about {samples * per_sample / 3600:.3g} h "
            f"({per_sample * 1e3:.2g} ms a sample, more than {MAX_CHECK_SECONDS:g} s): "
            f"use at most {int(MAX_CHECK_SECONDS / per_sample)} samples"
        )


def _tolerances(overrides: dict | None) -> dict:
    """:data:`TOLERANCES` with ``overrides`` applied; unknown keys are an error."""
    tol = dict(TOLERANCES)
    if overrides:
        unknown = set(overrides) - set(TOLERANCES)
        if unknown:
            raise InputError(f"tolerances: unknown key(s) {sorted(unknown)}")
        tol.update(overrides)
    return tol


def _checked_arguments(samples, seed, disturbance_bound, acceleration_bound, default_velocity):
    """Validate the scalar arguments; return (D+ [N m] or None, A [rad/s^2]) as floats."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(f"samples={samples!r}: must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed={seed!r}: must be an integer >= 0")
    if disturbance_bound is not None:
        disturbance_bound = float(disturbance_bound)
        if not math.isfinite(disturbance_bound) or disturbance_bound < 0:
            raise InputError(f"disturbance bound D+={disturbance_bound}: must be finite and >= 0")
    acceleration_bound = float(acceleration_bound)
    if not math.isfinite(acceleration_bound) or acceleration_bound < 0:
        raise InputError(f"acceleration bound={acceleration_bound}: must be finite and >= 0")
    if not (math.isfinite(default_velocity) and default_velocity > 0):
        raise InputError(f"default velocity={default_velocity}: must be finite and > 0")
    return disturbance_bound, acceleration_bound


def _provider(model, velocity_limits, default_velocity):
    """The dynamics provider of a Robot or a ClosedFormModel (duck-typed Robot)."""
    if isinstance(model, ClosedFormModel):
        return _ClosedFormDynamics(model, velocity_limits, default_velocity)
    if hasattr(model, "model") and hasattr(model, "mass_matrix"):
        return _RobotDynamics(model, velocity_limits, default_velocity)
    raise InputError(f"check_properties: {model!r} is neither a Robot nor a ClosedFormModel")


def _sampling_note(refined: bool) -> str:
    return (
        "bounds are estimates: maxima over the samples"
        + (
            f", refined by a compass search from the {REFINE_STARTS} worst samples"
            if refined
            else ""
        )
        + "; norms: Euclidean (vectors), induced 2-norm (matrices)"
    )
