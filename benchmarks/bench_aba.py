"""The compiled ABA (fsmc_pin.sim.compiled.aba) against its previous version, in one run.

Usage: python benchmarks/bench_aba.py [--rows 640000] [--repeat 5] [--pin-rows 20000]

Times, per robot (scara3, two_link_payload, ur5, panda with its fingers
locked), on the same random states (q, q', tau ~ U(-2, 2)):

  old   the ABA as it was before the speed-up, copied below (_old_aba_into:
        full 6x6 articulated inertias, generic 6x6 transform products, a
        copy IA = I per body per call, ~50 atomic refcount operations per call);
  new   fsmc_pin.sim.compiled.aba.aba_into;
  pin   pinocchio.aba called in a Python loop (a second, independent baseline).

"old" and "new" run through the same compiled driver here (row copies into
1-D buffers, as the closed loop passes its state), so the ratio is that of
the two aba_into alone; "api" is fsmc_pin.sim.compiled.aba.aba (its own
batch driver) against the old module's driver (a view per row), the
measure of the brief. Each figure is the best of --repeat rounds with the
candidates interleaved in each round (the machine is shared). Also prints
the largest difference of old and new relative to max |q''| of its row:
rounding only (additions in another order), largest on rows where tau nearly
balances the dynamics and q'' is small (both then differ from pin.aba alike).
"""

from __future__ import annotations

import argparse
import importlib
import math
import time

import numba
import numpy as np
import pinocchio as pin

import fsmc_pin
from fsmc_pin.sim.compiled.model_arrays import REVOLUTE, model_arrays

ROBOTS = {
    "scara3": {},
    "two_link_payload": {},
    "ur5": {},
    "panda": {"locked_joints": {"panda_finger_joint1": None, "panda_finger_joint2": None}},
}

# The module, not the function that fsmc_pin.sim.compiled re-exports under its name.
aba_mod = importlib.import_module("fsmc_pin.sim.compiled.aba")
_jit_old = numba.njit(nogil=True)

# ---------------------------------------------------------------------------
# The previous fsmc_pin/sim/compiled/aba.py, unchanged but for the names.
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


@_jit_old
def _old_workspace(n):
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


@_jit_old
def _old_inertia_to_parent(Rw, Pw, i, M, IA, par, T):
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


@_jit_old
def _old_joint_placement(i, kind, axis, rot, trans, qi, R, p):
    """R (3x3), p (3) = placement of joint i's frame in its parent's frame at coordinate qi.

    Revolute: R = rot Rodrigues(axis, qi), p = trans; prismatic: R = rot,
    p = trans + qi rot axis.
    """
    ax0 = axis[i, 0]
    ax1 = axis[i, 1]
    ax2 = axis[i, 2]
    if kind[i] == REVOLUTE:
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


@_jit_old
def _old_aba_into(mdl, q, v, tau, out, ws):
    """out = q'' of M(q) q'' + C(q, q') q' + G(q) = tau (ABA; q: joint coordinates)."""
    parent, kind, axis, rot, trans, inertia, armature, gravity = mdl
    Rw, Pw, Vw, Cw, IA, PA, Uw, Dw, uw, Aw, Ia, pa, T = ws
    n = parent.size
    # -- pass 1: joint transforms, velocities, bias terms ---------------------
    for i in range(n):
        ax0 = axis[i, 0]
        ax1 = axis[i, 1]
        ax2 = axis[i, 2]
        _old_joint_placement(i, kind, axis, rot, trans, q[i], Rw[i], Pw[i])
        px = Pw[i, 0]
        py = Pw[i, 1]
        pz = Pw[i, 2]
        if kind[i] == REVOLUTE:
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
        off = 3 if kind[i] == REVOLUTE else 0  # S = (0, a) revolute, (a, 0) prismatic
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
        _old_inertia_to_parent(Rw, Pw, i, Ia, IA, par, T)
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


@_jit_old
def _old_aba_batch(mdl, Q, V, TAU, OUT):
    """The previous module's batch driver (a view per row)."""
    ws = _old_workspace(Q.shape[1])
    for k in range(Q.shape[0]):
        _old_aba_into(mdl, Q[k], V[k], TAU[k], OUT[k], ws)


# ---------------------------------------------------------------------------


@numba.njit(nogil=True)
def _drive(aba_into, workspace, mdl, Q, V, TAU, OUT):
    """Run aba_into on every row, through 1-D buffers (the same driver for old and new)."""
    n = Q.shape[1]
    ws = workspace(n)
    q, v, tau, out = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for k in range(Q.shape[0]):
        for j in range(n):
            q[j] = Q[k, j]
            v[j] = V[k, j]
            tau[j] = TAU[k, j]
        aba_into(mdl, q, v, tau, out, ws)
        for j in range(n):
            OUT[k, j] = out[j]


def _pin_loop(model, data, Q, V, TAU, OUT):
    for k in range(Q.shape[0]):
        OUT[k] = pin.aba(model, data, Q[k], V[k], TAU[k])


def _best(fn, *args, repeat):
    """Best wall time [s] of fn(*args) over repeat calls."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best


def bench_robot(name, kw, rows, pin_rows, repeat, rng):
    """us/call of old, new (same driver), the two API drivers and pin.aba on one robot."""
    robot = fsmc_pin.load_robot(name, **kw)
    arrays = model_arrays(robot.model)
    mdl = arrays.args
    n = robot.nv
    Q, V, TAU = (rng.uniform(-2.0, 2.0, (rows, n)) for _ in range(3))
    out_old, out_new = np.empty_like(Q), np.empty_like(Q)
    cases = {
        "old": (_drive, _old_aba_into, _old_workspace, mdl, Q, V, TAU, out_old),
        "new": (_drive, aba_mod.aba_into, aba_mod.aba_workspace, mdl, Q, V, TAU, out_new),
        "api old": (_old_aba_batch, mdl, Q, V, TAU, np.empty_like(Q)),
        "api new": (aba_mod._aba_batch, mdl, Q, V, TAU, np.empty_like(Q)),
    }
    for fn, *args in cases.values():  # compile (or load) outside the timing
        fn(*(a[:2] if isinstance(a, np.ndarray) and a.shape == Q.shape else a for a in args))
    best = dict.fromkeys(cases, math.inf)
    for _ in range(repeat):
        for label, (fn, *args) in cases.items():
            best[label] = min(best[label], _best(fn, *args, repeat=1))
    us = {label: 1e6 * t / rows for label, t in best.items()}
    ref = np.abs(out_old).max(axis=1, keepdims=True)
    rel = float(np.max(np.abs(out_new - out_old) / ref))
    m = min(pin_rows, rows)
    # pin.aba takes Pinocchio configurations (cos/sin pairs for continuous joints)
    Qc = np.array([robot.configuration(q) for q in Q[:m]])
    t_pin = _best(_pin_loop, robot.model, robot.data, Qc, V[:m], TAU[:m], np.empty((m, n)),
                  repeat=max(1, repeat // 2))  # fmt: skip
    us["pin"] = 1e6 * t_pin / m
    return n, us, rel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=640000, help="random states per robot")
    ap.add_argument("--repeat", type=int, default=5, help="rounds (best of)")
    ap.add_argument("--pin-rows", type=int, default=20000, help="states for pin.aba")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    cols = ("old", "new", "old/new", "api old", "api new", "ratio", "pin.aba")
    print(f"{'robot':18s} nv " + " ".join(f"{c:>7s}" for c in cols) + "  max rel diff")
    for name, kw in ROBOTS.items():
        n, us, rel = bench_robot(name, kw, args.rows, args.pin_rows, args.repeat, rng)
        print(
            f"{name:18s} {n:2d} {us['old']:7.3f} {us['new']:7.3f} {us['old'] / us['new']:6.2f}x "
            f"{us['api old']:7.3f} {us['api new']:7.3f} {us['api old'] / us['api new']:5.2f}x "
            f"{us['pin']:7.3f}  {rel:.1e}"
        )
    print("us per call (best of rounds); 'api': fsmc_pin.sim.compiled.aba.aba's batch driver")


if __name__ == "__main__":
    main()
