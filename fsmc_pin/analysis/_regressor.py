"""The linear parameterization (eq. 18): Pinocchio's regressors and the Slotine-Li regressor.

(a) and (b), for a Robot only, compare Pinocchio's joint-torque regressor
(and the same with friction columns) with RNEA and the Robot's inverse
dynamics. (c) builds the Slotine-Li regressor Y(q, q', qr', qr'') column by
column by evaluating M qr'' + N qr' + G + H on models whose parameters are
unit vectors (offset from a base point), compares Y phi with the nominal
model's own M, N, G, H, and tests linearity on random parameter vectors.
"""

from __future__ import annotations

import numpy as np

from ._numerics import RANK_RTOL, rank
from ._sampling import Samples
from .report import PropertyResult

__all__ = ["check_linear_parameterization", "check_slotine_li"]


def check_linear_parameterization(
    dyn, smp: Samples, rng: np.random.Generator, slotine_li_samples: int, tol: dict
) -> list[PropertyResult]:
    """Results (a) and (b) for a Robot, then (c) for any model with parameters.

    ``rng`` draws the Slotine-Li test vectors; it must be the generator that
    drew ``smp``, left where the sampling left it, for a seed to give the same
    report.
    """
    is_robot = dyn.kind == "robot"
    names = dyn.parameter_names() if (is_robot or dyn.phi is not None) else None
    results = []
    if is_robot:
        results += _check_pinocchio_regressors(dyn, smp, tol, names)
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
        results.append(check_slotine_li(dyn, names, smp.theta, smp.v, rng, slotine_li_samples, tol))
    return results


def _check_pinocchio_regressors(dyn, smp: Samples, tol: dict, names) -> list[PropertyResult]:
    """(a) Y phi + armature q'' = RNEA; (b) with friction columns = inverse dynamics."""
    nv, S = dyn.nv, smp.size
    ea, eb = float(smp.err_a.max()), float(smp.err_b.max())
    rk = rank(smp.Y_full)
    p = smp.Y_full.shape[1]
    a = PropertyResult(
        "linear_parameterization_a",
        "Pinocchio joint-torque regressor Y(q, q', q'') phi + armature q'' = RNEA",
        passed=bool(ea <= tol["regressor"]),
        max_error=ea,
        tolerance=tol["regressor"],
        samples=S,
        summary=f"{p - 2 * nv - (nv if dyn.has_armature else 0)} inertial parameters",
        details={"max_relative_error": ea},
    )
    b = PropertyResult(
        "linear_parameterization_b",
        "[Y, diag(q'), diag(sgn q')] phi_full = inverse_dynamics with friction",
        passed=bool(eb <= tol["regressor_friction"]),
        value=float(rk),
        unit="parameters",
        max_error=eb,
        tolerance=tol["regressor_friction"],
        samples=S,
        summary=f"p = {p}, rank = {rk} (base parameters)",
        details={
            "parameters": p,
            "rank": rk,
            "rank_rtol": RANK_RTOL,
            "parameter_names": names,
        },
    )
    return [a, b]


def _slotine_li_regressor(dyn, th, v, vr, ar) -> np.ndarray:
    """Y, shape (n, nv, p): column j is f(base + e_j) - f(base) at each of the n states."""
    n, nv = th.shape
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
    return Y


def check_slotine_li(dyn, names, TH, V, rng, n_samples, tol) -> PropertyResult:
    """Build Y(q, q', qr', qr'') column by column and test it (eq. 18)."""
    S, nv = TH.shape
    n = max(1, min(int(n_samples), S))
    vl = dyn.vlim
    th, v = TH[:n], V[:n]
    vr = rng.uniform(-vl, vl, (n, nv))  # qr' != q'
    ar = rng.uniform(-vl, vl, (n, nv))
    Y = _slotine_li_regressor(dyn, th, v, vr, ar)
    p = Y.shape[2]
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
    rk = rank(Y.reshape(n * nv, p))
    return PropertyResult(
        "linear_parameterization_c",
        "Slotine-Li Y(q, q', qr', qr'') phi = M qr'' + N qr' + G + H (eq. 18), qr' != q', "
        "Y built column by column; linear in phi",
        passed=bool(err <= tol["slotine_li"]),
        value=float(rk),
        unit="parameters",
        max_error=err,
        tolerance=tol["slotine_li"],
        samples=n,
        summary=f"p = {p}, rank = {rk}",
        details={
            "parameters": p,
            "rank": rk,
            "error_nominal": float(e_nom.max()),
            "error_linearity": float(e_lin.max()),
            "error_regressor_vs_model": float(e_y.max()),
            "parameter_names": names,
        },
    )
