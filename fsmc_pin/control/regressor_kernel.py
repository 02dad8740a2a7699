"""Compiled loops of :class:`~fsmc_pin.control.slotine_li.SlotineLi`: regressor, projection, step.

:func:`regressor_into` is the Slotine-Li regressor Y(q, q', qr', qr'') of a
fixed-base arm of one-DoF revolute and prismatic joints, by a modified
recursive Newton-Euler algorithm (Niemeyer & Slotine 1991) whose Coriolis
term is Pinocchio's (``computeCoriolisMatrix``, for which M' - 2C is skew):
per body, in its joint frame,

    v_i = X v_p + S q'_i          w_i = X w_p + S qr'_i
    a_i = X a_p + S qr''_i + v_i x (S qr'_i),      a_base = -g
    f_i = I_i a_i + 1/2 [v_i x* (I_i w_i) + w_i x* (I_i v_i) - I_i (v_i x w_i)]

(the last bracket is B(I_i, v_i) w_i of Echeandia & Wensing 2021; with w = v
it is the usual v x* I v), and ``tau_j = S_j^T sum over the subtree of
f_i``. Every term is linear in the body's 10 inertial parameters (Pinocchio's
``toDynamicParameters`` order), so each body contributes a 6 x 10 block that
is carried up to every joint that supports it.

The flat parameters are laid out by :meth:`SlotineLi.kernel` (header, joint blocks, then
Lambda, KD, the bounds, Gamma, the triangle bounds). Importing this module imports numba.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .kernel import control_law

__all__ = ["regressor_into", "project_into", "slotine_li_law", "JOINT_BLOCK", "HEADER"]

_jit = numba.njit(cache=True, nogil=True)

#: Header entries: n, Coulomb velocity scale, dt, gravity (3).
HEADER = 6
#: Entries per joint: parent, kind (0 revolute, 1 prismatic), axis (3), placement rotation
#: (9, row-major) and translation (3) in the parent joint's frame, armature.
JOINT_BLOCK = 18


@_jit
def _inertia_action(x, K):
    """K (6 x 10) with I(pi) x = K pi, x = (linear, angular), pi = (m, h, Ixx..Izz)."""
    lx, ly, lz, ax, ay, az = x[0], x[1], x[2], x[3], x[4], x[5]
    K[:, :] = 0.0
    # linear: m x_lin + x_ang x h
    K[0, 0], K[1, 0], K[2, 0] = lx, ly, lz
    K[0, 2], K[0, 3] = -az, ay
    K[1, 1], K[1, 3] = az, -ax
    K[2, 1], K[2, 2] = -ay, ax
    # angular: Ibar x_ang - x_lin x h
    K[3, 2], K[3, 3] = lz, -ly
    K[4, 1], K[4, 3] = -lz, lx
    K[5, 1], K[5, 2] = ly, -lx
    K[3, 4], K[3, 5], K[3, 7] = ax, ay, az
    K[4, 5], K[4, 6], K[4, 8] = ax, ay, az
    K[5, 7], K[5, 8], K[5, 9] = ax, ay, az


@_jit
def _cross3(a0, a1, a2, b0, b1, b2, out, k):
    out[k] = a1 * b2 - a2 * b1
    out[k + 1] = a2 * b0 - a0 * b2
    out[k + 2] = a0 * b1 - a1 * b0


@_jit
def _motion_cross(x, y, out):
    """out = x x y (spatial motions, linear first)."""
    _cross3(x[3], x[4], x[5], y[0], y[1], y[2], out, 0)
    t = np.empty(3)
    _cross3(x[0], x[1], x[2], y[3], y[4], y[5], t, 0)
    out[0] += t[0]
    out[1] += t[1]
    out[2] += t[2]
    _cross3(x[3], x[4], x[5], y[3], y[4], y[5], out, 3)


@_jit
def _force_cross_add(x, f, c, out):
    """out += c (x x* f) (x a motion, f a force, linear first)."""
    t = np.empty(6)
    _cross3(x[3], x[4], x[5], f[0], f[1], f[2], t, 0)
    _cross3(x[3], x[4], x[5], f[3], f[4], f[5], t, 3)
    u = np.empty(3)
    _cross3(x[0], x[1], x[2], f[0], f[1], f[2], u, 0)
    for r in range(3):
        out[r] += c * t[r]
        out[3 + r] += c * (t[3 + r] + u[r])


@_jit
def _placements(params, q, R, p):
    """R[i], p[i]: joint i's frame in its parent's frame at q (x_parent = R x_i + p)."""
    n = q.size
    for i in range(n):
        b = HEADER + JOINT_BLOCK * i
        ux, uy, uz = params[b + 2], params[b + 3], params[b + 4]
        J = np.zeros((3, 3))
        d = np.zeros(3)
        if params[b + 1] == 0.0:
            c, s = math.cos(q[i]), math.sin(q[i])
            k = 1.0 - c
            J[0, 0], J[0, 1], J[0, 2] = c + ux * ux * k, ux * uy * k - uz * s, ux * uz * k + uy * s
            J[1, 0], J[1, 1], J[1, 2] = uy * ux * k + uz * s, c + uy * uy * k, uy * uz * k - ux * s
            J[2, 0], J[2, 1], J[2, 2] = uz * ux * k - uy * s, uz * uy * k + ux * s, c + uz * uz * k
        else:
            J[0, 0] = J[1, 1] = J[2, 2] = 1.0
            d[0], d[1], d[2] = ux * q[i], uy * q[i], uz * q[i]
        for r in range(3):
            p[i, r] = params[b + 14 + r]
            for c2 in range(3):
                acc = 0.0
                for m in range(3):
                    acc += params[b + 5 + 3 * r + m] * J[m, c2]
                R[i, r, c2] = acc
                p[i, r] += params[b + 5 + 3 * r + c2] * d[c2]


@_jit
def _to_child(R, p, x, out):
    """out = the parent-frame motion x seen in the child frame (R, p: child in parent)."""
    lin = np.empty(3)
    _cross3(p[0], p[1], p[2], x[3], x[4], x[5], lin, 0)
    for r in range(3):
        a = 0.0
        b = 0.0
        for m in range(3):
            a += R[m, r] * (x[m] - lin[m])
            b += R[m, r] * x[3 + m]
        out[r] = a
        out[3 + r] = b


@_jit
def regressor_into(params, q, v, w, a, Y):
    """Y (nv, 12 nv): Y theta = M(q) a + C(q, v) w + g(q) + F_v v + F_c sgn(v), armature apart.

    Columns: body i's 10 inertial parameters at 10 i, then F_v (10 nv + j)
    and F_c (11 nv + j); ``sgn`` is ``tanh(v / scale)`` when the Coulomb
    velocity scale is positive.
    """
    n = q.size
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    _placements(params, q, R, p)
    V = np.zeros((n, 6))
    W = np.zeros((n, 6))
    A = np.zeros((n, 6))
    base = np.zeros(6)
    for r in range(3):
        base[r] = -params[3 + r]
    zero = np.zeros(6)
    S = np.zeros(6)
    Sw = np.zeros(6)
    F = np.empty((6, 10))
    Kt = np.empty((4, 6, 10))
    u = np.empty(6)
    col = np.empty(6)
    tmp = np.empty(6)
    Y[:, :] = 0.0
    for i in range(n):
        b = HEADER + JOINT_BLOCK * i
        par = int(params[b])
        S[:] = 0.0
        off = 3 if params[b + 1] == 0.0 else 0
        S[off], S[off + 1], S[off + 2] = params[b + 2], params[b + 3], params[b + 4]
        _to_child(R[i], p[i], zero if par < 0 else V[par], V[i])
        _to_child(R[i], p[i], zero if par < 0 else W[par], W[i])
        _to_child(R[i], p[i], base if par < 0 else A[par], A[i])
        for r in range(6):
            V[i, r] += S[r] * v[i]
            Sw[r] = S[r] * w[i]
            W[i, r] += Sw[r]
        _motion_cross(V[i], Sw, tmp)
        for r in range(6):
            A[i, r] += S[r] * a[i] + tmp[r]
        # The body's block F (6 x 10) in its own frame.
        _motion_cross(V[i], W[i], u)
        _inertia_action(A[i], Kt[0])
        _inertia_action(W[i], Kt[1])
        _inertia_action(V[i], Kt[2])
        _inertia_action(u, Kt[3])
        for k in range(10):
            for r in range(6):
                col[r] = Kt[0, r, k] - 0.5 * Kt[3, r, k]
                tmp[r] = Kt[1, r, k]
            _force_cross_add(V[i], tmp, 0.5, col)
            for r in range(6):
                tmp[r] = Kt[2, r, k]
            _force_cross_add(W[i], tmp, 0.5, col)
            for r in range(6):
                F[r, k] = col[r]
        # Carry the block up the chain: tau_j = S_j^T F (in frame j), then to j's parent.
        j = i
        while j >= 0:
            bj = HEADER + JOINT_BLOCK * j
            o = 3 if params[bj + 1] == 0.0 else 0
            for k in range(10):
                Y[j, 10 * i + k] = (
                    params[bj + 2] * F[o, k]
                    + params[bj + 3] * F[o + 1, k]
                    + params[bj + 4] * F[o + 2, k]
                )
            pj = int(params[bj])
            if pj < 0:
                break
            Rj = R[j]
            tj = p[j]
            for k in range(10):
                for r in range(3):
                    tmp[r] = Rj[r, 0] * F[0, k] + Rj[r, 1] * F[1, k] + Rj[r, 2] * F[2, k]
                    tmp[3 + r] = Rj[r, 0] * F[3, k] + Rj[r, 1] * F[4, k] + Rj[r, 2] * F[5, k]
                _cross3(tj[0], tj[1], tj[2], tmp[0], tmp[1], tmp[2], u, 0)
                for r in range(3):
                    F[r, k] = tmp[r]
                    F[3 + r, k] = tmp[3 + r] + u[r]
            j = pj
    scale = params[1]
    for j in range(n):
        Y[j, 10 * n + j] = v[j]
        if scale > 0.0:
            Y[j, 11 * n + j] = math.tanh(v[j] / scale)
        else:
            Y[j, 11 * n + j] = 1.0 if v[j] > 0 else (-1.0 if v[j] < 0 else 0.0)


@_jit
def _nearest_diagonal(y, g, lo, hi, b, x):
    """x = argmin (x - y)^T diag(g)^-1 (x - y) over lo <= x <= hi, T x >= b; False if none.

    The exact solution of this 3-variable quadratic program: the first active
    set (fewest constraints first) whose equality-constrained minimizer is
    feasible with non-negative multipliers satisfies the KKT conditions,
    which for a convex program are sufficient.
    """
    A = np.zeros((9, 3))
    c = np.empty(9)
    for k in range(3):
        A[k, k] = 1.0
        c[k] = lo[k]
        A[3 + k, k] = -1.0
        c[3 + k] = -hi[k]
        for m in range(3):
            A[6 + k, m] = -1.0 if m == k else 1.0
        c[6 + k] = b[k]
    tol = 1e-12 * max(abs(hi[0]), abs(hi[1]), abs(hi[2]), 1e-300)
    G = np.empty((3, 3))
    r = np.empty(3)
    mu = np.empty(3)
    act = np.empty(3, dtype=np.int64)
    for size in range(4):
        for mask in range(512):
            m = 0
            for k in range(9):
                if (mask >> k) & 1:
                    if m < 3:
                        act[m] = k
                    m += 1
            if m != size:
                continue
            for a in range(m):
                r[a] = c[act[a]] - (A[act[a], 0] * y[0] + A[act[a], 1] * y[1] + A[act[a], 2] * y[2])
                for e in range(m):
                    G[a, e] = (
                        A[act[a], 0] * g[0] * A[act[e], 0]
                        + A[act[a], 1] * g[1] * A[act[e], 1]
                        + A[act[a], 2] * g[2] * A[act[e], 2]
                    )
            if not _solve_small(G, r, m, mu):
                continue
            ok = True
            for a in range(m):
                if mu[a] < -1e-12 * (1.0 + abs(mu[a])):
                    ok = False
            if not ok:
                continue
            for k in range(3):
                x[k] = y[k]
                for a in range(m):
                    x[k] += mu[a] * g[k] * A[act[a], k]
            for k in range(9):
                if A[k, 0] * x[0] + A[k, 1] * x[1] + A[k, 2] * x[2] < c[k] - tol:
                    ok = False
            if ok:
                return True
    return False


@_jit
def _solve_small(G, r, m, mu):
    """mu = G[:m, :m]^-1 r[:m] by Cramer's rule (m <= 3); False if G is singular."""
    if m == 0:
        return True
    if m == 1:
        if G[0, 0] <= 1e-300:
            return False
        mu[0] = r[0] / G[0, 0]
        return True
    if m == 2:
        det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
        if abs(det) <= 1e-12 * (abs(G[0, 0] * G[1, 1]) + abs(G[0, 1] * G[1, 0])) or det == 0.0:
            return False
        mu[0] = (r[0] * G[1, 1] - G[0, 1] * r[1]) / det
        mu[1] = (G[0, 0] * r[1] - r[0] * G[1, 0]) / det
        return True
    c0 = G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1]
    c1 = G[1, 2] * G[2, 0] - G[1, 0] * G[2, 2]
    c2 = G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0]
    det = G[0, 0] * c0 + G[0, 1] * c1 + G[0, 2] * c2
    size = abs(G[0, 0] * c0) + abs(G[0, 1] * c1) + abs(G[0, 2] * c2)
    if det == 0.0 or abs(det) <= 1e-12 * size:
        return False
    for k in range(3):
        H = G.copy()
        for a in range(3):
            H[a, k] = r[a]
        mu[k] = (
            H[0, 0] * (H[1, 1] * H[2, 2] - H[1, 2] * H[2, 1])
            + H[0, 1] * (H[1, 2] * H[2, 0] - H[1, 0] * H[2, 2])
            + H[0, 2] * (H[1, 0] * H[2, 1] - H[1, 1] * H[2, 0])
        ) / det
    return True


@_jit
def project_into(lo, hi, gam, tri, theta):
    """Project theta in place onto the box [lo, hi] and each body's triangle inequalities.

    The metric is Gamma^-1 (``gam`` the diagonal of Gamma), in which the
    adaptation law's Lyapunov function is written, so the box alone is a
    clip. Where a body's clipped diagonal (Ixx, Iyy, Izz) breaks ``T d >=
    tri`` (``T`` rows (-1, 1, 1), (1, -1, 1), (1, 1, -1)), the diagonal is
    the exact projection of the unclipped one onto box and triangle
    (:func:`_nearest_diagonal`), clipped again so that the box holds to the
    last bit. Returns the number of bodies that needed it.
    """
    nb = tri.size // 3
    raw = np.empty(3 * nb)
    for i in range(nb):
        raw[3 * i], raw[3 * i + 1], raw[3 * i + 2] = (
            theta[10 * i + 4],
            theta[10 * i + 6],
            theta[10 * i + 9],
        )
    for k in range(theta.size):
        theta[k] = min(max(theta[k], lo[k]), hi[k])
    count = 0
    x = np.empty(3)
    y = np.empty(3)
    g = np.empty(3)
    box_lo = np.empty(3)
    box_hi = np.empty(3)
    for i in range(nb):
        idx = (10 * i + 4, 10 * i + 6, 10 * i + 9)
        ok = True
        for c in range(3):
            x[c] = theta[idx[c]]
        for c in range(3):
            if x[0] + x[1] + x[2] - 2.0 * x[c] < tri[3 * i + c]:
                ok = False
        if ok:
            continue
        for c in range(3):
            y[c] = raw[3 * i + c]
            g[c] = gam[idx[c]]
            box_lo[c] = lo[idx[c]]
            box_hi[c] = hi[idx[c]]
        if _nearest_diagonal(y, g, box_lo, box_hi, tri[3 * i : 3 * i + 3], x):
            count += 1
            for c in range(3):
                theta[idx[c]] = min(max(x[c], box_lo[c]), box_hi[c])
    return count


@control_law
def slotine_li_law(
    q, v, qd, vd, ad, _geometry, lam, kd, lower, upper, Gamma, triangle, dt,
    tau, theta_hat, scratch, e, s, m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz, fv, fc,
):  # fmt: skip
    """The Slotine-Li law (:class:`~fsmc_pin.control.slotine_li.SlotineLi`).

    State: theta_hat (12 nv). Signals: e, s, then the 12 estimate rows (the
    estimate the torque used, before this sample's update). Scratch: w, ar
    (nv each) and the regressor Y (nv x 12 nv).
    """
    n = q.size
    p = 12 * n
    w = scratch[0:n]
    ar = scratch[n : 2 * n]
    Y = scratch[2 * n : 2 * n + n * p].reshape((n, p))
    for i in range(n):
        ei = qd[i] - q[i]
        de = vd[i] - v[i]
        e[i] = ei
        s[i] = de + lam[i] * ei
        w[i] = vd[i] + lam[i] * ei
        ar[i] = ad[i] + lam[i] * de
    regressor_into(_geometry, q, v, w, ar, Y)
    for i in range(n):
        acc = 0.0
        for k in range(p):
            acc += Y[i, k] * theta_hat[k]
        arm = _geometry[HEADER + JOINT_BLOCK * i + 17]
        tau[i] = acc + arm * ar[i] + kd[i] * s[i]
        b = 10 * i
        m[i] = theta_hat[b]
        mcx[i] = theta_hat[b + 1]
        mcy[i] = theta_hat[b + 2]
        mcz[i] = theta_hat[b + 3]
        Ixx[i] = theta_hat[b + 4]
        Ixy[i] = theta_hat[b + 5]
        Iyy[i] = theta_hat[b + 6]
        Ixz[i] = theta_hat[b + 7]
        Iyz[i] = theta_hat[b + 8]
        Izz[i] = theta_hat[b + 9]
        fv[i] = theta_hat[10 * n + i]
        fc[i] = theta_hat[11 * n + i]
    for k in range(p):
        acc = 0.0
        for i in range(n):
            acc += Y[i, k] * s[i]
        theta_hat[k] += dt * Gamma[k] * acc
    project_into(lower, upper, Gamma, triangle, theta_hat)
