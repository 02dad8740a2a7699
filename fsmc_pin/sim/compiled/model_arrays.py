"""A ``pin.Model`` of one-DoF joints as the flat arrays the compiled kernels read."""

from __future__ import annotations

import numpy as np

__all__ = ["Unsupported", "ModelArrays", "model_arrays", "REVOLUTE", "PRISMATIC"]

# Joint kinds of the kernels.
REVOLUTE = 0
PRISMATIC = 1
_PRISMATIC = PRISMATIC

_FAMILIES = {
    "JointModelRX": (REVOLUTE, False),
    "JointModelRY": (REVOLUTE, False),
    "JointModelRZ": (REVOLUTE, False),
    "JointModelRevoluteUnaligned": (REVOLUTE, False),
    "JointModelRUBX": (REVOLUTE, True),
    "JointModelRUBY": (REVOLUTE, True),
    "JointModelRUBZ": (REVOLUTE, True),
    "JointModelRevoluteUnboundedUnaligned": (REVOLUTE, True),
    "JointModelPX": (_PRISMATIC, False),
    "JointModelPY": (_PRISMATIC, False),
    "JointModelPZ": (_PRISMATIC, False),
    "JointModelPrismaticUnaligned": (_PRISMATIC, False),
}


class Unsupported(Exception):
    """The plant or controller has a feature the compiled loop does not implement."""


class ModelArrays:
    """A ``pin.Model`` of one-DoF joints as flat arrays for the kernel.

    Attributes
    ----------
    parent : ndarray of int64, shape (n,)
        Parent joint (0-based, -1: the fixed base); ``parent[i] < i``.
    kind : ndarray of int64, shape (n,)
        0 revolute (also continuous), 1 prismatic.
    axis : ndarray, shape (n, 3)
        Unit joint axis in the joint frame.
    rot, trans : ndarray, shapes (n, 3, 3) and (n, 3)
        Joint placement in the parent joint's frame (``model.jointPlacements``).
    inertia : ndarray, shape (n, 6, 6)
        Spatial inertia of each body in its joint frame (``Inertia.matrix()``,
        linear rows/columns first) [kg, kg m, kg m^2].
    armature : ndarray, shape (n,)
        Rotor inertia added to the joint-space inertia [kg m^2 or kg].
    gravity : ndarray, shape (6,)
        ``model.gravity`` as a spatial motion (linear, angular) [m/s^2].
    continuous : ndarray of bool, shape (n,)
        Continuous (unbounded revolute) joints.
    mass, lever, rot_inertia : ndarray, shapes (n,), (n, 3), (n, 3, 3)
        The same inertias as mass [kg], centre of mass in the joint frame [m]
        and rotational inertia about the centre of mass [kg m^2] (the
        world-frame kernels of the model-based controllers rotate these).
    """

    def __init__(self, model):
        n = model.njoints - 1
        if n < 1:
            raise Unsupported("model has no moving joint")
        self.parent = np.empty(n, dtype=np.int64)
        self.kind = np.empty(n, dtype=np.int64)
        self.axis = np.empty((n, 3))
        self.rot = np.empty((n, 3, 3))
        self.trans = np.empty((n, 3))
        self.inertia = np.empty((n, 6, 6))
        self.mass = np.empty(n)
        self.lever = np.empty((n, 3))
        self.rot_inertia = np.empty((n, 3, 3))
        self.continuous = np.zeros(n, dtype=bool)
        for i in range(n):
            jid = i + 1
            jm = model.joints[jid]
            name = model.names[jid]
            short = jm.shortname()
            if short not in _FAMILIES:
                raise Unsupported(f"joint '{name}' is a {short} (no compiled model)")
            if jm.nv != 1 or jm.idx_v != i:
                raise Unsupported(f"joint '{name}': velocity index {jm.idx_v} is not {i}")
            kind, continuous = _FAMILIES[short]
            # The axis is the non-zero half of the motion subspace S (constant for these joints).
            jd = jm.createData()
            q_neutral = np.array([1.0, 0.0]) if continuous else np.zeros(1)
            jm.calc(jd, q_neutral)
            S = np.asarray(jd.S, dtype=float).reshape(6)
            a = S[3:] if kind == REVOLUTE else S[:3]
            other = S[:3] if kind == REVOLUTE else S[3:]
            if np.any(other != 0) or abs(np.linalg.norm(a) - 1.0) > 1e-12:
                raise Unsupported(
                    f"joint '{name}': motion subspace {S.tolist()} is not a unit axis"
                )
            parent = int(model.parents[jid]) - 1
            if parent >= i:
                raise Unsupported(f"joint '{name}': parent {parent + 1} after the joint")
            self.parent[i] = parent
            self.kind[i] = kind
            self.axis[i] = a
            self.continuous[i] = continuous
            M = model.jointPlacements[jid]
            self.rot[i] = M.rotation
            self.trans[i] = M.translation
            Y = model.inertias[jid]
            self.inertia[i] = Y.matrix()
            self.mass[i] = Y.mass
            self.lever[i] = Y.lever
            self.rot_inertia[i] = Y.inertia
        self.armature = np.asarray(model.armature, dtype=float).copy()
        self.gravity = np.concatenate([model.gravity.linear, model.gravity.angular])
        if self.armature.shape != (n,):
            raise Unsupported(f"armature has shape {self.armature.shape}, expected ({n},)")
        for what, arr in (
            ("joint placement", self.rot),
            ("joint placement", self.trans),
            ("inertia", self.inertia),
            ("inertia", self.rot_inertia),
            ("inertia", self.lever),
            ("armature", self.armature),
            ("gravity", self.gravity),
        ):
            if not np.all(np.isfinite(arr)):
                raise Unsupported(f"model {what} is not finite")

    @property
    def args(self) -> tuple:
        """The kernel's model arguments, in order."""
        return (
            self.parent,
            self.kind,
            self.axis,
            self.rot,
            self.trans,
            self.inertia,
            self.armature,
            self.gravity,
        )

    @property
    def dyn_args(self) -> tuple:
        """The model arguments of the world-frame kernels (M, N, G, RNEA), in order."""
        return (
            self.parent,
            self.kind,
            self.axis,
            self.rot,
            self.trans,
            self.mass,
            self.lever,
            self.rot_inertia,
            self.armature,
            self.gravity,
        )


def model_arrays(model) -> ModelArrays:
    """Kernel parameters of a ``pin.Model``; raises :class:`Unsupported` with the reason."""
    return ModelArrays(model)
