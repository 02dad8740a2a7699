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
  cache, which tracks this file only, can never hold a stale copy).

Anything else (model-based controllers, controller subclasses, joints of
other types, a plant that is not a :class:`~fsmc_pin.robot.Robot`) is
reported by :func:`plan` as unsupported and runs in Python.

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

from .controllers.classic import PD
from .controllers.fsmc import AdaptiveFSMC, FuzzySMC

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
# Row of each signal in the kernel's signal buffer (PD uses rows 0, 1 for e, de).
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
            self.inertia[i] = model.inertias[jid].matrix()
        self.armature = np.asarray(model.armature, dtype=float).copy()
        self.gravity = np.concatenate([model.gravity.linear, model.gravity.angular])
        if self.armature.shape != (n,):
            raise Unsupported(f"armature has shape {self.armature.shape}, expected ({n},)")
        for what, arr in (
            ("joint placement", self.rot),
            ("joint placement", self.trans),
            ("inertia", self.inertia),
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
        qi = q[i]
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
                Rw[i, r, 0] = a * J00 + b * J10 + d * J20
                Rw[i, r, 1] = a * J01 + b * J11 + d * J21
                Rw[i, r, 2] = a * J02 + b * J12 + d * J22
            px = trans[i, 0]
            py = trans[i, 1]
            pz = trans[i, 2]
            j0 = 0.0
            j1 = 0.0
            j2 = 0.0
            j3 = ax0 * v[i]
            j4 = ax1 * v[i]
            j5 = ax2 * v[i]
        else:
            for r in range(3):
                for cc in range(3):
                    Rw[i, r, cc] = rot[i, r, cc]
            px = trans[i, 0] + qi * (rot[i, 0, 0] * ax0 + rot[i, 0, 1] * ax1 + rot[i, 0, 2] * ax2)
            py = trans[i, 1] + qi * (rot[i, 1, 0] * ax0 + rot[i, 1, 1] * ax1 + rot[i, 1, 2] * ax2)
            pz = trans[i, 2] + qi * (rot[i, 2, 0] * ax0 + rot[i, 2, 1] * ax1 + rot[i, 2, 2] * ax2)
            j0 = ax0 * v[i]
            j1 = ax1 * v[i]
            j2 = ax2 * v[i]
            j3 = 0.0
            j4 = 0.0
            j5 = 0.0
        Pw[i, 0] = px
        Pw[i, 1] = py
        Pw[i, 2] = pz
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
def _loop(
    mdl,
    fv, fc, cscale, has_coulomb, limit, sat_on, center, inv_halfwidth, inv_vbound, euclidean,
    n_steps, substeps, h, T, QD, VD, AD, has_dist, D, has_noise, NQ, NV,
    ckind, kp, kd, C, gain, inv_s, inv_ds, inv_sup, alpha, cdt, ds_difference,
    theta, v, s_prev, ds,
    Q, V, TAU, TAU_CMD, SIG,
):  # fmt: skip
    """The sampling loop of simulate(); returns (status, k).

    status 0: done (k = n_steps); 1: the state diverged after integrating
    sample k (theta, v hold it); 2: a fuzzy input was NaN at sample k (the
    caller reruns in Python, which raises the controller's own error).
    """
    n = theta.size
    ws = _workspace(n)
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

    def __init__(self, arrays: ModelArrays, controller, ckind: int):
        n = arrays.parent.size
        self.arrays = arrays
        self.controller = controller
        self.ckind = ckind
        zeros = np.zeros(n)
        c = controller
        self.kp = _vec(c.kp)
        self.kd = _vec(c.kd)
        if ckind == _PD:
            self.C = self.gain = self.inv_s = self.inv_ds = self.inv_sup = zeros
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
        for what, arr in (("kp", self.kp), ("kd", self.kd), ("C", self.C), ("gain", self.gain)):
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
        if self.ckind != _PD:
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
    controller of exactly the class PD, AdaptiveFSMC or FuzzySMC
    (subclasses may change the law, so they run in Python).
    """
    kinds = {PD: _PD, AdaptiveFSMC: _FSMC, FuzzySMC: _FUZZY_SMC}
    ckind = kinds.get(type(controller))
    if ckind is None:
        name = getattr(controller, "name", type(controller).__name__)
        what = "model-based" if getattr(controller, "model_based", False) else "not compiled"
        return None, (
            f"controller '{name}' ({type(controller).__name__}) has no compiled kernel ({what}; "
            "compiled: pd, fsmc, fuzzy_smc)"
        )
    model = getattr(plant, "model", None)
    if model is None:
        return None, f"plant {plant!r} has no Pinocchio model"
    try:
        arrays = model_arrays(model)
        return Plan(arrays, controller, ckind), None
    except Unsupported as exc:
        return None, f"robot '{getattr(plant, 'name', '?')}': {exc}"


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
