"""Numerical checks of the dynamics properties the paper's proof rests on.

The stability argument of the paper (Sec. 2 and 4) assumes, for the model

    M(q) q'' + N(q, q') q' + G(q) + H(q') + tau_d = tau          (eq. 1)

Properties 1-6 (eq. 2-7) and the linear parameterization of eq. (18).
:func:`check_properties` estimates the bounds and tests the identities for a
:class:`~fsmc_pin.robot.Robot` or for closed-form equations typed in Python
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
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import InputError

__all__ = [
    "ClosedFormModel",
    "PropertyResult",
    "PropertyReport",
    "TOLERANCES",
    "KF_MIN",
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

#: Smallest output of the kr supervisor: centroid defuzzification of four
#: evenly spaced triangles on [0, 1] gives kf in [1/9, 8/9] (errata, Sec. 1),
#: so kr_min = k_min / 9 (the paper prints 0.1 k_min, eq. 28).
KF_MIN = 1.0 / 9.0

# Step [rad or m] of the fourth-order central difference in joint
# coordinates: truncation ~h^4 and rounding ~eps/h balance near 1e-3. A
# second-order stencil (h ~ 1e-5) left errors of 1e-7 on arms whose M varies
# little (double pendulum): rounding of the constant part of M.
_FD_STEP = 1e-3
# Default speed [rad/s or m/s] for joints whose URDF gives no usable
# velocity limit (0 or missing), and default half-range of an unlimited
# prismatic joint [m].
DEFAULT_VELOCITY = 1.0
_DEFAULT_PRISMATIC_RANGE = 1.0
# Evaluation budget of one local refinement (one start).
_REFINE_EVALS = 400
# Relative threshold on singular values (columns normalized) for the
# numerical rank of a stacked regressor.
_RANK_RTOL = 1e-9
# Unit parameter vectors are evaluated at base + e_i: Pinocchio's
# Inertia.FromDynamicParameters divides by the mass, so e_i alone (mass 0)
# is not representable. Base per body: m = 1 kg, mc = 0, I = identity.
_BODY_BASE = np.array([1.0, 0, 0, 0, 1.0, 0, 1.0, 0, 0, 1.0])
_DYN_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


# ---------------------------------------------------------------------------
# Closed-form models
# ---------------------------------------------------------------------------


class ClosedFormModel:
    """Dynamics given as Python callables, e.g. equations printed in a paper.

    Parameters
    ----------
    M : callable
        ``M(q)`` -> (nv, nv) inertia matrix; q holds nv joint coordinates
        [rad or m].
    N : callable
        ``N(q, v)`` -> (nv, nv) Coriolis/centrifugal matrix (eq. 1).
    G : callable
        ``G(q)`` -> (nv,) gravity torque [N m or N].
    H : callable, optional
        ``H(v)`` -> (nv,) friction torque; omitted means no friction.
    nv : int
        Number of joints.
    position_limits : (array_like, array_like), optional
        Sampling box [rad or m]; default +-pi on every joint.
    velocity_limits : array_like, optional
        Sampling box half-width [rad/s or m/s]; default ``DEFAULT_VELOCITY``.
    name : str
        Shown in reports.
    parameters : array_like, optional
        Nominal parameter vector phi. When given, every callable takes phi as
        its last argument (``M(q, phi)``, ``N(q, v, phi)``, ``G(q, phi)``,
        ``H(v, phi)``) and the linear parameterization of eq. (18) is
        checked in phi.
    parameter_names : sequence of str, optional
        One name per entry of ``parameters``.
    """

    def __init__(
        self,
        M: Callable,
        N: Callable,
        G: Callable,
        H: Callable | None = None,
        *,
        nv: int,
        position_limits=None,
        velocity_limits=None,
        name: str = "closed-form",
        parameters=None,
        parameter_names: Sequence[str] | None = None,
    ):
        for label, fn in (("M", M), ("N", N), ("G", G), ("H", H)):
            if fn is not None and not callable(fn):
                raise InputError(f"closed-form model '{name}': {label} is not callable")
        if not isinstance(nv, (int, np.integer)) or nv < 1:
            raise InputError(f"closed-form model '{name}': nv={nv!r} must be a positive integer")
        self.M, self.N, self.G, self.H = M, N, G, H
        self.nv = int(nv)
        self.name = name
        if position_limits is None:
            lo, hi = np.full(nv, -np.pi), np.full(nv, np.pi)
        else:
            lo, hi = (np.asarray(x, dtype=float) for x in position_limits)
            lo = np.broadcast_to(lo, (nv,)).copy()
            hi = np.broadcast_to(hi, (nv,)).copy()
        self.position_limits = (lo, hi)
        if velocity_limits is None:
            self.velocity_limits = np.full(nv, DEFAULT_VELOCITY)
            self._velocity_given = False
        else:
            self.velocity_limits = np.broadcast_to(
                np.asarray(velocity_limits, dtype=float), (nv,)
            ).copy()
            self._velocity_given = True
        if parameters is None:
            self.parameters = None
            self.parameter_names = None
        else:
            phi = np.asarray(parameters, dtype=float).ravel()
            if phi.size == 0 or not np.all(np.isfinite(phi)):
                raise InputError(
                    f"closed-form model '{name}': parameters must be a non-empty finite vector"
                )
            self.parameters = phi
            if parameter_names is None:
                parameter_names = [f"phi[{i}]" for i in range(phi.size)]
            if len(parameter_names) != phi.size:
                raise InputError(
                    f"closed-form model '{name}': {len(parameter_names)} parameter names "
                    f"for {phi.size} parameters"
                )
            self.parameter_names = list(parameter_names)
        self.joint_names = [f"q{i + 1}" for i in range(nv)]

    def __repr__(self) -> str:
        return f"ClosedFormModel(name={self.name!r}, nv={self.nv})"


# ---------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------


@dataclass
class PropertyResult:
    """The outcome of one check.

    Attributes
    ----------
    name : str
        Short identifier (``"property_1"``, ..., ``"linear_parameterization_c"``).
    title : str
        What is checked, in words.
    passed : bool or None
        None when there is nothing to decide (an assumed bound).
    value : float or None
        The headline number (a bound estimate such as k1), in ``unit``.
    unit : str
        Unit of ``value``.
    max_error : float or None
        Largest relative residual of the identity checked.
    tolerance : float or None
        Threshold on ``max_error``.
    samples : int
        Number of sampled states the check used (refinement not counted).
    summary : str
        One line for the table.
    details : dict
        Everything else (JSON-ready).
    """

    name: str
    title: str
    passed: bool | None
    value: float | None = None
    unit: str = ""
    max_error: float | None = None
    tolerance: float | None = None
    samples: int = 0
    summary: str = ""
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """A JSON-ready dict."""
        return {
            "name": self.name,
            "title": self.title,
            "passed": self.passed,
            "value": _jsonable(self.value),
            "unit": self.unit,
            "max_error": _jsonable(self.max_error),
            "tolerance": _jsonable(self.tolerance),
            "samples": int(self.samples),
            "summary": self.summary,
            "details": _jsonable(self.details),
        }


@dataclass
class PropertyReport:
    """All checks of one model.

    Attributes
    ----------
    model : str
        Robot or closed-form model name.
    samples : int
        Requested sample count.
    seed : int
        Seed of ``numpy.random.default_rng``.
    results : list of PropertyResult
    notes : list of str
        Sampling choices worth stating (fallback limits, norms).
    """

    model: str
    samples: int
    seed: int
    results: list[PropertyResult]
    notes: list[str]

    @property
    def passed(self) -> bool:
        """True when no check failed (checks with ``passed=None`` do not count)."""
        return all(r.passed is not False for r in self.results)

    def __getitem__(self, name: str) -> PropertyResult:
        for r in self.results:
            if r.name == name:
                return r
        raise KeyError(name)

    def __str__(self) -> str:
        return format_report(self)

    def to_dict(self) -> dict:
        """A JSON-ready dict: one object per property under ``"properties"``."""
        return {
            "model": self.model,
            "samples": self.samples,
            "seed": self.seed,
            "passed": self.passed,
            "notes": list(self.notes),
            "properties": [r.to_dict() for r in self.results],
        }


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else str(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _g(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def format_report(report: PropertyReport) -> str:
    """The report as a plain-text table followed by its notes."""
    rows = []
    for r in report.results:
        result = "info" if r.passed is None else ("pass" if r.passed else "FAIL")
        rows.append(
            [
                r.name.replace("linear_parameterization", "lin_param"),
                r.summary,
                _g(r.max_error),
                _g(r.tolerance),
                r.samples,
                result,
            ]
        )
    cells = [["check", "value", "max rel. error", "tolerance", "samples", "result"]] + [
        [str(c) for c in row] for row in rows
    ]
    widths = [max(len(row[i]) for row in cells) for i in range(len(cells[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    status = "all checks pass" if report.passed else "SOME CHECKS FAIL"
    head = f"{report.model}: {report.samples} samples, seed {report.seed}: {status}"
    out = [head, "", *lines]
    if report.notes:
        out.append("")
        out.extend(f"note: {n}" for n in report.notes)
    return "\n".join(out)


# ---------------------------------------------------------------------------
# Providers: one interface over a Robot and a closed-form model
# ---------------------------------------------------------------------------


def _eig_sym(M):
    return np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, -1, -2)))


def _norm2(A) -> np.ndarray:
    """Induced 2-norm of a matrix or a stack of matrices."""
    return np.linalg.norm(A, ord=2, axis=(-2, -1))


class _RobotDynamics:
    """Robot evaluated in joint coordinates theta (nv), continuous joints as angles."""

    kind = "robot"

    def __init__(self, robot, velocity_limits=None, default_velocity=DEFAULT_VELOCITY):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.nv = robot.nv
        self.nq = robot.nq
        self.name = robot.name
        self.joint_names = robot.joint_names
        self.notes: list[str] = []
        simple_q, simple_v, cont_q, cont_v = [], [], [], []
        for jid in range(1, self.model.njoints):
            jm = self.model.joints[jid]
            if jm.nq == 1 and jm.nv == 1:
                simple_q.append(jm.idx_q)
                simple_v.append(jm.idx_v)
            elif jm.nq == 2 and jm.nv == 1:  # revolute unbounded: (cos, sin)
                cont_q.append(jm.idx_q)
                cont_v.append(jm.idx_v)
            else:
                raise InputError(
                    f"robot '{robot.name}': joint '{self.model.names[jid]}' of type "
                    f"{jm.shortname()} is not supported by the property checks"
                )
        self._sq, self._sv = np.array(simple_q, int), np.array(simple_v, int)
        self._cq, self._cv = np.array(cont_q, int), np.array(cont_v, int)
        lo, hi = robot.position_limits
        lo, hi = lo.copy(), hi.copy()
        types = robot.joint_types
        for k in range(self.nv):
            if types[k] == "continuous":
                lo[k], hi[k] = -np.pi, np.pi
            elif not (np.isfinite(lo[k]) and np.isfinite(hi[k]) and lo[k] < hi[k]):
                half = _DEFAULT_PRISMATIC_RANGE if types[k] == "prismatic" else np.pi
                self.notes.append(
                    f"joint '{self.joint_names[k]}' has no usable position limits "
                    f"({lo[k]:g}, {hi[k]:g}): sampled in +-{half:g}"
                )
                lo[k], hi[k] = -half, half
        self.lo, self.hi = lo, hi
        self.vlim = _velocity_box(
            robot.velocity_limits if velocity_limits is None else velocity_limits,
            self.nv,
            self.joint_names,
            default_velocity,
            self.notes,
            overridden=velocity_limits is not None,
        )
        self.viscous = robot.viscous.copy()
        self.coulomb = robot.coulomb.copy()
        self.armature = np.asarray(self.model.armature, dtype=float).copy()
        self.has_armature = bool(np.any(self.armature != 0))
        self._cscale = robot.coulomb_velocity_scale

    # -- evaluation in joint coordinates -----------------------------------
    def conf(self, theta):
        if self.nq == self.nv:
            return np.asarray(theta, dtype=float)
        q = np.empty(self.nq)
        q[self._sq] = theta[self._sv]
        q[self._cq] = np.cos(theta[self._cv])
        q[self._cq + 1] = np.sin(theta[self._cv])
        return q

    def sgn(self, v):
        if self._cscale > 0:
            return np.tanh(v / self._cscale)
        return np.sign(v)

    def M(self, theta):
        Mu = pin.crba(self.model, self.data, self.conf(theta))
        return np.triu(Mu) + np.triu(Mu, 1).T

    def N(self, theta, v):
        return pin.computeCoriolisMatrix(self.model, self.data, self.conf(theta), v).copy()

    def G(self, theta):
        return pin.computeGeneralizedGravity(self.model, self.data, self.conf(theta)).copy()

    def H(self, v):
        return self.viscous * v + self.coulomb * self.sgn(v)

    # -- linear parameterization -------------------------------------------
    def parameter_names(self):
        names = []
        for jid in range(1, self.model.njoints):
            names += [f"{self.model.names[jid]}.{p}" for p in _DYN_NAMES]
        names += [f"{n}.viscous" for n in self.joint_names]
        names += [f"{n}.coulomb" for n in self.joint_names]
        if self.has_armature:
            names += [f"{n}.armature" for n in self.joint_names]
        return names

    def nominal_parameters(self):
        inert = [self.model.inertias[j].toDynamicParameters() for j in range(1, self.model.njoints)]
        parts = [np.concatenate(inert), self.viscous, self.coulomb]
        if self.has_armature:
            parts.append(self.armature)
        return np.concatenate(parts)

    def base_parameters(self):
        nb = self.model.njoints - 1
        p = len(self.parameter_names())
        base = np.zeros(p)
        base[: 10 * nb] = np.tile(_BODY_BASE, nb)
        return base

    def random_parameters(self, rng):
        nb = self.model.njoints - 1
        body = []
        for _ in range(nb):
            m = rng.uniform(0.5, 2.0)
            c = rng.uniform(-0.2, 0.2, 3)
            Ic = np.diag(rng.uniform(0.01, 0.2, 3))
            body.append(pin.Inertia(m, c, Ic).toDynamicParameters())
        parts = [np.concatenate(body), rng.uniform(0, 1, self.nv), rng.uniform(0, 1, self.nv)]
        if self.has_armature:
            parts.append(rng.uniform(0, 0.1, self.nv))
        return np.concatenate(parts)

    def evaluator(self, phi):
        """theta, v, vr, ar -> M(phi) ar + N(phi) vr + G(phi) + H(phi) from a rebuilt model."""
        model = self.model.copy()
        nb = model.njoints - 1
        for k, jid in enumerate(range(1, model.njoints)):
            model.inertias[jid] = pin.Inertia.FromDynamicParameters(phi[10 * k : 10 * k + 10])
        fv = phi[10 * nb : 10 * nb + self.nv]
        fc = phi[10 * nb + self.nv : 10 * nb + 2 * self.nv]
        if self.has_armature:
            model.armature = phi[10 * nb + 2 * self.nv :].copy()
        else:
            model.armature = np.zeros(self.nv)
        data = model.createData()

        def f(theta, v, vr, ar):
            q = self.conf(theta)
            Mu = pin.crba(model, data, q)
            Mf = np.triu(Mu) + np.triu(Mu, 1).T
            Nf = pin.computeCoriolisMatrix(model, data, q, v)
            g = pin.computeGeneralizedGravity(model, data, q)
            return Mf @ ar + Nf @ vr + g + fv * v + fc * self.sgn(v)

        return f

    def reference_slotine_li(self, theta, v, vr, ar):
        # The nominal Robot's own methods, a different path from evaluator().
        r = self.robot
        q = self.conf(theta)
        return (
            r.mass_matrix(q) @ ar
            + r.coriolis_matrix(q, v) @ vr
            + r.gravity(q)
            + r.friction_torque(v)
        )


class _ClosedFormDynamics:
    kind = "closed-form"

    def __init__(
        self, cf: ClosedFormModel, velocity_limits=None, default_velocity=DEFAULT_VELOCITY
    ):
        self.cf = cf
        self.nv = cf.nv
        self.name = cf.name
        self.joint_names = cf.joint_names
        self.notes: list[str] = []
        lo, hi = cf.position_limits
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
            raise InputError(
                f"closed-form model '{cf.name}': position_limits must be finite with lower < upper"
            )
        self.lo, self.hi = lo.copy(), hi.copy()
        if velocity_limits is None and not cf._velocity_given:
            self.notes.append(
                f"no velocity limits given: velocities sampled in +-{default_velocity:g}"
            )
            velocity_limits = np.full(cf.nv, default_velocity)
        self.vlim = _velocity_box(
            cf.velocity_limits if velocity_limits is None else velocity_limits,
            self.nv,
            self.joint_names,
            default_velocity,
            self.notes,
            overridden=True,
        )
        self.phi = cf.parameters
        self.has_armature = False

    def _call(self, label, fn, *args, shape):
        extra = () if self.phi is None else (self.phi,)
        return self._checked(label, fn(*args, *extra), shape, args)

    def _checked(self, label, out, shape, args):
        try:
            arr = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                f"closed-form model '{self.name}': {label} returned a non-numeric value"
            ) from None
        if arr.shape != shape:
            raise InputError(
                f"closed-form model '{self.name}': {label} returned shape {arr.shape}, "
                f"expected {shape}"
            )
        if not np.all(np.isfinite(arr)):
            at = ", ".join(np.array2string(np.asarray(a), precision=4) for a in args)
            raise InputError(f"closed-form model '{self.name}': {label} is not finite at {at}")
        return arr

    def M(self, theta):
        return self._call("M(q)", self.cf.M, theta, shape=(self.nv, self.nv))

    def N(self, theta, v):
        return self._call("N(q, v)", self.cf.N, theta, v, shape=(self.nv, self.nv))

    def G(self, theta):
        return self._call("G(q)", self.cf.G, theta, shape=(self.nv,))

    def H(self, v):
        if self.cf.H is None:
            return np.zeros(self.nv)
        return self._call("H(v)", self.cf.H, v, shape=(self.nv,))

    def parameter_names(self):
        return self.cf.parameter_names

    def nominal_parameters(self):
        return self.phi.copy()

    def base_parameters(self):
        return self.phi.copy()

    def random_parameters(self, rng):
        # Positive multiples of the nominal values: the sign pattern a user's
        # model may rely on (masses > 0) is kept.
        return self.phi * rng.uniform(0.5, 1.5, self.phi.size)

    def evaluator(self, phi):
        cf, nv = self.cf, self.nv

        def f(theta, v, vr, ar):
            args = (theta, v, vr, ar)
            M = self._checked("M(q)", cf.M(theta, phi), (nv, nv), args)
            N = self._checked("N(q, v)", cf.N(theta, v, phi), (nv, nv), args)
            G = self._checked("G(q)", cf.G(theta, phi), (nv,), args)
            H = np.zeros(nv) if cf.H is None else self._checked("H(v)", cf.H(v, phi), (nv,), args)
            return M @ ar + N @ vr + G + H

        return f

    def reference_slotine_li(self, theta, v, vr, ar):
        return self.evaluator(self.phi)(theta, v, vr, ar)


def _velocity_box(vlim, nv, names, default, notes, overridden):
    arr = np.asarray(vlim, dtype=float)
    try:
        arr = np.broadcast_to(arr, (nv,)).copy()
    except ValueError:
        raise InputError(
            f"velocity limits: expected 1 or {nv} values, got shape {arr.shape}"
        ) from None
    if overridden:
        bad = np.flatnonzero(~np.isfinite(arr) | (arr <= 0))
        if bad.size:
            k = int(bad[0])
            raise InputError(
                f"velocity limit of joint '{names[k]}' is {arr[k]}: must be finite and > 0"
            )
        return arr
    out = arr.copy()
    for k in range(nv):
        if not (np.isfinite(arr[k]) and arr[k] > 0):
            notes.append(
                f"joint '{names[k]}' has no usable velocity limit ({arr[k]:g}): "
                f"sampled in +-{default:g}"
            )
            out[k] = default
    return out


# ---------------------------------------------------------------------------
# The checks
# ---------------------------------------------------------------------------


def _derivative(fun, x, d, h):
    """Directional derivative of fun at x along d, fourth-order central difference."""
    return (8 * (fun(x + h * d) - fun(x - h * d)) - (fun(x + 2 * h * d) - fun(x - 2 * h * d))) / (
        12 * h
    )


def _refine(fun, starts, lo, hi, max_evals):
    """Local maximization of fun from each start within the box [lo, hi].

    Compass (pattern) search: try +-step along each coordinate, move on any
    improvement, halve the step otherwise. It needs no gradient, which suits
    the objectives here (largest eigenvalue, 2-norm: not smooth where two
    singular values cross), and it makes no BLAS calls (OpenBLAS threads
    woken by a quasi-Newton method on tiny vectors cost more than the model
    evaluations on a loaded 2-core machine).

    Returns
    -------
    best : float
        The largest value found (-inf if none is finite).
    nfev : int
        Number of evaluations of fun.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    width = hi - lo
    best, nfev = -np.inf, 0
    for x0 in starts:
        x = np.clip(np.asarray(x0, float), lo, hi)
        fx = fun(x)
        nfev += 1
        step = 0.05 * width
        used = 0
        while used < max_evals and np.max(step / width) > 1e-7:
            moved = False
            for k in range(x.size):
                for sgn in (1.0, -1.0):
                    y = x.copy()
                    y[k] = min(max(y[k] + sgn * step[k], lo[k]), hi[k])
                    if y[k] == x[k]:
                        continue
                    fy = fun(y)
                    used += 1
                    if fy > fx:
                        x, fx, moved = y, fy, True
                        break
            if not moved:
                step = step / 2
        nfev += used
        if np.isfinite(fx):
            best = max(best, float(fx))
    return best, nfev


def _rank(Y):
    """Numerical rank of Y with its columns normalized.

    Columns at rounding level (a parameter with no effect, evaluated as a
    difference of two model evaluations) are dropped before normalizing:
    normalized, their noise would count as rank.
    """
    norms = np.linalg.norm(Y, axis=0)
    nz = norms > _RANK_RTOL * norms.max(initial=0.0)
    if not np.any(nz):
        return 0
    s = np.linalg.svd(Y[:, nz] / norms[nz], compute_uv=False)
    return int(np.sum(s > _RANK_RTOL * s[0]))


def reaching_gain_margin(k, rho: float, disturbance_bound: float) -> dict:
    """Margin of eq. (31): kr_min - (rho + D+), with kr_min = min(k) / 9.

    Parameters
    ----------
    k : array_like
        Reaching gain k of the FSMC (one value per joint) [N m or N].
    rho : float
        Bound of ||Y phi|| (eq. 22-23) [N m].
    disturbance_bound : float
        D+ of Property 5 [N m].

    Returns
    -------
    dict
        ``kr_min``, ``delta`` (= rho + D+) and ``margin``; the sufficient
        condition of eq. (31) holds when ``margin > 0``.
    """
    k = np.atleast_1d(np.asarray(k, dtype=float))
    kr_min = KF_MIN * float(np.min(k))
    delta = float(rho) + float(disturbance_bound)
    return {"k_min": float(np.min(k)), "kr_min": kr_min, "delta": delta, "margin": kr_min - delta}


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
        On a bad sample count, seed, bound or closed-form callable output.
    GainError
        On a bad reaching gain.
    """
    from ..control.base import as_gain

    tol = dict(TOLERANCES)
    if tolerances:
        unknown = set(tolerances) - set(TOLERANCES)
        if unknown:
            raise InputError(f"tolerances: unknown key(s) {sorted(unknown)}")
        tol.update(tolerances)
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

    if isinstance(model, ClosedFormModel):
        dyn = _ClosedFormDynamics(model, velocity_limits, default_velocity)
    elif hasattr(model, "model") and hasattr(model, "mass_matrix"):
        dyn = _RobotDynamics(model, velocity_limits, default_velocity)
    else:
        raise InputError(f"check_properties: {model!r} is neither a Robot nor a ClosedFormModel")
    k_gain = None if reaching_gain is None else as_gain(reaching_gain, dyn.nv, "reaching gain k")

    S, nv = int(samples), dyn.nv
    rng = np.random.default_rng(seed)
    lo, hi, vl = dyn.lo, dyn.hi, dyn.vlim
    TH = rng.uniform(lo, hi, (S, nv))
    V = rng.uniform(-vl, vl, (S, nv))
    A = rng.uniform(-vl, vl, (S, nv))  # test accelerations for the regressor identities
    is_robot = dyn.kind == "robot"
    eye = np.eye(nv)
    h = _FD_STEP

    Ms = np.empty((S, nv, nv))
    Mops = np.empty((S, nv, nv)) if is_robot else None
    Ns = np.empty((S, nv, nv))
    Nvert = np.empty((S, nv, nv))
    Gs = np.empty((S, nv))
    Grnea = np.empty((S, nv)) if is_robot else None
    Mdot = np.empty((S, nv, nv))
    cEL = np.empty((S, nv))
    if is_robot:
        p_full = len(dyn.parameter_names())
        Yfull = np.empty((S * nv, p_full))
        err_a = np.empty(S)
        err_b = np.empty(S)
        phi_rb = dyn.nominal_parameters()
        nb10 = 10 * (dyn.model.njoints - 1)
        mdl, dat = dyn.model, dyn.data
        zero = np.zeros(nv)

    for i in range(S):
        th, v = TH[i], V[i]
        M = dyn.M(th)
        Ms[i] = M
        Ns[i] = dyn.N(th, v)
        Nvert[i] = dyn.N(th, np.where(v >= 0, vl, -vl))
        Gs[i] = dyn.G(th)
        # Property 6: M' by central differences along the motion.
        nrm = float(np.linalg.norm(v))
        Md = _derivative(dyn.M, th, v / nrm, h) * nrm
        Mdot[i] = Md
        # Property 2: Euler-Lagrange Coriolis vector from M alone.
        grad = np.array([v @ _derivative(dyn.M, th, eye[k], h) @ v for k in range(nv)])
        cEL[i] = Md @ v - 0.5 * grad
        if is_robot:
            q = dyn.conf(th)
            g0 = pin.rnea(mdl, dat, q, zero, zero).copy()
            Grnea[i] = g0
            # Unsymmetrized M from RNEA columns (armature included, as in CRBA).
            Mops[i] = np.column_stack([pin.rnea(mdl, dat, q, zero, eye[j]) - g0 for j in range(nv)])
            a = A[i]
            Y = pin.computeJointTorqueRegressor(mdl, dat, q, v, a)
            tau = pin.rnea(mdl, dat, q, v, a).copy()
            scale = np.linalg.norm(tau) + 1e-300
            err_a[i] = np.linalg.norm(Y @ phi_rb[:nb10] + dyn.armature * a - tau) / scale
            cols = [Y, np.diag(v), np.diag(dyn.sgn(v))]
            if dyn.has_armature:
                cols.append(np.diag(a))
            Yf = np.hstack(cols)
            Yfull[i * nv : (i + 1) * nv] = Yf
            tau_f = dyn.robot.inverse_dynamics(q, v, a)
            err_b[i] = np.linalg.norm(Yf @ phi_rb - tau_f) / (np.linalg.norm(tau_f) + 1e-300)

    results: list[PropertyResult] = []
    notes = list(dyn.notes)
    notes.append(
        "bounds are estimates: maxima over the samples"
        + (", refined by a compass search from the 3 worst samples" if refine else "")
        + "; norms: Euclidean (vectors), induced 2-norm (matrices)"
    )
    nstart = 3

    def worst(values, n=nstart):
        return np.argsort(values)[::-1][: min(n, len(values))]

    # -- Property 1 -------------------------------------------------------
    eig = _eig_sym(Ms)
    lam_max, lam_min = eig[:, -1], eig[:, 0]
    k1, lmin = float(lam_max.max()), float(lam_min.min())
    d1 = {"k1_sampled": k1, "min_eigenvalue_sampled": lmin}
    if refine:
        r1, n1 = _refine(
            lambda x: _eig_sym(dyn.M(x))[-1], TH[worst(lam_max)], lo, hi, _REFINE_EVALS
        )
        r2, n2 = _refine(
            lambda x: -_eig_sym(dyn.M(x))[0], TH[worst(-lam_min)], lo, hi, _REFINE_EVALS
        )
        k1, lmin = max(k1, r1), min(lmin, -r2)
        d1["refine_evaluations"] = n1 + n2
    Mref = Mops if is_robot else Ms
    norms_M = _norm2(Mref)
    asym = float(np.max(_norm2(Mref - np.swapaxes(Mref, 1, 2)) / norms_M))
    errs1 = [asym / tol["symmetry"]]
    d1["asymmetry"] = asym
    if is_robot:
        crba_err = float(np.max(_norm2(Ms - Mops) / norms_M))
        d1["crba_vs_rnea_columns"] = crba_err
        errs1.append(crba_err / tol["crba_vs_rnea"])
    d1["k1"], d1["min_eigenvalue"] = k1, lmin
    pd_ok = lmin > 1e-12 * k1
    results.append(
        PropertyResult(
            "property_1",
            "M(q) symmetric positive definite, ||M(q)|| <= k1 (eq. 2)",
            passed=bool(pd_ok and max(errs1) <= 1.0),
            value=k1,
            unit="kg m^2",
            max_error=asym if not is_robot else max(asym, d1["crba_vs_rnea_columns"]),
            tolerance=tol["symmetry"],
            samples=S,
            summary=f"k1 = {k1:.4g}, min eig = {lmin:.4g}",
            details=d1,
        )
    )

    # -- Property 2 -------------------------------------------------------
    vnorm = np.linalg.norm(V, axis=1)
    nN = _norm2(Ns)
    per_unit = nN / vnorm
    nNv = _norm2(Nvert)
    k2u, k2 = float(per_unit.max()), float(nNv.max())
    d2 = {"k2_per_unit_velocity_sampled": k2u, "k2_sampled": k2}
    if refine:

        def unit_fun(x):
            u = x[nv:]
            nu = np.linalg.norm(u)
            return _norm2(dyn.N(x[:nv], u)) / nu if nu > 0 else 0.0

        def box_fun(x):
            return _norm2(dyn.N(x[:nv], x[nv:]))

        lo2, hi2 = np.concatenate([lo, -vl]), np.concatenate([hi, vl])
        Vv = np.where(V >= 0, vl, -vl)
        r1, n1 = _refine(unit_fun, np.hstack([TH, V])[worst(per_unit)], lo2, hi2, _REFINE_EVALS)
        r2, n2 = _refine(box_fun, np.hstack([TH, Vv])[worst(nNv)], lo2, hi2, _REFINE_EVALS)
        k2u, k2 = max(k2u, r1), max(k2, r2)
        d2["refine_evaluations"] = n1 + n2
    Nv = np.einsum("sij,sj->si", Ns, V)
    scale2 = _norm2(Mdot) * vnorm + np.linalg.norm(Nv, axis=1) + 1e-8 * _norm2(Ms) * vnorm**2
    cons = float(np.max(np.linalg.norm(Nv - cEL, axis=1) / scale2))
    d2.update(
        {
            "k2": k2,
            "k2_per_unit_velocity": k2u,
            "velocity_box": vl,
            "euler_lagrange_error": cons,
        }
    )
    results.append(
        PropertyResult(
            "property_2",
            "||N(q, q')|| <= k2 over the velocity box (eq. 3); N q' equals the "
            "Euler-Lagrange Coriolis vector of M",
            passed=bool(cons <= tol["coriolis_consistency"] and np.isfinite(k2)),
            value=k2,
            unit="kg m^2/s",
            max_error=cons,
            tolerance=tol["coriolis_consistency"],
            samples=S,
            summary=f"k2 = {k2:.4g} ({k2u:.4g} per rad/s)",
            details=d2,
        )
    )

    # -- Property 3 -------------------------------------------------------
    Hs = np.array([dyn.H(v) for v in V])
    nH = np.linalg.norm(Hs, axis=1)
    if is_robot:
        k3, H0 = float(np.max(np.abs(dyn.viscous))), float(np.linalg.norm(dyn.coulomb))
        how = "from the friction coefficients: k3 = max F_v, H0 = ||F_c||"
        check_set = nH, vnorm
    elif model.H is None:
        k3, H0, how = 0.0, 0.0, "no friction model given: H = 0"
        check_set = nH, vnorm
    else:
        # Estimate on one half of the samples (growth rate from H(2v) - H(v),
        # offset at v -> 0), check the bound on the other half.
        half = max(1, S // 2)
        est = V[:half]
        grow = [np.linalg.norm(dyn.H(2 * v) - dyn.H(v)) / np.linalg.norm(v) for v in est]
        k3 = float(np.max(grow))
        small = est * 1e-9
        off = [np.linalg.norm(dyn.H(v)) - k3 * np.linalg.norm(v) for v in np.vstack([est, small])]
        H0 = max(0.0, float(np.max(off)))
        how = "estimated on half of the samples, bound checked on the other half"
        check_set = (nH[half:], vnorm[half:]) if S > 1 else (nH, vnorm)
    bound = k3 * check_set[1] + H0
    excess = float(np.max((check_set[0] - bound) / np.maximum(bound, 1e-300)))
    excess = max(excess, 0.0)
    results.append(
        PropertyResult(
            "property_3",
            "||H(q')|| <= k3 ||q'|| + H0 (eq. 4)",
            passed=bool(excess <= tol["friction_bound"]),
            value=k3,
            unit="N m s/rad",
            max_error=excess,
            tolerance=tol["friction_bound"],
            samples=S,
            summary=f"k3 = {k3:.4g}, H0 = {H0:.4g}",
            details={"k3": k3, "H0": H0, "method": how, "max_H_sampled": float(nH.max())},
        )
    )

    # -- Property 4 -------------------------------------------------------
    nG = np.linalg.norm(Gs, axis=1)
    k4 = float(nG.max())
    d4 = {"k4_sampled": k4}
    if refine:
        r, n = _refine(lambda x: np.linalg.norm(dyn.G(x)), TH[worst(nG)], lo, hi, _REFINE_EVALS)
        k4 = max(k4, r)
        d4["refine_evaluations"] = n
    d4["k4"] = k4
    err4 = None
    if is_robot:
        err4 = float(
            np.max(
                np.linalg.norm(Gs - Grnea, axis=1)
                / np.maximum(np.linalg.norm(Grnea, axis=1), 1e-300 + 1e-12 * k4)
            )
        )
        d4["gravity_vs_rnea"] = err4
    results.append(
        PropertyResult(
            "property_4",
            "||G(q)|| <= k4 (eq. 5)",
            passed=bool(np.isfinite(k4) and (err4 is None or err4 <= tol["gravity_vs_rnea"])),
            value=k4,
            unit="N m",
            max_error=err4,
            tolerance=tol["gravity_vs_rnea"] if is_robot else None,
            samples=S,
            summary=f"k4 = {k4:.4g}",
            details=d4,
        )
    )

    # -- Property 5 -------------------------------------------------------
    results.append(
        PropertyResult(
            "property_5",
            "||tau_d|| <= D+ (eq. 6): an assumption on the disturbance, not checkable",
            passed=None,
            value=disturbance_bound,
            unit="N m",
            samples=0,
            summary="D+ not given"
            if disturbance_bound is None
            else f"D+ = {disturbance_bound:.4g}",
            details={"D+": disturbance_bound},
        )
    )

    # -- Property 6 -------------------------------------------------------
    Askew = Mdot - 2 * Ns
    sym = 0.5 * (Askew + np.swapaxes(Askew, 1, 2))
    scale6 = _norm2(Mdot) + 2 * nN + 1e-8 * _norm2(Ms) * vnorm
    # max_x |x^T A x| / ||x||^2 is the 2-norm of the symmetric part of A.
    r6 = _norm2(sym) / scale6
    e6 = float(np.max(r6))
    results.append(
        PropertyResult(
            "property_6",
            "x^T (M' - 2N) x = 0 for all x (eq. 7), M' by finite differences of M",
            passed=bool(e6 <= tol["skew"]),
            value=None,
            max_error=e6,
            tolerance=tol["skew"],
            samples=S,
            summary=f"max |x'(M'-2N)x| / ((||M'||+2||N||) |x|^2) = {e6:.2g}",
            details={
                "max_relative_residual": e6,
                "worst_q": TH[int(np.argmax(r6))],
                "worst_v": V[int(np.argmax(r6))],
                "fd_step": h,
            },
        )
    )

    # -- Linear parameterization -----------------------------------------
    names = dyn.parameter_names() if (is_robot or dyn.phi is not None) else None
    if is_robot:
        ea, eb = float(err_a.max()), float(err_b.max())
        rank = _rank(Yfull)
        p = Yfull.shape[1]
        results.append(
            PropertyResult(
                "linear_parameterization_a",
                "Pinocchio joint-torque regressor Y(q, q', q'') phi + armature q'' = RNEA",
                passed=bool(ea <= tol["regressor"]),
                max_error=ea,
                tolerance=tol["regressor"],
                samples=S,
                summary=f"{p - 2 * nv - (nv if dyn.has_armature else 0)} inertial parameters",
                details={"max_relative_error": ea},
            )
        )
        results.append(
            PropertyResult(
                "linear_parameterization_b",
                "[Y, diag(q'), diag(sgn q')] phi_full = inverse_dynamics with friction",
                passed=bool(eb <= tol["regressor_friction"]),
                value=float(rank),
                unit="parameters",
                max_error=eb,
                tolerance=tol["regressor_friction"],
                samples=S,
                summary=f"p = {p}, rank = {rank} (base parameters)",
                details={
                    "parameters": p,
                    "rank": rank,
                    "rank_rtol": _RANK_RTOL,
                    "parameter_names": names,
                },
            )
        )
    if names is None:
        results.append(
            PropertyResult(
                "linear_parameterization_c",
                "Slotine-Li regressor of eq. (18): not checked, the model has no parameters",
                passed=None,
                samples=0,
                summary="no parameter vector given",
            )
        )
    else:
        results.append(_check_slotine_li(dyn, names, TH, V, rng, slotine_li_samples, tol))

    # -- Reaching gain (eq. 31) ------------------------------------------
    if k_gain is not None:
        k3v = results[2].details["k3"]
        H0v = results[2].details["H0"]
        Vmax = float(np.linalg.norm(vl))
        rho = k1 * acceleration_bound + (k2 + k3v) * Vmax + H0v + k4
        D = 0.0 if disturbance_bound is None else disturbance_bound
        m = reaching_gain_margin(k_gain, rho, D)
        m.update(
            {
                "rho": rho,
                "D+": D,
                "acceleration_bound": acceleration_bound,
                "velocity_bound": Vmax,
                "rho_formula": "k1 A + (k2 + k3) V + H0 + k4",
            }
        )
        if disturbance_bound is None:
            notes.append("reaching gain: no D+ given, taken as 0")
        results.append(
            PropertyResult(
                "reaching_gain",
                "kr_min = min(k)/9 > rho + D+ (eq. 31), rho = k1 A + (k2 + k3) V + H0 + k4",
                passed=bool(m["margin"] > 0),
                value=m["margin"],
                unit="N m",
                samples=S,
                summary=(
                    f"kr_min = {m['kr_min']:.4g}, rho + D+ = {m['delta']:.4g}, "
                    f"margin = {m['margin']:.4g}"
                ),
                details=m,
            )
        )
    return PropertyReport(dyn.name, S, int(seed), results, notes)


def _check_slotine_li(dyn, names, TH, V, rng, n_samples, tol) -> PropertyResult:
    """Build Y(q, q', qr', qr'') column by column and test it (eq. 18)."""
    S, nv = TH.shape
    n = max(1, min(int(n_samples), S))
    vl = dyn.vlim
    th, v = TH[:n], V[:n]
    vr = rng.uniform(-vl, vl, (n, nv))  # qr' != q'
    ar = rng.uniform(-vl, vl, (n, nv))
    base = dyn.base_parameters()
    p = base.size
    f_base = dyn.evaluator(base)
    F0 = np.array([f_base(th[i], v[i], vr[i], ar[i]) for i in range(n)])
    Y = np.empty((n, nv, p))
    for j in range(p):
        phi = base.copy()
        phi[j] += 1.0
        fj = dyn.evaluator(phi)
        for i in range(n):
            Y[i, :, j] = fj(th[i], v[i], vr[i], ar[i]) - F0[i]
    # Y phi_nominal against the nominal model's own M qr'' + N qr' + G + H.
    phi_nom = dyn.nominal_parameters()
    ref = np.array([dyn.reference_slotine_li(th[i], v[i], vr[i], ar[i]) for i in range(n)])
    e_nom = np.linalg.norm(np.einsum("sij,j->si", Y, phi_nom) - ref, axis=1) / (
        np.linalg.norm(ref, axis=1) + 1e-300
    )
    # Linearity: f(phi1 + phi2) = f(phi1) + f(phi2) = Y phi1 + Y phi2.
    phi1, phi2 = dyn.random_parameters(rng), dyn.random_parameters(rng)
    f1, f2, f12 = dyn.evaluator(phi1), dyn.evaluator(phi2), dyn.evaluator(phi1 + phi2)
    e_lin = np.empty(n)
    e_y = np.empty(n)
    for i in range(n):
        a1 = f1(th[i], v[i], vr[i], ar[i])
        a2 = f2(th[i], v[i], vr[i], ar[i])
        a12 = f12(th[i], v[i], vr[i], ar[i])
        sc = np.linalg.norm(a1) + np.linalg.norm(a2) + 1e-300
        e_lin[i] = np.linalg.norm(a12 - a1 - a2) / sc
        e_y[i] = np.linalg.norm(Y[i] @ (phi1 + phi2) - a1 - a2) / sc
    err = float(max(e_nom.max(), e_lin.max(), e_y.max()))
    rank = _rank(Y.reshape(n * nv, p))
    return PropertyResult(
        "linear_parameterization_c",
        "Slotine-Li Y(q, q', qr', qr'') phi = M qr'' + N qr' + G + H (eq. 18), qr' != q', "
        "Y built column by column; linear in phi",
        passed=bool(err <= tol["slotine_li"]),
        value=float(rank),
        unit="parameters",
        max_error=err,
        tolerance=tol["slotine_li"],
        samples=n,
        summary=f"p = {p}, rank = {rank}",
        details={
            "parameters": p,
            "rank": rank,
            "error_nominal": float(e_nom.max()),
            "error_linearity": float(e_lin.max()),
            "error_regressor_vs_model": float(e_y.max()),
            "parameter_names": names,
        },
    )
