"""Compiled fast path of :func:`fsmc_pin.simulate.simulate` (numba, whole closed loop).

The Python loop of :mod:`fsmc_pin.simulate` is the reference; this module
runs *the same* loop as one numba function, so that nothing but arithmetic
remains per sample:

* the plant's forward dynamics by an articulated-body algorithm
  (Featherstone's ABA in local joint frames, the structure of Pinocchio's
  ``pin.aba``) for serial or tree chains of one-DoF joints: revolute about
  any unit axis (``JointModelRX/RY/RZ``, ``RevoluteUnaligned``),
  continuous (``RUBX/RUBY/RUBZ``, ``RevoluteUnboundedUnaligned``; the loop
  carries the unwrapped angle, the joint transform uses its cos and sin) and
  prismatic (``PX/PY/PZ``, ``PrismaticUnaligned``); parameters (parents,
  joint placements, axes, spatial inertias, armature, gravity) are read
  from the ``pin.Model``;
* friction ``F_v q' + F_c sgn(q')`` (or ``tanh(q' / scale)``), the
  precomputed disturbance samples at the RK4 stage times, the zero-order
  hold, saturation, RK4 with substeps, the divergence test, the
  precomputed measurement noise and the logging into preallocated arrays,
  operation for operation as :func:`~fsmc_pin.simulate.simulate` does them;
* the model-free controllers ``pd`` (:class:`~fsmc_pin.controllers.PD`),
  ``fsmc`` (:class:`~fsmc_pin.controllers.AdaptiveFSMC`) and ``fuzzy_smc``
  (:class:`~fsmc_pin.controllers.FuzzySMC`), with the closed forms of
  Table 1 and of the kr supervisor (the <= 4 active rules, as in
  :mod:`fsmc_pin.fuzzy`; written out again here so that numba's on-disk
  cache, which tracks this file only, can never hold a stale copy);
* the model-based controllers ``smc``, ``smc_bl``, ``pd_gravity`` and
  ``ctc`` with their *nominal* model compiled beside the plant's: M (CRBA),
  the Coriolis matrix N as ``pin.computeCoriolisMatrix`` defines it, G and
  the nominal friction (:func:`dynamics_terms` exposes M, N, G, RNEA for
  the tests against Pinocchio).

Anything else (controller subclasses, a nominal model that is not a plain
Robot, joints of other types, a plant that is not a
:class:`~fsmc_pin.robot.Robot`) is reported by :func:`plan` as unsupported and runs in Python.

Verification (tests/test_compiled.py): :func:`aba` equals ``pin.aba`` to
1e-12 (relative) at random states on several arms, the fuzzy kernels equal
:func:`fsmc_pin.fuzzy.fsmc_table` / :func:`~fsmc_pin.fuzzy.supervisor_gain`,
and whole runs reproduce the Python engine's Result.

Everything is compiled on first use with ``cache=True`` (machine code kept
in ``__pycache__`` for later processes); :func:`warm_up` triggers it.
Importing this module imports numba.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np
import pinocchio as pin

from ..control.classic import PD, ComputedTorque, PDGravity
from ..control.fsmc import AdaptiveFSMC, FuzzySMC
from ..control.smc import BoundaryLayerSMC, SlidingModeController
from ..model.robot import Robot

__all__ = [
    "Unsupported",
    "ModelArrays",
    "model_arrays",
    "aba",
    "fuzzy_kernels",
    "plan",
    "Plan",
    "warm_up",
    "compile_seconds",
]

_jit = numba.njit(cache=True, nogil=True)

# Joint kinds of the kernel.
_REVOLUTE = 0
_PRISMATIC = 1
# Controller kinds of the kernel.
_PD = 0
_FSMC = 1
_FUZZY_SMC = 2
_SMC = 3  # smc and smc_bl (sgn or sat switching)
_PD_GRAVITY = 4
_CTC = 5
_COMPILED_NAMES = ("pd", "fsmc", "fuzzy_smc", "smc", "smc_bl", "pd_gravity", "ctc")
# Row of each signal in the kernel's signal buffer; a controller's names map to
# distinct rows (PD: e, de; pd_gravity: e, de, g; ctc: e, de, a; smc: s, u_eq, u_r).
_SIGNAL_ROWS = {
    "s": 0,
    "ds": 1,
    "u_eq": 2,
    "u_f": 3,
    "kf": 4,
    "kr": 5,
    "u_r": 6,
    "e": 0,
    "de": 1,
    "g": 2,
    "a": 3,
}
_N_SIGNAL_ROWS = 7

_FAMILIES = {
    "JointModelRX": (_REVOLUTE, False),
    "JointModelRY": (_REVOLUTE, False),
    "JointModelRZ": (_REVOLUTE, False),
    "JointModelRevoluteUnaligned": (_REVOLUTE, False),
    "JointModelRUBX": (_REVOLUTE, True),
    "JointModelRUBY": (_REVOLUTE, True),
    "JointModelRUBZ": (_REVOLUTE, True),
    "JointModelRevoluteUnboundedUnaligned": (_REVOLUTE, True),
    "JointModelPX": (_PRISMATIC, False),
    "JointModelPY": (_PRISMATIC, False),
    "JointModelPZ": (_PRISMATIC, False),
    "JointModelPrismaticUnaligned": (_PRISMATIC, False),
}


class Unsupported(Exception):
    """The plant or controller has a feature the compiled loop does not implement."""


# ---------------------------------------------------------------------------
# model parameters
# ---------------------------------------------------------------------------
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
            a = S[3:] if kind == _REVOLUTE else S[:3]
            other = S[:3] if kind == _REVOLUTE else S[3:]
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


# ---------------------------------------------------------------------------
# articulated-body algorithm
# ---------------------------------------------------------------------------
# Spatial vectors are (linear, angular), as in Pinocchio. Joint i's frame sits
# at (R, p) in its parent's frame (placement times joint transform). A motion m
# of the parent frame reads, in joint i's frame,
#     actInv(m) = (R^T (m_lin - p x m_ang), R^T m_ang),
# and a force f of joint i's frame reads, in the parent frame,
#     act(f) = (R f_lin, R f_ang + p x R f_lin).
# Passes as in Featherstone (2008, Table 7.1) and Pinocchio's aba(): velocities
# and bias terms root to leaves, articulated inertias leaves to root (with the
# joint's armature added to D), accelerations root to leaves with the base
# accelerating at -gravity.


@_jit
def _workspace(n):
    """Scratch arrays of the ABA for n joints (allocated once per run)."""
    return (
        np.empty((n, 3, 3)),  # 0  R of joint i in its parent's frame
        np.empty((n, 3)),  # 1  p
        np.empty((n, 6)),  # 2  spatial velocity v_i
        np.empty((n, 6)),  # 3  bias acceleration c_i = v_i x vJ_i
        np.empty((n, 6, 6)),  # 4  articulated inertia IA_i
        np.empty((n, 6)),  # 5  articulated bias force pA_i
        np.empty((n, 6)),  # 6  U_i = IA_i S_i
        np.empty(n),  # 7  D_i = S_i^T U_i + armature_i
        np.empty(n),  # 8  u_i = tau_i - S_i^T pA_i
        np.empty((n, 6)),  # 9  spatial acceleration a_i
        np.empty((6, 6)),  # 10 Ia (IA - U U^T / D)
        np.empty(6),  # 11 pa
        np.empty((5, 3, 3)),  # 12 3x3 blocks of the inertia transform
    )


@_jit
def _inertia_to_parent(Rw, Pw, i, M, IA, par, T):
    """IA[par] += X^T M X: spatial inertia M of joint i's frame in its parent's frame.

    X (actInv as a 6x6 matrix) = blockdiag(R^T) [[1, -p^], [0, 1]]. With
    M = [[A, B], [B^T, C]]: first rotate each block to R (.) R^T (A', B', C'),
    then shift by p: A'' = A', B'' = B' - A' p^,
    C'' = C' + p^ B' + (p^ B')^T - p^ A' p^  (p^ is the cross-product matrix).
    T: (5, 3, 3) scratch. Indexing only (no array views: they cost refcounting).
    """
    for blk in range(3):
        r0 = 0 if blk < 2 else 3
        c0 = 0 if blk == 0 else 3
        for r in range(3):
            for c in range(3):
                T[3, r, c] = (
                    Rw[i, r, 0] * M[r0, c0 + c]
                    + Rw[i, r, 1] * M[r0 + 1, c0 + c]
                    + Rw[i, r, 2] * M[r0 + 2, c0 + c]
                )
        for r in range(3):
            for c in range(3):
                T[blk, r, c] = (
                    T[3, r, 0] * Rw[i, c, 0] + T[3, r, 1] * Rw[i, c, 1] + T[3, r, 2] * Rw[i, c, 2]
                )
    p0 = Pw[i, 0]
    p1 = Pw[i, 1]
    p2 = Pw[i, 2]
    # T[3] = A' p^ (row r is A'[r, :] x p); T[4] = p^ B' (column c is p x B'[:, c])
    for r in range(3):
        a0 = T[0, r, 0]
        a1 = T[0, r, 1]
        a2 = T[0, r, 2]
        T[3, r, 0] = a1 * p2 - a2 * p1
        T[3, r, 1] = a2 * p0 - a0 * p2
        T[3, r, 2] = a0 * p1 - a1 * p0
    for c in range(3):
        b0 = T[1, 0, c]
        b1 = T[1, 1, c]
        b2 = T[1, 2, c]
        T[4, 0, c] = p1 * b2 - p2 * b1
        T[4, 1, c] = p2 * b0 - p0 * b2
        T[4, 2, c] = p0 * b1 - p1 * b0
    for r in range(3):
        for c in range(3):
            IA[par, r, c] += T[0, r, c]
            b = T[1, r, c] - T[3, r, c]
            IA[par, r, 3 + c] += b
            IA[par, 3 + c, r] += b
    for c in range(3):
        x0 = T[3, 0, c]
        x1 = T[3, 1, c]
        x2 = T[3, 2, c]
        pap0 = p1 * x2 - p2 * x1  # column c of p^ A' p^
        pap1 = p2 * x0 - p0 * x2
        pap2 = p0 * x1 - p1 * x0
        IA[par, 3, 3 + c] += T[2, 0, c] + T[4, 0, c] + T[4, c, 0] - pap0
        IA[par, 4, 3 + c] += T[2, 1, c] + T[4, 1, c] + T[4, c, 1] - pap1
        IA[par, 5, 3 + c] += T[2, 2, c] + T[4, 2, c] + T[4, c, 2] - pap2


@_jit
def _joint_placement(i, kind, axis, rot, trans, qi, R, p):
    """R (3x3), p (3) = placement of joint i's frame in its parent's frame at coordinate qi.

    Revolute: R = rot Rodrigues(axis, qi), p = trans; prismatic: R = rot,
    p = trans + qi rot axis.
    """
    ax0 = axis[i, 0]
    ax1 = axis[i, 1]
    ax2 = axis[i, 2]
    if kind[i] == _REVOLUTE:
        # Rodrigues: cos 1 + sin a^ + (1 - cos) a a^T
        c = math.cos(qi)
        s = math.sin(qi)
        t = 1.0 - c
        J00 = c + t * ax0 * ax0
        J01 = t * ax0 * ax1 - s * ax2
        J02 = t * ax0 * ax2 + s * ax1
        J10 = t * ax0 * ax1 + s * ax2
        J11 = c + t * ax1 * ax1
        J12 = t * ax1 * ax2 - s * ax0
        J20 = t * ax0 * ax2 - s * ax1
        J21 = t * ax1 * ax2 + s * ax0
        J22 = c + t * ax2 * ax2
        for r in range(3):
            a = rot[i, r, 0]
            b = rot[i, r, 1]
            d = rot[i, r, 2]
            R[r, 0] = a * J00 + b * J10 + d * J20
            R[r, 1] = a * J01 + b * J11 + d * J21
            R[r, 2] = a * J02 + b * J12 + d * J22
            p[r] = trans[i, r]
    else:
        for r in range(3):
            for cc in range(3):
                R[r, cc] = rot[i, r, cc]
            p[r] = trans[i, r] + qi * (rot[i, r, 0] * ax0 + rot[i, r, 1] * ax1 + rot[i, r, 2] * ax2)


@_jit
def _aba_into(mdl, q, v, tau, out, ws):
    """out = q'' of M(q) q'' + C(q, q') q' + G(q) = tau (ABA; q: joint coordinates)."""
    parent, kind, axis, rot, trans, inertia, armature, gravity = mdl
    Rw, Pw, Vw, Cw, IA, PA, Uw, Dw, uw, Aw, Ia, pa, T = ws
    n = parent.size
    # -- pass 1: joint transforms, velocities, bias terms ---------------------
    for i in range(n):
        ax0 = axis[i, 0]
        ax1 = axis[i, 1]
        ax2 = axis[i, 2]
        _joint_placement(i, kind, axis, rot, trans, q[i], Rw[i], Pw[i])
        px = Pw[i, 0]
        py = Pw[i, 1]
        pz = Pw[i, 2]
        if kind[i] == _REVOLUTE:
            j0 = 0.0
            j1 = 0.0
            j2 = 0.0
            j3 = ax0 * v[i]
            j4 = ax1 * v[i]
            j5 = ax2 * v[i]
        else:
            j0 = ax0 * v[i]
            j1 = ax1 * v[i]
            j2 = ax2 * v[i]
            j3 = 0.0
            j4 = 0.0
            j5 = 0.0
        par = parent[i]
        if par < 0:
            w0, w1, w2, w3, w4, w5 = j0, j1, j2, j3, j4, j5
        else:
            r00, r01, r02 = Rw[i, 0, 0], Rw[i, 0, 1], Rw[i, 0, 2]
            r10, r11, r12 = Rw[i, 1, 0], Rw[i, 1, 1], Rw[i, 1, 2]
            r20, r21, r22 = Rw[i, 2, 0], Rw[i, 2, 1], Rw[i, 2, 2]
            m3 = Vw[par, 3]
            m4 = Vw[par, 4]
            m5 = Vw[par, 5]
            l0 = Vw[par, 0] - (py * m5 - pz * m4)
            l1 = Vw[par, 1] - (pz * m3 - px * m5)
            l2 = Vw[par, 2] - (px * m4 - py * m3)
            w0 = r00 * l0 + r10 * l1 + r20 * l2 + j0
            w1 = r01 * l0 + r11 * l1 + r21 * l2 + j1
            w2 = r02 * l0 + r12 * l1 + r22 * l2 + j2
            w3 = r00 * m3 + r10 * m4 + r20 * m5 + j3
            w4 = r01 * m3 + r11 * m4 + r21 * m5 + j4
            w5 = r02 * m3 + r12 * m4 + r22 * m5 + j5
        Vw[i, 0] = w0
        Vw[i, 1] = w1
        Vw[i, 2] = w2
        Vw[i, 3] = w3
        Vw[i, 4] = w4
        Vw[i, 5] = w5
        # c = v x vJ, motion cross product (w x l' + l x w', w x w')
        Cw[i, 0] = w4 * j2 - w5 * j1 + w1 * j5 - w2 * j4
        Cw[i, 1] = w5 * j0 - w3 * j2 + w2 * j3 - w0 * j5
        Cw[i, 2] = w3 * j1 - w4 * j0 + w0 * j4 - w1 * j3
        Cw[i, 3] = w4 * j5 - w5 * j4
        Cw[i, 4] = w5 * j3 - w3 * j5
        Cw[i, 5] = w3 * j4 - w4 * j3
        # IA = I; h = I v; pA = v x* h, force cross product (w x f, w x n + l x f)
        for r in range(6):
            for cc in range(6):
                IA[i, r, cc] = inertia[i, r, cc]
        for r in range(6):
            pa[r] = (
                inertia[i, r, 0] * w0
                + inertia[i, r, 1] * w1
                + inertia[i, r, 2] * w2
                + inertia[i, r, 3] * w3
                + inertia[i, r, 4] * w4
                + inertia[i, r, 5] * w5
            )
        h0, h1, h2, h3, h4, h5 = pa[0], pa[1], pa[2], pa[3], pa[4], pa[5]
        PA[i, 0] = w4 * h2 - w5 * h1
        PA[i, 1] = w5 * h0 - w3 * h2
        PA[i, 2] = w3 * h1 - w4 * h0
        PA[i, 3] = w4 * h5 - w5 * h4 + w1 * h2 - w2 * h1
        PA[i, 4] = w5 * h3 - w3 * h5 + w2 * h0 - w0 * h2
        PA[i, 5] = w3 * h4 - w4 * h3 + w0 * h1 - w1 * h0

    # -- pass 2: articulated inertias and bias forces, leaves to root ----------
    for i in range(n - 1, -1, -1):
        off = 3 if kind[i] == _REVOLUTE else 0  # S = (0, a) revolute, (a, 0) prismatic
        ax0 = axis[i, 0]
        ax1 = axis[i, 1]
        ax2 = axis[i, 2]
        for r in range(6):
            Uw[i, r] = IA[i, r, off] * ax0 + IA[i, r, off + 1] * ax1 + IA[i, r, off + 2] * ax2
        D = Uw[i, off] * ax0 + Uw[i, off + 1] * ax1 + Uw[i, off + 2] * ax2 + armature[i]
        u = tau[i] - (PA[i, off] * ax0 + PA[i, off + 1] * ax1 + PA[i, off + 2] * ax2)
        Dw[i] = D
        uw[i] = u
        par = parent[i]
        if par < 0:
            continue
        Dinv = 1.0 / D
        for r in range(6):
            Ur = Uw[i, r] * Dinv
            for cc in range(6):
                Ia[r, cc] = IA[i, r, cc] - Ur * Uw[i, cc]
        ud = u * Dinv
        for r in range(6):
            acc = PA[i, r]
            for cc in range(6):
                acc += Ia[r, cc] * Cw[i, cc]
            pa[r] = acc + Uw[i, r] * ud
        _inertia_to_parent(Rw, Pw, i, Ia, IA, par, T)
        r00, r01, r02 = Rw[i, 0, 0], Rw[i, 0, 1], Rw[i, 0, 2]
        r10, r11, r12 = Rw[i, 1, 0], Rw[i, 1, 1], Rw[i, 1, 2]
        r20, r21, r22 = Rw[i, 2, 0], Rw[i, 2, 1], Rw[i, 2, 2]
        f0 = r00 * pa[0] + r01 * pa[1] + r02 * pa[2]
        f1 = r10 * pa[0] + r11 * pa[1] + r12 * pa[2]
        f2 = r20 * pa[0] + r21 * pa[1] + r22 * pa[2]
        n0 = r00 * pa[3] + r01 * pa[4] + r02 * pa[5]
        n1 = r10 * pa[3] + r11 * pa[4] + r12 * pa[5]
        n2 = r20 * pa[3] + r21 * pa[4] + r22 * pa[5]
        px = Pw[i, 0]
        py = Pw[i, 1]
        pz = Pw[i, 2]
        PA[par, 0] += f0
        PA[par, 1] += f1
        PA[par, 2] += f2
        PA[par, 3] += n0 + (py * f2 - pz * f1)
        PA[par, 4] += n1 + (pz * f0 - px * f2)
        PA[par, 5] += n2 + (px * f1 - py * f0)

    # -- pass 3: accelerations, root to leaves (base at -gravity) ------------
    for i in range(n):
        px = Pw[i, 0]
        py = Pw[i, 1]
        pz = Pw[i, 2]
        par = parent[i]
        if par < 0:
            m0 = -gravity[0]
            m1 = -gravity[1]
            m2 = -gravity[2]
            m3 = -gravity[3]
            m4 = -gravity[4]
            m5 = -gravity[5]
        else:
            m0 = Aw[par, 0]
            m1 = Aw[par, 1]
            m2 = Aw[par, 2]
            m3 = Aw[par, 3]
            m4 = Aw[par, 4]
            m5 = Aw[par, 5]
        r00, r01, r02 = Rw[i, 0, 0], Rw[i, 0, 1], Rw[i, 0, 2]
        r10, r11, r12 = Rw[i, 1, 0], Rw[i, 1, 1], Rw[i, 1, 2]
        r20, r21, r22 = Rw[i, 2, 0], Rw[i, 2, 1], Rw[i, 2, 2]
        l0 = m0 - (py * m5 - pz * m4)
        l1 = m1 - (pz * m3 - px * m5)
        l2 = m2 - (px * m4 - py * m3)
        a0 = r00 * l0 + r10 * l1 + r20 * l2 + Cw[i, 0]
        a1 = r01 * l0 + r11 * l1 + r21 * l2 + Cw[i, 1]
        a2 = r02 * l0 + r12 * l1 + r22 * l2 + Cw[i, 2]
        a3 = r00 * m3 + r10 * m4 + r20 * m5 + Cw[i, 3]
        a4 = r01 * m3 + r11 * m4 + r21 * m5 + Cw[i, 4]
        a5 = r02 * m3 + r12 * m4 + r22 * m5 + Cw[i, 5]
        acc = (
            Uw[i, 0] * a0
            + Uw[i, 1] * a1
            + Uw[i, 2] * a2
            + Uw[i, 3] * a3
            + Uw[i, 4] * a4
            + Uw[i, 5] * a5
        )
        qdd = (uw[i] - acc) / Dw[i]
        if kind[i] == _REVOLUTE:
            a3 += axis[i, 0] * qdd
            a4 += axis[i, 1] * qdd
            a5 += axis[i, 2] * qdd
        else:
            a0 += axis[i, 0] * qdd
            a1 += axis[i, 1] * qdd
            a2 += axis[i, 2] * qdd
        Aw[i, 0] = a0
        Aw[i, 1] = a1
        Aw[i, 2] = a2
        Aw[i, 3] = a3
        Aw[i, 4] = a4
        Aw[i, 5] = a5
        out[i] = qdd


@_jit
def _aba_batch(mdl, Q, V, TAU, OUT):
    ws = _workspace(Q.shape[1])
    for k in range(Q.shape[0]):
        _aba_into(mdl, Q[k], V[k], TAU[k], OUT[k], ws)


def aba(arrays: ModelArrays, theta, v, tau) -> np.ndarray:
    """Joint accelerations by the compiled ABA (for tests and checks).

    Parameters
    ----------
    arrays : ModelArrays
        From :func:`model_arrays`.
    theta, v, tau : array_like, shape (nv,) or (m, nv)
        Joint coordinates [rad or m] (continuous joints as angles), velocities
        [rad/s or m/s] and torques [N m or N]; rows are independent states.

    Returns
    -------
    ndarray, same shape as theta
        q'' [rad/s^2 or m/s^2] of ``M q'' + C q' + G = tau`` (no friction).
    """
    Q = np.atleast_2d(np.asarray(theta, dtype=float))
    V = np.atleast_2d(np.asarray(v, dtype=float))
    TAU = np.atleast_2d(np.asarray(tau, dtype=float))
    Q, V, TAU = (np.ascontiguousarray(x) for x in np.broadcast_arrays(Q, V, TAU))
    out = np.empty_like(Q)
    _aba_batch(arrays.args, Q, V, TAU, out)
    return out.reshape(np.shape(theta))


# ---------------------------------------------------------------------------
# nominal-model terms of the model-based controllers: M, N, G, RNEA
# ---------------------------------------------------------------------------
# These run once per controller sample on the controller's own nominal model.
# They work in the world (base) frame, as Pinocchio's computeCoriolisMatrix
# does, so that N is Pinocchio's factorization of the Coriolis/centrifugal
# forces and not merely some matrix with the same N q' (SMC multiplies N by
# qr' != q'). For joint i: J_i is its motion axis in the world frame, v_i the
# body's world-frame spatial velocity (parent's plus J_i q'_i), dJ_i = v_i x J_i,
# Y_i the body's world-frame spatial inertia and
#     B_i x = 1/2 (v_i x* (Y_i x) - Y_i (v_i x x) + x x* (Y_i v_i)),
# the body's Coriolis "bias" map (Echeandia & Wensing 2021; Pinocchio's
# oYcrb.variation(v/2) plus its force-cross term). With Yc_i, Bc_i the sums of
# Y and B over the subtree of joint i (composite, as in CRBA):
#     M[i, j] = J_i . Yc_j J_j                        (j in subtree(i)),
#     N[i, j] = J_i . (Yc_j dJ_j + Bc_j J_j)          (j in subtree(i)),
#     N[i, j] = (Yc_i J_i) . dJ_j + (Bc_i^T J_i) . J_j (j a strict ancestor of i),
# zero for joints on different branches; G_i = J_i . Yc_i (-gravity). RNEA in
# the same frame: a_i = a_parent + J_i q''_i + dJ_i q'_i (base at -gravity),
# f_i = Y_i a_i + v_i x* (Y_i v_i), tau_i = J_i . (sum of f over the subtree)
# plus armature_i q''_i (Pinocchio's rnea adds the armature term too).


@_jit
def _dyn_workspace(n):
    """Scratch arrays of the world-frame kernels for n joints (allocated once per run)."""
    return (
        np.empty((n, 3, 3)),  # 0  oR: joint frame orientation in the world
        np.empty((n, 3)),  # 1  op: joint frame origin in the world
        np.empty((n, 6)),  # 2  J: motion axis (world)
        np.empty((n, 6)),  # 3  ov: spatial velocity (world)
        np.empty((n, 6)),  # 4  dJ = ov x J
        np.empty((n, 6, 6)),  # 5  Yb: body inertia (world)
        np.empty((n, 6, 6)),  # 6  Yc: composite inertia of the subtree
        np.empty((n, 6, 6)),  # 7  Bc: composite Coriolis bias map of the subtree
        np.empty((n, 6)),  # 8  per-joint 6-vectors (f_j, then RNEA forces)
        np.empty((n, 6)),  # 9  RNEA accelerations
        np.empty((6, 6)),  # 10 scratch: v x as a matrix
        np.empty(6),  # 11 scratch 6-vector
        np.empty((n, n)),  # 12 M
        np.empty((n, n)),  # 13 N
        np.empty(n),  # 14 G
        np.empty(6),  # 15 scratch 6-vector
    )


@_jit
def _add_hat(X, r0, c0, f, x0, x1, x2):
    """X[r0:r0+3, c0:c0+3] += f x^ (x^: the cross-product matrix of x)."""
    X[r0, c0 + 1] -= f * x2
    X[r0, c0 + 2] += f * x1
    X[r0 + 1, c0] += f * x2
    X[r0 + 1, c0 + 2] -= f * x0
    X[r0 + 2, c0] -= f * x1
    X[r0 + 2, c0 + 1] += f * x0


@_jit
def _world_kinematics(dm, q, v, dws, with_bias):
    """Fill oR, op, J, ov, dJ, Yb, Yc (and Bc if with_bias) at (q, q'); q: joint coordinates."""
    parent, kind, axis, rot, trans, mass, lever, rot_inertia, armature, gravity = dm
    oR, op, J, ov, dJ, Yb, Yc, Bc = dws[:8]
    X = dws[10]
    w6 = dws[11]
    n = parent.size
    for i in range(n):
        ax0 = axis[i, 0]
        ax1 = axis[i, 1]
        ax2 = axis[i, 2]
        par = parent[i]
        # Local placement (R, p) of the joint frame in its parent's frame.
        _joint_placement(i, kind, axis, rot, trans, q[i], X, w6)
        # World placement: oR = oR_par R, op = op_par + oR_par p.
        if par < 0:
            for r in range(3):
                op[i, r] = w6[r]
                for cc in range(3):
                    oR[i, r, cc] = X[r, cc]
        else:
            for r in range(3):
                op[i, r] = op[par, r] + (
                    oR[par, r, 0] * w6[0] + oR[par, r, 1] * w6[1] + oR[par, r, 2] * w6[2]
                )
                for cc in range(3):
                    oR[i, r, cc] = (
                        oR[par, r, 0] * X[0, cc]
                        + oR[par, r, 1] * X[1, cc]
                        + oR[par, r, 2] * X[2, cc]
                    )
        # J = oM_i.act(S): revolute (op x oR a, oR a), prismatic (oR a, 0).
        u0 = oR[i, 0, 0] * ax0 + oR[i, 0, 1] * ax1 + oR[i, 0, 2] * ax2
        u1 = oR[i, 1, 0] * ax0 + oR[i, 1, 1] * ax1 + oR[i, 1, 2] * ax2
        u2 = oR[i, 2, 0] * ax0 + oR[i, 2, 1] * ax1 + oR[i, 2, 2] * ax2
        if kind[i] == _REVOLUTE:
            p0 = op[i, 0]
            p1 = op[i, 1]
            p2 = op[i, 2]
            J[i, 0] = p1 * u2 - p2 * u1
            J[i, 1] = p2 * u0 - p0 * u2
            J[i, 2] = p0 * u1 - p1 * u0
            J[i, 3] = u0
            J[i, 4] = u1
            J[i, 5] = u2
        else:
            J[i, 0] = u0
            J[i, 1] = u1
            J[i, 2] = u2
            J[i, 3] = 0.0
            J[i, 4] = 0.0
            J[i, 5] = 0.0
        # World-frame spatial velocities add along the chain.
        for r in range(6):
            ov[i, r] = J[i, r] * v[i] if par < 0 else ov[par, r] + J[i, r] * v[i]
        l0, l1, l2, w0, w1, w2 = ov[i, 0], ov[i, 1], ov[i, 2], ov[i, 3], ov[i, 4], ov[i, 5]
        j0, j1, j2, j3, j4, j5 = J[i, 0], J[i, 1], J[i, 2], J[i, 3], J[i, 4], J[i, 5]
        # dJ = ov x J (motion cross product: (w x l' + l x w', w x w'))
        dJ[i, 0] = w1 * j2 - w2 * j1 + l1 * j5 - l2 * j4
        dJ[i, 1] = w2 * j0 - w0 * j2 + l2 * j3 - l0 * j5
        dJ[i, 2] = w0 * j1 - w1 * j0 + l0 * j4 - l1 * j3
        dJ[i, 3] = w1 * j5 - w2 * j4
        dJ[i, 4] = w2 * j3 - w0 * j5
        dJ[i, 5] = w0 * j4 - w1 * j3
        # Body inertia in the world: mass m, centre c = oR lever + op, I = oR Ic oR^T;
        # matrix [[m 1, -m c^], [m c^, I - m c^ c^]] (linear first, as Inertia.matrix()).
        m = mass[i]
        cx = (
            op[i, 0]
            + oR[i, 0, 0] * lever[i, 0]
            + oR[i, 0, 1] * lever[i, 1]
            + oR[i, 0, 2] * lever[i, 2]
        )
        cy = (
            op[i, 1]
            + oR[i, 1, 0] * lever[i, 0]
            + oR[i, 1, 1] * lever[i, 1]
            + oR[i, 1, 2] * lever[i, 2]
        )
        cz = (
            op[i, 2]
            + oR[i, 2, 0] * lever[i, 0]
            + oR[i, 2, 1] * lever[i, 1]
            + oR[i, 2, 2] * lever[i, 2]
        )
        for r in range(3):
            for cc in range(3):
                X[r, cc] = (
                    rot_inertia[i, r, 0] * oR[i, cc, 0]
                    + rot_inertia[i, r, 1] * oR[i, cc, 1]
                    + rot_inertia[i, r, 2] * oR[i, cc, 2]
                )  # Ic oR^T
        for r in range(3):
            for cc in range(3):
                Yb[i, 3 + r, 3 + cc] = (
                    oR[i, r, 0] * X[0, cc] + oR[i, r, 1] * X[1, cc] + oR[i, r, 2] * X[2, cc]
                )
        cc2 = cx * cx + cy * cy + cz * cz
        cvec = (cx, cy, cz)
        for r in range(3):
            for cc in range(3):
                Yb[i, r, cc] = m if r == cc else 0.0
                # -m c^ c^ = m (|c|^2 1 - c c^T)
                Yb[i, 3 + r, 3 + cc] += m * ((cc2 if r == cc else 0.0) - cvec[r] * cvec[cc])
        mcx = m * cx
        mcy = m * cy
        mcz = m * cz
        # m c^ (bottom left) and its transpose -m c^ (top right)
        Yb[i, 3, 0] = 0.0
        Yb[i, 3, 1] = -mcz
        Yb[i, 3, 2] = mcy
        Yb[i, 4, 0] = mcz
        Yb[i, 4, 1] = 0.0
        Yb[i, 4, 2] = -mcx
        Yb[i, 5, 0] = -mcy
        Yb[i, 5, 1] = mcx
        Yb[i, 5, 2] = 0.0
        for r in range(3):
            for cc in range(3):
                Yb[i, cc, 3 + r] = Yb[i, 3 + r, cc]
        for r in range(6):
            for cc in range(6):
                Yc[i, r, cc] = Yb[i, r, cc]
        if with_bias:
            # X = (ov x) as a matrix: [[w^, l^], [0, w^]].
            for r in range(6):
                for cc in range(6):
                    X[r, cc] = 0.0
            _add_hat(X, 0, 0, 1.0, w0, w1, w2)
            _add_hat(X, 0, 3, 1.0, l0, l1, l2)
            _add_hat(X, 3, 3, 1.0, w0, w1, w2)
            # h = Y ov (the body's momentum)
            for r in range(6):
                acc = 0.0
                for cc in range(6):
                    acc += Yb[i, r, cc] * ov[i, cc]
                w6[r] = acc
            # B = 1/2 (ov x* Y - Y ov x), with ov x* = -(ov x)^T ...
            for r in range(6):
                for cc in range(6):
                    acc = 0.0
                    for k in range(6):
                        acc -= X[k, r] * Yb[i, k, cc] + Yb[i, r, k] * X[k, cc]
                    Bc[i, r, cc] = 0.5 * acc
            # ... + the map x -> 1/2 x x* h = 1/2 [[0, -hl^], [-hl^, -ha^]] x.
            B = Bc[i]
            _add_hat(B, 0, 3, -0.5, w6[0], w6[1], w6[2])
            _add_hat(B, 3, 0, -0.5, w6[0], w6[1], w6[2])
            _add_hat(B, 3, 3, -0.5, w6[3], w6[4], w6[5])
    # Composite sums, leaves to root (a parent's index is below its children's).
    for i in range(n - 1, -1, -1):
        par = parent[i]
        if par < 0:
            continue
        for r in range(6):
            for cc in range(6):
                Yc[par, r, cc] += Yc[i, r, cc]
        if with_bias:
            for r in range(6):
                for cc in range(6):
                    Bc[par, r, cc] += Bc[i, r, cc]


@_jit
def _mass_into(dm, dws, M):
    """M(q) (symmetric, armature on the diagonal) after _world_kinematics."""
    parent = dm[0]
    armature = dm[8]
    J = dws[2]
    Yc = dws[6]
    w6 = dws[11]
    n = parent.size
    for i in range(n):
        for j in range(n):
            M[i, j] = 0.0
    for j in range(n):
        for r in range(6):
            acc = 0.0
            for cc in range(6):
                acc += Yc[j, r, cc] * J[j, cc]
            w6[r] = acc
        i = j
        while i >= 0:
            x = 0.0
            for r in range(6):
                x += J[i, r] * w6[r]
            M[i, j] = x
            M[j, i] = x
            i = parent[i]
        M[j, j] += armature[j]


@_jit
def _coriolis_into(dm, dws, N):
    """Pinocchio's Coriolis matrix N(q, q') after _world_kinematics(with_bias=True)."""
    parent = dm[0]
    J, dJ, Yc, Bc, F, ya, bt = dws[2], dws[4], dws[6], dws[7], dws[8], dws[11], dws[15]
    n = parent.size
    for i in range(n):
        for j in range(n):
            N[i, j] = 0.0
    for j in range(n):
        # f_j = Yc_j dJ_j + Bc_j J_j; N[i, j] = J_i . f_j for i = j and its ancestors.
        for r in range(6):
            acc = 0.0
            for cc in range(6):
                acc += Yc[j, r, cc] * dJ[j, cc] + Bc[j, r, cc] * J[j, cc]
            F[j, r] = acc
        i = j
        while i >= 0:
            x = 0.0
            for r in range(6):
                x += J[i, r] * F[j, r]
            N[i, j] = x
            i = parent[i]
    for i in range(n):
        # N[i, j] = (Yc_i J_i) . dJ_j + (Bc_i^T J_i) . J_j for the strict ancestors j.
        j = parent[i]
        if j < 0:
            continue
        for r in range(6):
            a = 0.0
            b = 0.0
            for cc in range(6):
                a += Yc[i, r, cc] * J[i, cc]
                b += Bc[i, cc, r] * J[i, cc]
            ya[r] = a
            bt[r] = b
        while j >= 0:
            x = 0.0
            for r in range(6):
                x += ya[r] * dJ[j, r] + bt[r] * J[j, r]
            N[i, j] = x
            j = parent[j]


@_jit
def _gravity_into(dm, dws, G):
    """G(q) = J_i . Yc_i (-gravity) after _world_kinematics."""
    parent = dm[0]
    gravity = dm[9]
    J = dws[2]
    Yc = dws[6]
    for i in range(parent.size):
        x = 0.0
        for r in range(6):
            acc = 0.0
            for cc in range(6):
                acc -= Yc[i, r, cc] * gravity[cc]
            x += J[i, r] * acc
        G[i] = x


@_jit
def _rnea_into(dm, v, a, dws, out):
    """tau = M a + N q' + G (Pinocchio's rnea, armature included) after _world_kinematics."""
    parent = dm[0]
    armature = dm[8]
    gravity = dm[9]
    J, ov, dJ, Yb, F, A, w6 = dws[2], dws[3], dws[4], dws[5], dws[8], dws[9], dws[11]
    n = parent.size
    for i in range(n):
        par = parent[i]
        for r in range(6):
            base = -gravity[r] if par < 0 else A[par, r]
            A[i, r] = base + J[i, r] * a[i] + dJ[i, r] * v[i]
        # f = Y a + ov x* (Y ov), ov x* f = (w x fl, w x fa + l x fl)
        for r in range(6):
            acc = 0.0
            for cc in range(6):
                acc += Yb[i, r, cc] * ov[i, cc]
            w6[r] = acc
        l0, l1, l2, w0, w1, w2 = ov[i, 0], ov[i, 1], ov[i, 2], ov[i, 3], ov[i, 4], ov[i, 5]
        h0, h1, h2, h3, h4, h5 = w6[0], w6[1], w6[2], w6[3], w6[4], w6[5]
        for r in range(6):
            acc = 0.0
            for cc in range(6):
                acc += Yb[i, r, cc] * A[i, cc]
            F[i, r] = acc
        F[i, 0] += w1 * h2 - w2 * h1
        F[i, 1] += w2 * h0 - w0 * h2
        F[i, 2] += w0 * h1 - w1 * h0
        F[i, 3] += w1 * h5 - w2 * h4 + l1 * h2 - l2 * h1
        F[i, 4] += w2 * h3 - w0 * h5 + l2 * h0 - l0 * h2
        F[i, 5] += w0 * h4 - w1 * h3 + l0 * h1 - l1 * h0
    for i in range(n - 1, -1, -1):
        x = 0.0
        for r in range(6):
            x += J[i, r] * F[i, r]
        out[i] = x + armature[i] * a[i]
        par = parent[i]
        if par >= 0:
            for r in range(6):
                F[par, r] += F[i, r]


@_jit
def _terms_batch(dm, Q, V, A, M, N, G, TAU):
    dws = _dyn_workspace(Q.shape[1])
    for k in range(Q.shape[0]):
        _world_kinematics(dm, Q[k], V[k], dws, True)
        _mass_into(dm, dws, M[k])
        _coriolis_into(dm, dws, N[k])
        _gravity_into(dm, dws, G[k])
        _rnea_into(dm, V[k], A[k], dws, TAU[k])


def dynamics_terms(arrays: ModelArrays, theta, v, a):
    """M, N, G and RNEA of the compiled model-based kernels (for tests and checks).

    Parameters
    ----------
    arrays : ModelArrays
        From :func:`model_arrays`.
    theta, v, a : array_like, shape (nv,) or (m, nv)
        Joint coordinates [rad or m] (continuous joints as angles), velocities
        [rad/s or m/s] and accelerations [rad/s^2 or m/s^2]; rows are
        independent states.

    Returns
    -------
    M : ndarray, shape (..., nv, nv)
        Joint-space inertia (CRBA, armature included, symmetric).
    N : ndarray, shape (..., nv, nv)
        Coriolis/centrifugal matrix as ``pin.computeCoriolisMatrix`` defines it.
    G : ndarray, shape (..., nv)
        Generalized gravity [N m or N].
    tau : ndarray, shape (..., nv)
        ``M a + N v + G`` by RNEA (``pin.rnea``; no friction).
    """
    Q = np.atleast_2d(np.asarray(theta, dtype=float))
    V = np.atleast_2d(np.asarray(v, dtype=float))
    A = np.atleast_2d(np.asarray(a, dtype=float))
    Q, V, A = (np.ascontiguousarray(x) for x in np.broadcast_arrays(Q, V, A))
    m, n = Q.shape
    M = np.empty((m, n, n))
    N = np.empty((m, n, n))
    G = np.empty((m, n))
    TAU = np.empty((m, n))
    _terms_batch(arrays.dyn_args, Q, V, A, M, N, G, TAU)
    if np.ndim(theta) == 1:
        return M[0], N[0], G[0], TAU[0]
    return M, N, G, TAU


# ---------------------------------------------------------------------------
# fuzzy kernels (closed forms of the <= 4 active rules; see fsmc_pin.fuzzy)
# ---------------------------------------------------------------------------
@_jit
def _table(x, y):
    """Table 1 (center average) at normalized (s, s'), not NaN."""
    x = min(max(x, -1.0), 1.0)
    y = min(max(y, -1.0), 1.0)
    # With clipped inputs two adjacent sets i, i + 1 (0..6) are active per
    # input, with degrees 1 - fx and fx: four rules fire at most.
    ax = (x + 1.0) * 3.0
    ay = (y + 1.0) * 3.0
    i = min(int(ax), 5)
    j = min(int(ay), 5)
    fx = ax - i
    fy = ay - j
    num = 0.0
    den = 0.0
    for a in range(2):
        mx = fx if a == 1 else 1.0 - fx
        for b in range(2):
            my = fy if b == 1 else 1.0 - fy
            wgt = min(mx, my)
            k = min(max(i + a + j + b - 6, -3), 3)  # output set clamp(i_s + i_ds)
            num += wgt * (k / 3.0)
            den += wgt
    return num / den


@_jit
def _kf(x):
    """Exact centroid of the supervisor's aggregated Z/S/M/B set at normalized s, not NaN.

    Two adjacent output sets m, m + 1 fire with heights h1 = 1 - f, h2 = f;
    their union is the polygon (p - w, 0), (p - w h2, h1), (p + w min, h1),
    (p + w max, h2), (p + w (1 + h1), h2), (p + 2w, 0), p = m w, cut to [0, 1].
    """
    a = min(abs(x), 1.0) * 3.0
    m = min(int(a), 2)
    h2 = a - m
    h1 = 1.0 - h2
    w = 1.0 / 3.0
    p = m * w
    lo = min(h1, h2)
    hi = max(h1, h2)
    px = (p - w, p - w * h2, p + w * lo, p + w * hi, p + w * (1.0 + h1), p + 2.0 * w)
    py = (0.0, h1, h1, h2, h2, 0.0)
    area = 0.0
    moment = 0.0
    for k in range(5):
        xa = px[k]
        xb = px[k + 1]
        if xb <= xa:
            continue
        ya = py[k]
        yb = py[k + 1]
        slope = (yb - ya) / (xb - xa)
        ca = max(xa, 0.0)
        cb = min(xb, 1.0)
        if cb <= ca:
            continue
        fa = ya + slope * (ca - xa)
        fb = ya + slope * (cb - xa)
        d = cb - ca
        area += d * (fa + fb) * 0.5
        moment += d / 6.0 * (ca * (2.0 * fa + fb) + cb * (fa + 2.0 * fb))
    return moment / area


@_jit
def _fuzzy_batch(s, ds, table, kf):
    for i in range(s.size):
        table[i] = _table(s[i], ds[i])
        kf[i] = _kf(s[i])


def fuzzy_kernels(s, ds):
    """(table, kf) of the compiled kernels on 1-D float inputs (no NaN), for tests."""
    s = np.ascontiguousarray(s, dtype=float)
    ds = np.ascontiguousarray(ds, dtype=float)
    table = np.empty_like(s)
    kf = np.empty_like(s)
    _fuzzy_batch(s, ds, table, kf)
    return table, kf


# ---------------------------------------------------------------------------
# the closed loop
# ---------------------------------------------------------------------------
@_jit
def _friction_into(vel, fv, fc, cscale, has_coulomb, out):
    # H(q') as simulate.friction(): F_v q' (+ F_c tanh(q' / scale) or F_c sgn(q')).
    for i in range(vel.size):
        x = vel[i]
        if not has_coulomb:
            out[i] = fv[i] * x
        elif cscale > 0:
            out[i] = fv[i] * x + fc[i] * math.tanh(x / cscale)
        else:
            sg = 1.0 if x > 0 else (-1.0 if x < 0 else (0.0 if x == 0 else x))
            out[i] = fv[i] * x + fc[i] * sg


@_jit
def _model_based_into(
    ckind, dm, dws, qm, vm, QD, VD, AD, k, kp, kd, C, gain, phi, use_phi,
    nfv, nfc, ncscale, qr_d, qr_dd, fr, TAU_CMD, SIG,
):  # fmt: skip
    """TAU_CMD[k] and the signals of smc / smc_bl / pd_gravity / ctc on the nominal model.

    The operations and their order are those of the classes' ``_compute``
    (controllers/smc.py, controllers/classic.py); M, N, G, RNEA are the
    world-frame kernels above on the nominal model ``dm`` at the measured
    (qm, vm); H is the nominal friction (Robot._friction: F_v q' + F_c sgn(q')
    or tanh(q' / scale)).
    """
    n = qm.size
    M, N, G = dws[12], dws[13], dws[14]
    if ckind == _SMC:
        for i in range(n):
            e = QD[k, i] - qm[i]
            de = VD[k, i] - vm[i]
            ce = C[i] * e
            SIG[0, k, i] = ce + de  # s
            qr_d[i] = VD[k, i] + ce  # eq. (19)
            qr_dd[i] = AD[k, i] + C[i] * de
        _world_kinematics(dm, qm, vm, dws, True)
        _mass_into(dm, dws, M)
        _coriolis_into(dm, dws, N)
        _gravity_into(dm, dws, G)
        _friction_into(vm, nfv, nfc, ncscale, True, fr)
        for i in range(n):
            mq = 0.0
            nq = 0.0
            for j in range(n):
                mq += M[i, j] * qr_dd[j]
                nq += N[i, j] * qr_d[j]
            u_eq = mq + nq + G[i] + fr[i]
            s = SIG[0, k, i]
            if use_phi:
                # np.clip(s / phi, -1, 1), NaN passing through
                sw = s / phi[i]
                if sw < -1.0:
                    sw = -1.0
                elif sw > 1.0:
                    sw = 1.0
            else:
                # np.sign: sgn(0) = 0, NaN passing through
                sw = 1.0 if s > 0 else (-1.0 if s < 0 else (0.0 if s == 0 else s))
            u_r = gain[i] * sw
            SIG[2, k, i] = u_eq
            SIG[6, k, i] = u_r
            TAU_CMD[k, i] = u_eq + u_r
    elif ckind == _PD_GRAVITY:
        _world_kinematics(dm, qm, vm, dws, False)
        _gravity_into(dm, dws, G)
        for i in range(n):
            e = QD[k, i] - qm[i]
            de = VD[k, i] - vm[i]
            SIG[0, k, i] = e
            SIG[1, k, i] = de
            SIG[2, k, i] = G[i]
            TAU_CMD[k, i] = (kp[i] * e + kd[i] * de) + G[i]
    else:  # _CTC: rnea(q, q', qd'' + kd E' + kp E) + H(q')
        for i in range(n):
            e = QD[k, i] - qm[i]
            de = VD[k, i] - vm[i]
            SIG[0, k, i] = e
            SIG[1, k, i] = de
            qr_dd[i] = AD[k, i] + kd[i] * de + kp[i] * e
            SIG[3, k, i] = qr_dd[i]
        _world_kinematics(dm, qm, vm, dws, False)
        _rnea_into(dm, vm, qr_dd, dws, qr_d)
        _friction_into(vm, nfv, nfc, ncscale, True, fr)
        for i in range(n):
            TAU_CMD[k, i] = qr_d[i] + fr[i]


@_jit
def _loop(
    mdl,
    fv, fc, cscale, has_coulomb, limit, sat_on, center, inv_halfwidth, inv_vbound, euclidean,
    n_steps, substeps, h, T, QD, VD, AD, has_dist, D, has_noise, NQ, NV,
    ckind, kp, kd, C, gain, inv_s, inv_ds, inv_sup, alpha, cdt, ds_difference,
    dm, nfv, nfc, ncscale, phi, use_phi,
    theta, v, s_prev, ds,
    Q, V, TAU, TAU_CMD, SIG,
):  # fmt: skip
    """The sampling loop of simulate(); returns (status, k).

    status 0: done (k = n_steps); 1: the state diverged after integrating
    sample k (theta, v hold it); 2: a fuzzy input was NaN at sample k (the
    caller reruns in Python, which raises the controller's own error).
    dm, nfv, nfc, ncscale: the nominal model and its friction (model-based
    controllers only); phi, use_phi: the boundary layer of smc_bl.
    """
    n = theta.size
    ws = _workspace(n)
    dws = _dyn_workspace(n) if ckind >= _SMC else _dyn_workspace(1)
    qr_d = np.empty(n)
    qr_dd = np.empty(n)
    tau = np.empty(n)
    qm = np.empty(n)
    vm = np.empty(n)
    fr = np.empty(n)
    f0 = np.empty(n)
    fm = np.empty(n)
    f1 = np.empty(n)
    net = np.empty(n)
    a1 = np.empty(n)
    a2 = np.empty(n)
    a3 = np.empty(n)
    a4 = np.empty(n)
    v2 = np.empty(n)
    v3 = np.empty(n)
    v4 = np.empty(n)
    q2 = np.empty(n)
    q3 = np.empty(n)
    q4 = np.empty(n)
    h2 = 0.5 * h
    h6 = h / 6.0
    j = 0  # index into the half-step disturbance grid
    for k in range(n_steps + 1):
        # -- controller at t_k on the measured state ---------------------------
        for i in range(n):
            if has_noise:
                qm[i] = theta[i] + NQ[k, i]
                vm[i] = v[i] + NV[k, i]
            else:
                qm[i] = theta[i]
                vm[i] = v[i]
        if ckind == _PD:
            for i in range(n):
                e = QD[k, i] - qm[i]
                de = VD[k, i] - vm[i]
                SIG[0, k, i] = e
                SIG[1, k, i] = de
                TAU_CMD[k, i] = kp[i] * e + kd[i] * de
        elif ckind >= _SMC:
            _model_based_into(
                ckind, dm, dws, qm, vm, QD, VD, AD, k, kp, kd, C, gain, phi, use_phi,
                nfv, nfc, ncscale, qr_d, qr_dd, fr, TAU_CMD, SIG,
            )  # fmt: skip
        else:
            for i in range(n):
                e = QD[k, i] - qm[i]
                de = VD[k, i] - vm[i]
                s = C[i] * e + de
                if k == 0:
                    ds[i] = 0.0  # no difference yet: s'(0) = 0
                else:
                    d = (s - s_prev[i]) / cdt
                    if k == 1 and ds_difference:
                        ds[i] = d
                    else:
                        ds[i] += alpha * (d - ds[i])
                s_prev[i] = s
                xs = s * inv_s[i]
                xd = ds[i] * inv_ds[i]
                if xs != xs or xd != xd:
                    return 2, k
                table = _table(xs, xd)
                if ckind == _FSMC:
                    xk = s * inv_sup[i]
                    if xk != xk:
                        return 2, k
                    kf = _kf(xk)
                    kr = gain[i] * kf
                    SIG[4, k, i] = kf
                else:
                    kr = gain[i]
                u_eq = kp[i] * e + kd[i] * de
                u_f = -table
                u_r = kr * u_f
                SIG[0, k, i] = s
                SIG[1, k, i] = ds[i]
                SIG[2, k, i] = u_eq
                SIG[3, k, i] = u_f
                SIG[5, k, i] = kr
                SIG[6, k, i] = u_r
                TAU_CMD[k, i] = u_eq - u_r
        # -- saturation, zero-order hold, logging --------------------------------
        for i in range(n):
            x = TAU_CMD[k, i]
            if sat_on:
                # np.minimum(np.maximum(x, -lim), lim), NaN passing through
                if x < -limit[i]:
                    x = -limit[i]
                elif x > limit[i]:
                    x = limit[i]
            tau[i] = x
            TAU[k, i] = x
            Q[k, i] = theta[i]
            V[k, i] = v[i]
        if k == n_steps:
            break
        # -- RK4 substeps, the disturbance at the stage times -------------------
        for _ in range(substeps):
            for i in range(n):
                if has_dist:
                    f0[i] = tau[i] - D[j, i]
                    fm[i] = tau[i] - D[j + 1, i]
                    f1[i] = tau[i] - D[j + 2, i]
                else:
                    f0[i] = tau[i]
                    fm[i] = tau[i]
                    f1[i] = tau[i]
            j += 2
            _friction_into(v, fv, fc, cscale, has_coulomb, fr)
            for i in range(n):
                net[i] = f0[i] - fr[i]
            _aba_into(mdl, theta, v, net, a1, ws)
            for i in range(n):
                v2[i] = v[i] + h2 * a1[i]
                q2[i] = theta[i] + h2 * v[i]
            _friction_into(v2, fv, fc, cscale, has_coulomb, fr)
            for i in range(n):
                net[i] = fm[i] - fr[i]
            _aba_into(mdl, q2, v2, net, a2, ws)
            for i in range(n):
                v3[i] = v[i] + h2 * a2[i]
                q3[i] = theta[i] + h2 * v2[i]
            _friction_into(v3, fv, fc, cscale, has_coulomb, fr)
            for i in range(n):
                net[i] = fm[i] - fr[i]
            _aba_into(mdl, q3, v3, net, a3, ws)
            for i in range(n):
                v4[i] = v[i] + h * a3[i]
                q4[i] = theta[i] + h * v3[i]
            _friction_into(v4, fv, fc, cscale, has_coulomb, fr)
            for i in range(n):
                net[i] = f1[i] - fr[i]
            _aba_into(mdl, q4, v4, net, a4, ws)
            for i in range(n):
                dq = h6 * (v[i] + 2.0 * (v2[i] + v3[i]) + v4[i])
                theta[i] = theta[i] + dq
                v[i] = v[i] + h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i])
        # -- divergence (NaN fails every comparison, so it is caught too) --------
        for i in range(n):
            if not (abs(v[i]) * inv_vbound[i] <= 1.0):
                return 1, k
            if not (abs(theta[i] - center[i]) * inv_halfwidth[i] <= 1.0):
                return 1, k
            if not euclidean and not math.isfinite(theta[i]):
                return 1, k
    return 0, n_steps


# ---------------------------------------------------------------------------
# Python side: what is supported, argument marshalling, write-back
# ---------------------------------------------------------------------------
def _vec(x) -> np.ndarray:
    # C-contiguous, writeable float64: numba compiles one specialization only for
    # that layout (a read-only or strided array would trigger another compile).
    return np.require(x, dtype=np.float64, requirements=("C", "W"))


class Plan:
    """A supported (plant, controller) pair, ready to run the compiled loop.

    Built by :func:`plan`; :meth:`run` is called by
    :func:`~fsmc_pin.simulate.simulate` with the arrays it has precomputed.
    """

    def __init__(self, arrays: ModelArrays, controller, ckind: int, nominal=None):
        n = arrays.parent.size
        self.arrays = arrays
        self.controller = controller
        self.ckind = ckind
        zeros = np.zeros(n)
        c = controller
        self.kp = _vec(c.kp)
        self.kd = _vec(c.kd)
        # The nominal model (model-based controllers); otherwise the plant's arrays
        # stand in, unused, so that the kernel has one signature (one compile).
        self.nominal = arrays if nominal is None else nominal[0]
        if nominal is None:
            self.nfv = self.nfc = zeros
            self.ncscale = 0.0
        else:
            rob = nominal[1]
            self.nfv = _vec(rob.viscous)
            self.nfc = _vec(rob.coulomb)
            self.ncscale = float(rob.coulomb_velocity_scale)
        self.phi = zeros
        self.use_phi = False
        if ckind in (_PD, _PD_GRAVITY, _CTC):
            self.C = self.gain = self.inv_s = self.inv_ds = self.inv_sup = zeros
            self.alpha = 0.0
            self.ds_difference = False
        elif ckind == _SMC:
            self.C = _vec(c.C)
            self.gain = _vec(c.k)
            if c.phi is not None:
                self.phi = _vec(c.phi)
                self.use_phi = True
            self.inv_s = self.inv_ds = self.inv_sup = zeros
            self.alpha = 0.0
            self.ds_difference = False
        else:
            # The controllers' private reciprocals are read (not recomputed from
            # s_scale etc.) so that the kernel multiplies by exactly what they use.
            self.C = _vec(c.C)
            self.gain = _vec(c.k if ckind == _FSMC else c.kr)
            self.inv_s = _vec(c._inv_s)
            self.inv_ds = _vec(c._inv_ds)
            self.inv_sup = _vec(c._inv_sup) if ckind == _FSMC else zeros
            self.alpha = float(c.alpha)
            self.ds_difference = c.ds_init == "difference"
        self.cdt = float(c.dt)
        self.signal_names = tuple(c.signal_names)
        for what, arr in (
            ("kp", self.kp),
            ("kd", self.kd),
            ("C", self.C),
            ("gain", self.gain),
            ("phi", self.phi),
            ("nominal viscous friction", self.nfv),
            ("nominal Coulomb friction", self.nfc),
        ):
            if arr.shape != (n,):
                raise Unsupported(f"controller {what} has shape {arr.shape}, expected ({n},)")

    def run(self, *, theta, v, T, QD, VD, AD, D, NQ, NV, Q, V, TAU, TAU_CMD, **plant):
        """Run the loop, filling Q, V, TAU, TAU_CMD in place.

        ``plant`` holds fv, fc, cscale, has_coulomb, limit, sat_on, center,
        inv_halfwidth, inv_vbound, euclidean, n_steps, substeps, h as
        :func:`~fsmc_pin.simulate.simulate` computes them.

        Returns
        -------
        status : int
            0 done, 1 diverged after integrating sample ``k``, 2 a fuzzy input
            was NaN at sample ``k`` (nothing usable: rerun in Python).
        k : int
        theta, v : ndarray
            Final state (the diverged one for status 1).
        signals : list of (name, ndarray)
            The controller's signal buffers.
        """
        n = theta.size
        theta = _vec(theta).copy()
        v = _vec(v).copy()
        s_prev = np.zeros(n)
        ds = np.zeros(n)
        SIG = np.zeros((_N_SIGNAL_ROWS, T.size, n))
        has_dist = D is not None
        has_noise = NQ is not None
        dummy = np.zeros((1, n))
        p = plant
        status, k = _loop(
            self.arrays.args,
            _vec(p["fv"]),
            _vec(p["fc"]),
            float(p["cscale"]),
            bool(p["has_coulomb"]),
            _vec(p["limit"]),
            bool(p["sat_on"]),
            _vec(p["center"]),
            _vec(p["inv_halfwidth"]),
            _vec(p["inv_vbound"]),
            bool(p["euclidean"]),
            int(p["n_steps"]),
            int(p["substeps"]),
            float(p["h"]),
            _vec(T),
            _vec(QD),
            _vec(VD),
            _vec(AD),
            has_dist,
            _vec(D) if has_dist else dummy,
            has_noise,
            _vec(NQ) if has_noise else dummy,
            _vec(NV) if has_noise else dummy,
            int(self.ckind),
            self.kp,
            self.kd,
            self.C,
            self.gain,
            self.inv_s,
            self.inv_ds,
            self.inv_sup,
            self.alpha,
            self.cdt,
            bool(self.ds_difference),
            self.nominal.dyn_args,
            self.nfv,
            self.nfc,
            self.ncscale,
            self.phi,
            bool(self.use_phi),
            theta,
            v,
            s_prev,
            ds,
            Q,
            V,
            TAU,
            TAU_CMD,
            SIG,
        )
        status = int(status)
        k = int(k)
        if status != 2:
            self._write_back(SIG, k, s_prev, ds)
        return status, k, theta, v, [(name, SIG[_SIGNAL_ROWS[name]]) for name in self.signal_names]

    def _write_back(self, SIG, k, s_prev, ds):
        """Leave the controller in the state the Python loop leaves it in (k + 1 calls)."""
        c = self.controller
        for name in self.signal_names:
            c.signals[name][:] = SIG[_SIGNAL_ROWS[name], k]
        if self.ckind in (_FSMC, _FUZZY_SMC):
            c._s_prev[:] = s_prev
            c._ds[:] = ds
            c._calls = k + 1
            c._table[:] = -SIG[_SIGNAL_ROWS["u_f"], k]
            if self.ckind == _FSMC:
                c._kf[:] = SIG[_SIGNAL_ROWS["kf"], k]


def plan(plant, controller):
    """(Plan, None) if the compiled loop supports the pair, else (None, reason).

    Supported: a plant whose ``pin.Model`` has only one-DoF revolute,
    continuous or prismatic joints (any axis, serial or tree), and a
    controller of exactly the class PD, AdaptiveFSMC, FuzzySMC,
    SlidingModeController, BoundaryLayerSMC, PDGravity or ComputedTorque
    (subclasses may change the law, so they run in Python). A model-based
    controller's nominal model (its ``robot``, never the plant) must be a
    :class:`~fsmc_pin.robot.Robot` of the same kind of joints and the
    plant's joint count.
    """
    kinds = {
        PD: _PD,
        AdaptiveFSMC: _FSMC,
        FuzzySMC: _FUZZY_SMC,
        SlidingModeController: _SMC,
        BoundaryLayerSMC: _SMC,
        PDGravity: _PD_GRAVITY,
        ComputedTorque: _CTC,
    }
    ckind = kinds.get(type(controller))
    name = getattr(controller, "name", type(controller).__name__)
    if ckind is None:
        what = "model-based" if getattr(controller, "model_based", False) else "not compiled"
        return None, (
            f"controller '{name}' ({type(controller).__name__}) has no compiled kernel ({what}; "
            "compiled: " + ", ".join(_COMPILED_NAMES) + ")"
        )
    model = getattr(plant, "model", None)
    if model is None:
        return None, f"plant {plant!r} has no Pinocchio model"
    try:
        arrays = model_arrays(model)
    except Unsupported as exc:
        return None, f"robot '{getattr(plant, 'name', '?')}': {exc}"
    nominal = None
    if ckind >= _SMC:
        rob = getattr(controller, "robot", None)
        if type(rob) is not Robot:
            # A Robot subclass may compute M, N, G or H differently.
            return None, (
                f"controller '{name}': its nominal model is a {type(rob).__name__}, "
                "not a Robot (compiled: Robot's own M, N, G, H)"
            )
        try:
            nom = model_arrays(rob.model)
        except Unsupported as exc:
            return None, f"controller '{name}': nominal model '{rob.name}': {exc}"
        if nom.parent.size != arrays.parent.size:
            return None, (
                f"controller '{name}': nominal model '{rob.name}' has {nom.parent.size} "
                f"joints, the plant {arrays.parent.size}"
            )
        nominal = (nom, rob)
    try:
        return Plan(arrays, controller, ckind, nominal), None
    except Unsupported as exc:
        return None, f"controller '{name}': {exc}"


_COMPILE_SECONDS: float | None = None


def compile_seconds() -> float | None:
    """Seconds the first :func:`warm_up` of this process took (compile or cache load)."""
    return _COMPILE_SECONDS


def warm_up() -> float:
    """Compile (or load from the on-disk cache) the loop once per process; returns seconds.

    Runs the kernel on a one-joint pendulum for one sample with argument types
    identical to :meth:`Plan.run`'s, so a later run never compiles.
    """
    global _COMPILE_SECONDS
    if _COMPILE_SECONDS is not None:
        return 0.0
    t0 = time.perf_counter()
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "j")
    model.appendBodyToJoint(jid, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())

    class _Shim:
        nv = 1
        joint_names = ["j"]

    ctrl = PD(_Shim(), kp=1.0, kd=1.0)
    one = np.ones(1)
    zero = np.zeros(1)
    grid = np.zeros((2, 1))
    Plan(model_arrays(model), ctrl, _PD).run(
        theta=zero,
        v=zero,
        T=np.array([0.0, 1e-3]),
        QD=grid,
        VD=grid,
        AD=grid,
        D=None,
        NQ=None,
        NV=None,
        Q=np.empty((2, 1)),
        V=np.empty((2, 1)),
        TAU=np.empty((2, 1)),
        TAU_CMD=np.empty((2, 1)),
        fv=zero,
        fc=zero,
        cscale=0.0,
        has_coulomb=False,
        limit=one,
        sat_on=True,
        center=zero,
        inv_halfwidth=zero,
        inv_vbound=one,
        euclidean=True,
        n_steps=1,
        substeps=1,
        h=1e-3,
    )
    _COMPILE_SECONDS = time.perf_counter() - t0
    return _COMPILE_SECONDS
