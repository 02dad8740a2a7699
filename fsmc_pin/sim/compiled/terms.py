"""Compiled M (CRBA), Coriolis matrix N, gravity G and RNEA of a nominal model (numba).

The engine computes these on a model-based controller's *nominal* model at
the measured state before each kernel step (the ``needs`` of its kernel).
Verified against ``pin.crba``, ``pin.computeCoriolisMatrix``,
``pin.computeGeneralizedGravity`` and ``pin.rnea`` (tests/sim/test_compiled.py).
"""

from __future__ import annotations

import numba
import numpy as np

from .aba import joint_placement
from .model_arrays import REVOLUTE, ModelArrays

__all__ = ["dynamics_terms"]

_jit = numba.njit(cache=True, nogil=True)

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
def dyn_workspace(n):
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
def world_kinematics(dm, q, v, dws, with_bias):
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
        joint_placement(i, kind, axis, rot, trans, q[i], X, w6)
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
        if kind[i] == REVOLUTE:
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
def mass_into(dm, dws, M):
    """M(q) (symmetric, armature on the diagonal) after world_kinematics."""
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
def coriolis_into(dm, dws, N):
    """Pinocchio's Coriolis matrix N(q, q') after world_kinematics(with_bias=True)."""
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
def gravity_into(dm, dws, G):
    """G(q) = J_i . Yc_i (-gravity) after world_kinematics."""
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
    """tau = M a + N q' + G (Pinocchio's rnea, armature included) after world_kinematics."""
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
    dws = dyn_workspace(Q.shape[1])
    for k in range(Q.shape[0]):
        world_kinematics(dm, Q[k], V[k], dws, True)
        mass_into(dm, dws, M[k])
        coriolis_into(dm, dws, N[k])
        gravity_into(dm, dws, G[k])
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
