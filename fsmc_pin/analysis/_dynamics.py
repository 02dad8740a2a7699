"""Providers: one interface over a Robot and a closed-form model, in joint coordinates.

The checks evaluate M, N, G, H at joint coordinates theta (nv entries;
a continuous joint as its angle) and, for the linear parameterization, on
models rebuilt from a parameter vector phi. :class:`RobotDynamics` does it
with Pinocchio, :class:`ClosedFormDynamics` with the user's callables (their
outputs checked for shape and finiteness). Both carry the sampling box
(``lo``, ``hi``, ``vlim``) and the notes on how it was chosen.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import InputError
from .closed_form import DEFAULT_VELOCITY, ClosedFormModel

__all__ = ["ClosedFormDynamics", "RobotDynamics", "velocity_box"]

# Default half-range of an unlimited prismatic joint [m].
_DEFAULT_PRISMATIC_RANGE = 1.0
# Unit parameter vectors are evaluated at base + e_i: Pinocchio's
# Inertia.FromDynamicParameters divides by the mass, so e_i alone (mass 0)
# is not representable. Base per body: m = 1 kg, mc = 0, I = identity.
_BODY_BASE = np.array([1.0, 0, 0, 0, 1.0, 0, 1.0, 0, 0, 1.0])
_DYN_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


class RobotDynamics:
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
        (self._sq, self._sv), (self._cq, self._cv) = _coordinate_indices(robot)
        self.lo, self.hi = _position_box(robot, self.notes)
        self.vlim = velocity_box(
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


class ClosedFormDynamics:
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
        self.vlim = velocity_box(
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


def velocity_box(vlim, nv, names, default, notes, overridden):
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


def _coordinate_indices(robot):
    """((q, v) indices of 1-coordinate joints, (q, v) indices of continuous joints).

    A continuous (revolute unbounded) joint has nq = 2, (cos, sin), and nv = 1.
    """
    model = robot.model
    simple_q, simple_v, cont_q, cont_v = [], [], [], []
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        if jm.nq == 1 and jm.nv == 1:
            simple_q.append(jm.idx_q)
            simple_v.append(jm.idx_v)
        elif jm.nq == 2 and jm.nv == 1:  # revolute unbounded: (cos, sin)
            cont_q.append(jm.idx_q)
            cont_v.append(jm.idx_v)
        else:
            raise InputError(
                f"robot '{robot.name}': joint '{model.names[jid]}' of type "
                f"{jm.shortname()} is not supported by the property checks"
            )
    simple = np.array(simple_q, int), np.array(simple_v, int)
    return simple, (np.array(cont_q, int), np.array(cont_v, int))


def _position_box(robot, notes: list[str]):
    """(lower, upper) sampling box [rad or m]: continuous joints the whole circle.

    Joints without usable limits get +-pi (revolute) or
    +-``_DEFAULT_PRISMATIC_RANGE`` (prismatic), with a note.
    """
    lo, hi = robot.position_limits
    lo, hi = lo.copy(), hi.copy()
    types = robot.joint_types
    names = robot.joint_names
    for k in range(robot.nv):
        if types[k] == "continuous":
            lo[k], hi[k] = -np.pi, np.pi
        elif not (np.isfinite(lo[k]) and np.isfinite(hi[k]) and lo[k] < hi[k]):
            half = _DEFAULT_PRISMATIC_RANGE if types[k] == "prismatic" else np.pi
            notes.append(
                f"joint '{names[k]}' has no usable position limits "
                f"({lo[k]:g}, {hi[k]:g}): sampled in +-{half:g}"
            )
            lo[k], hi[k] = -half, half
    return lo, hi
