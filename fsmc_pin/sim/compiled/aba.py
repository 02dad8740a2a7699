"""The articulated-body algorithm, compiled (numba): the plant's forward dynamics.

Featherstone's ABA in local joint frames, the structure of Pinocchio's
``pin.aba``, for serial or tree chains of one-DoF joints (revolute about
any unit axis, continuous, prismatic). Verified against ``pin.aba`` to
1e-12 (tests/sim/test_compiled.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .model_arrays import REVOLUTE, ModelArrays

__all__ = ["aba"]

# Numba increfs each array argument and tuple member on entry (~26 in aba_into)
# and decrefs it after its last use, atomic operations that cost about a third
# of a call on scara3 unless its refcount pruning can pair them up. It can here
# because nothing can exit early: error_model="numpy" (a zero D gives inf/nan,
# as pin.aba does, instead of a raise), the helpers inlined (a call has an error
# exit), no array views or aliases in the loops, and _hold at the end.
_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
_inline = numba.njit(nogil=True, error_model="numpy", inline="always")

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
def aba_workspace(n):
    """Scratch arrays of the ABA for n joints (allocated once per run)."""
    return (
        np.empty((n, 3, 3)),  # 0  R of joint i in its parent's frame
        np.empty((n, 3)),  # 1  p
        np.empty((n, 6)),  # 2  spatial velocity v_i
        np.empty((n, 6)),  # 3  bias acceleration c_i = v_i x vJ_i
        np.empty((n, 6, 6)),  # 4  articulated inertia IA_i (only where 13 is set)
        np.empty((n, 6)),  # 5  articulated bias force pA_i
        np.empty((n, 6)),  # 6  U_i = IA_i S_i
        np.empty(n),  # 7  D_i = S_i^T U_i + armature_i
        np.empty(n),  # 8  u_i = tau_i - S_i^T pA_i
        np.empty((n, 6)),  # 9  spatial acceleration a_i
        np.empty((6, 6)),  # 10 Ia (IA - U U^T / D)
        np.empty(6),  # 11 pa
        np.empty((6, 3, 3)),  # 12 3x3 blocks of the inertia transform
        np.empty(n, dtype=np.bool_),  # 13 a child has added to IA_i
    )


@_inline
def _inertia_to_parent(Rw, Pw, i, M, IA, inertia, h, par, T):
    """IA[par] = (IA if h else inertia)[par] + X^T M X: M (symmetric) in the parent's frame.

    M is given in joint i's frame; X (actInv as a 6x6 matrix) is
    blockdiag(R^T) [[1, -p^], [0, 1]]. With M = [[A, B], [B^T, C]]: first
    rotate each block to R (.) R^T (A', B', C'), then shift by p: A'' = A',
    B'' = B' - A' p^,
    C'' = C' + p^ B' + (p^ B')^T - p^ A' p^  (p^ is the cross-product matrix).
    A', A'', C', C'' and p^ A' p^ are symmetric: one triangle is computed and
    mirrored (about half the products of two generic 6x6 matrix products).
    T: (6, 3, 3) scratch. Indexing only: an array view or alias costs refcounting.
    """
    r00, r01, r02 = Rw[i, 0, 0], Rw[i, 0, 1], Rw[i, 0, 2]
    r10, r11, r12 = Rw[i, 1, 0], Rw[i, 1, 1], Rw[i, 1, 2]
    r20, r21, r22 = Rw[i, 2, 0], Rw[i, 2, 1], Rw[i, 2, 2]
    # T[0..2] = A R^T, B R^T, C R^T
    for blk in range(3):
        r0 = 0 if blk < 2 else 3
        c0 = 0 if blk == 0 else 3
        for r in range(3):
            m0 = M[r0 + r, c0]
            m1 = M[r0 + r, c0 + 1]
            m2 = M[r0 + r, c0 + 2]
            T[blk, r, 0] = m0 * r00 + m1 * r01 + m2 * r02
            T[blk, r, 1] = m0 * r10 + m1 * r11 + m2 * r12
            T[blk, r, 2] = m0 * r20 + m1 * r21 + m2 * r22
    # T[3..5] = A', B', C' (R times T[0..2]; A', C' from their upper triangles)
    for blk in range(3):
        for c in range(3):
            t0 = T[blk, 0, c]
            t1 = T[blk, 1, c]
            t2 = T[blk, 2, c]
            T[3 + blk, 0, c] = r00 * t0 + r01 * t1 + r02 * t2
            if blk == 1 or c > 0:
                T[3 + blk, 1, c] = r10 * t0 + r11 * t1 + r12 * t2
                if blk == 1 or c > 1:
                    T[3 + blk, 2, c] = r20 * t0 + r21 * t1 + r22 * t2
            if blk != 1:
                for r in range(c):
                    T[3 + blk, c, r] = T[3 + blk, r, c]
    p0 = Pw[i, 0]
    p1 = Pw[i, 1]
    p2 = Pw[i, 2]
    # T[0] = E = A' p^ (row r is A'[r, :] x p); T[1] = F = p^ B' (column c is p x B'[:, c])
    for r in range(3):
        a0 = T[3, r, 0]
        a1 = T[3, r, 1]
        a2 = T[3, r, 2]
        T[0, r, 0] = a1 * p2 - a2 * p1
        T[0, r, 1] = a2 * p0 - a0 * p2
        T[0, r, 2] = a0 * p1 - a1 * p0
    for c in range(3):
        b0 = T[4, 0, c]
        b1 = T[4, 1, c]
        b2 = T[4, 2, c]
        T[1, 0, c] = p1 * b2 - p2 * b1
        T[1, 1, c] = p2 * b0 - p0 * b2
        T[1, 2, c] = p0 * b1 - p1 * b0
    # T[2] = p^ E (column c is p x E[:, c]), upper triangle
    for c in range(3):
        x0 = T[0, 0, c]
        x1 = T[0, 1, c]
        x2 = T[0, 2, c]
        T[2, 0, c] = p1 * x2 - p2 * x1
        T[2, 1, c] = p2 * x0 - p0 * x2
        T[2, 2, c] = p0 * x1 - p1 * x0
    for r in range(3):
        for c in range(3):
            b = (IA[par, r, 3 + c] if h else inertia[par, r, 3 + c]) + (T[4, r, c] - T[0, r, c])
            IA[par, r, 3 + c] = b
            IA[par, 3 + c, r] = b
        for c in range(r, 3):
            a = (IA[par, r, c] if h else inertia[par, r, c]) + T[3, r, c]
            IA[par, r, c] = a
            IA[par, c, r] = a
            x = (IA[par, 3 + r, 3 + c] if h else inertia[par, 3 + r, 3 + c]) + (
                T[5, r, c] + T[1, r, c] + T[1, c, r] - T[2, r, c]
            )
            IA[par, 3 + r, 3 + c] = x
            IA[par, 3 + c, 3 + r] = x


@_inline
def _placement(i, kind, axis, rot, trans, qi):
    """(R row by row, p): placement of joint i's frame in its parent's frame at coordinate qi.

    Revolute: R = rot Rodrigues(axis, qi), p = trans; prismatic: R = rot,
    p = trans + qi rot axis. Scalars, not arrays: no refcounting when inlined.
    """
    ax0 = axis[i, 0]
    ax1 = axis[i, 1]
    ax2 = axis[i, 2]
    a00, a01, a02 = rot[i, 0, 0], rot[i, 0, 1], rot[i, 0, 2]
    a10, a11, a12 = rot[i, 1, 0], rot[i, 1, 1], rot[i, 1, 2]
    a20, a21, a22 = rot[i, 2, 0], rot[i, 2, 1], rot[i, 2, 2]
    if kind[i] != REVOLUTE:
        return (
            a00, a01, a02, a10, a11, a12, a20, a21, a22,
            trans[i, 0] + qi * (a00 * ax0 + a01 * ax1 + a02 * ax2),
            trans[i, 1] + qi * (a10 * ax0 + a11 * ax1 + a12 * ax2),
            trans[i, 2] + qi * (a20 * ax0 + a21 * ax1 + a22 * ax2),
        )  # fmt: skip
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
    return (
        a00 * J00 + a01 * J10 + a02 * J20,
        a00 * J01 + a01 * J11 + a02 * J21,
        a00 * J02 + a01 * J12 + a02 * J22,
        a10 * J00 + a11 * J10 + a12 * J20,
        a10 * J01 + a11 * J11 + a12 * J21,
        a10 * J02 + a11 * J12 + a12 * J22,
        a20 * J00 + a21 * J10 + a22 * J20,
        a20 * J01 + a21 * J11 + a22 * J21,
        a20 * J02 + a21 * J12 + a22 * J22,
        trans[i, 0],
        trans[i, 1],
        trans[i, 2],
    )


@_inline
def _aba_placement(i, kind, axis, rot, trans, qi):
    """_placement, skipping the zeros of J for a revolute joint about +-z (most URDF joints).

    Equal to _placement up to rounding (J22 = c + (1 - c) is taken as 1); kept
    out of _placement so that the model terms (terms.py) stay as they were.
    """
    if kind[i] != REVOLUTE or axis[i, 0] != 0.0 or axis[i, 1] != 0.0:
        return _placement(i, kind, axis, rot, trans, qi)
    c = math.cos(qi)
    s = math.sin(qi) * axis[i, 2]
    a00, a01, a02 = rot[i, 0, 0], rot[i, 0, 1], rot[i, 0, 2]
    a10, a11, a12 = rot[i, 1, 0], rot[i, 1, 1], rot[i, 1, 2]
    a20, a21, a22 = rot[i, 2, 0], rot[i, 2, 1], rot[i, 2, 2]
    return (
        a00 * c + a01 * s, a01 * c - a00 * s, a02,
        a10 * c + a11 * s, a11 * c - a10 * s, a12,
        a20 * c + a21 * s, a21 * c - a20 * s, a22,
        trans[i, 0], trans[i, 1], trans[i, 2],
    )  # fmt: skip


@_jit
def joint_placement(i, kind, axis, rot, trans, qi, R, p):
    """R (3x3), p (3) = placement of joint i's frame in its parent's frame at coordinate qi.

    Revolute: R = rot Rodrigues(axis, qi), p = trans; prismatic: R = rot,
    p = trans + qi rot axis.
    """
    x = _placement(i, kind, axis, rot, trans, qi)
    for r in range(3):
        for cc in range(3):
            R[r, cc] = x[3 * r + cc]
        p[r] = x[9 + r]


@_jit
def _hold(*arrays):
    """Nothing; a last use of the arrays passed (see aba_into)."""


@_jit
def aba_into(mdl, q, v, tau, out, ws):
    """out = q'' of M(q) q'' + C(q, q') q' + G(q) = tau (ABA; q: joint coordinates)."""
    parent, kind, axis, rot, trans, inertia, armature, gravity = mdl
    Rw, Pw, Vw, Cw, IA, PA, Uw, Dw, uw, Aw, Ia, pa, T, has = ws
    n = parent.size
    # -- pass 1: joint transforms, velocities, bias terms ---------------------
    for i in range(n):
        ax0 = axis[i, 0]
        ax1 = axis[i, 1]
        ax2 = axis[i, 2]
        r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz = _aba_placement(
            i, kind, axis, rot, trans, q[i]
        )
        Rw[i, 0, 0], Rw[i, 0, 1], Rw[i, 0, 2] = r00, r01, r02
        Rw[i, 1, 0], Rw[i, 1, 1], Rw[i, 1, 2] = r10, r11, r12
        Rw[i, 2, 0], Rw[i, 2, 1], Rw[i, 2, 2] = r20, r21, r22
        Pw[i, 0], Pw[i, 1], Pw[i, 2] = px, py, pz
        vi = v[i]
        if kind[i] == REVOLUTE:
            j0, j1, j2, j3, j4, j5 = 0.0, 0.0, 0.0, ax0 * vi, ax1 * vi, ax2 * vi
        else:
            j0, j1, j2, j3, j4, j5 = ax0 * vi, ax1 * vi, ax2 * vi, 0.0, 0.0, 0.0
        par = parent[i]
        if par < 0:
            # v = vJ, so c = v x vJ = 0
            w0, w1, w2, w3, w4, w5 = j0, j1, j2, j3, j4, j5
            for r in range(6):
                Cw[i, r] = 0.0
        else:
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
            # c = v x vJ, motion cross product (w x l' + l x w', w x w')
            Cw[i, 0] = w4 * j2 - w5 * j1 + w1 * j5 - w2 * j4
            Cw[i, 1] = w5 * j0 - w3 * j2 + w2 * j3 - w0 * j5
            Cw[i, 2] = w3 * j1 - w4 * j0 + w0 * j4 - w1 * j3
            Cw[i, 3] = w4 * j5 - w5 * j4
            Cw[i, 4] = w5 * j3 - w3 * j5
            Cw[i, 5] = w3 * j4 - w4 * j3
        Vw[i, 0], Vw[i, 1], Vw[i, 2] = w0, w1, w2
        Vw[i, 3], Vw[i, 4], Vw[i, 5] = w3, w4, w5
        # h = I v; pA = v x* h, force cross product (w x f, w x n + l x f). IA_i
        # starts as I_i when its first child adds to it (pass 2), not by a copy here.
        has[i] = False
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
        off = 3 if kind[i] == REVOLUTE else 0  # S = (0, a) revolute, (a, 0) prismatic
        ax0 = axis[i, 0]
        ax1 = axis[i, 1]
        ax2 = axis[i, 2]
        h = has[i]  # else IA_i is I_i (a leaf), read from inertia
        for r in range(6):
            Uw[i, r] = (
                (IA[i, r, off] if h else inertia[i, r, off]) * ax0
                + (IA[i, r, off + 1] if h else inertia[i, r, off + 1]) * ax1
                + (IA[i, r, off + 2] if h else inertia[i, r, off + 2]) * ax2
            )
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
            for cc in range(r, 6):
                x = (IA[i, r, cc] if h else inertia[i, r, cc]) - Ur * Uw[i, cc]
                Ia[r, cc] = x
                Ia[cc, r] = x
        ud = u * Dinv
        for r in range(6):
            acc = PA[i, r]
            for cc in range(6):
                acc += Ia[r, cc] * Cw[i, cc]
            pa[r] = acc + Uw[i, r] * ud
        _inertia_to_parent(Rw, Pw, i, Ia, IA, inertia, has[par], par, T)
        has[par] = True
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
        if kind[i] == REVOLUTE:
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
    # A last use of every array in this block moves all numba's decrefs of them
    # here, after the loops, where its refcount pruning can cancel them against
    # the increfs at entry (else they sit after each array's last use, apart).
    _hold(parent, kind, axis, rot, trans, inertia, armature, gravity, q, v, tau, out)
    _hold(Rw, Pw, Vw, Cw, IA, PA, Uw, Dw, uw, Aw, Ia, pa, T, has)


@_jit
def _aba_batch(mdl, Q, V, TAU, OUT):
    n = Q.shape[1]
    ws = aba_workspace(n)
    q, v, tau, out = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    # Rows copied, not passed as views: a view costs atomic refcounting per row.
    for k in range(Q.shape[0]):
        for j in range(n):
            q[j] = Q[k, j]
            v[j] = V[k, j]
            tau[j] = TAU[k, j]
        aba_into(mdl, q, v, tau, out, ws)
        for j in range(n):
            OUT[k, j] = out[j]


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
