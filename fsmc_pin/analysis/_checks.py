"""Properties 1-6 of the paper (eq. 2-7), one function per property.

Each check takes the provider (:mod:`._dynamics`), the sampled states and
model terms (:mod:`._sampling`) and the tolerances, and returns one
:class:`~fsmc_pin.analysis.report.PropertyResult`. Bounds are maxima over the
samples, optionally refined by a compass search from the worst samples
(:func:`._numerics.refine`).
"""

from __future__ import annotations

import numpy as np

from ._numerics import REFINE_EVALS, eig_sym, norm2, refine, worst
from ._sampling import Samples
from .report import PropertyResult

__all__ = [
    "check_property_1",
    "check_property_2",
    "check_property_3",
    "check_property_4",
    "check_property_5",
    "check_property_6",
]


def check_property_1(dyn, smp: Samples, tol: dict, refined: bool) -> PropertyResult:
    """M(q) symmetric positive definite with ||M(q)|| <= k1 (eq. 2).

    For a Robot, M is also rebuilt column by column from RNEA (not symmetric
    by construction, unlike CRBA which fills one triangle) and compared.
    """
    TH, lo, hi = smp.theta, dyn.lo, dyn.hi
    is_robot = dyn.kind == "robot"
    eig = eig_sym(smp.M)
    lam_max, lam_min = eig[:, -1], eig[:, 0]
    k1, lmin = float(lam_max.max()), float(lam_min.min())
    d1 = {"k1_sampled": k1, "min_eigenvalue_sampled": lmin}
    if refined:
        r1, n1 = refine(lambda x: eig_sym(dyn.M(x))[-1], TH[worst(lam_max)], lo, hi, REFINE_EVALS)
        r2, n2 = refine(lambda x: -eig_sym(dyn.M(x))[0], TH[worst(-lam_min)], lo, hi, REFINE_EVALS)
        k1, lmin = max(k1, r1), min(lmin, -r2)
        d1["refine_evaluations"] = n1 + n2
    Mref = smp.M_rnea if is_robot else smp.M
    norms_M = norm2(Mref)
    asym = float(np.max(norm2(Mref - np.swapaxes(Mref, 1, 2)) / norms_M))
    errs1 = [asym / tol["symmetry"]]
    d1["asymmetry"] = asym
    if is_robot:
        crba_err = float(np.max(norm2(smp.M - smp.M_rnea) / norms_M))
        d1["crba_vs_rnea_columns"] = crba_err
        errs1.append(crba_err / tol["crba_vs_rnea"])
    d1["k1"], d1["min_eigenvalue"] = k1, lmin
    pd_ok = lmin > 1e-12 * k1
    return PropertyResult(
        "property_1",
        "M(q) symmetric positive definite, ||M(q)|| <= k1 (eq. 2)",
        passed=bool(pd_ok and max(errs1) <= 1.0),
        value=k1,
        unit="kg m^2",
        max_error=asym if not is_robot else max(asym, d1["crba_vs_rnea_columns"]),
        tolerance=tol["symmetry"],
        samples=smp.size,
        summary=f"k1 = {k1:.4g}, min eig = {lmin:.4g}",
        details=d1,
    )


def check_property_2(dyn, smp: Samples, tol: dict, refined: bool) -> PropertyResult:
    """||N(q, q')|| <= k2 over the velocity box (eq. 3), and N q' against Euler-Lagrange.

    The Euler-Lagrange Coriolis vector ``M' q' - 1/2 d(q'^T M q')/dq`` comes
    from M alone (central differences), independently of N.
    """
    V, vnorm = smp.v, smp.vnorm
    per_unit = norm2(smp.N) / vnorm
    nNv = norm2(smp.N_vertex)
    k2u, k2 = float(per_unit.max()), float(nNv.max())
    d2 = {"k2_per_unit_velocity_sampled": k2u, "k2_sampled": k2}
    if refined:
        r1, r2, nfev = _refine_property_2(dyn, smp, per_unit, nNv)
        k2u, k2 = max(k2u, r1), max(k2, r2)
        d2["refine_evaluations"] = nfev
    Nv = np.einsum("sij,sj->si", smp.N, V)
    scale2 = norm2(smp.M_dot) * vnorm + np.linalg.norm(Nv, axis=1) + 1e-8 * norm2(smp.M) * vnorm**2
    cons = float(np.max(np.linalg.norm(Nv - smp.coriolis_el, axis=1) / scale2))
    d2.update(
        {
            "k2": k2,
            "k2_per_unit_velocity": k2u,
            "velocity_box": dyn.vlim,
            "euler_lagrange_error": cons,
        }
    )
    return PropertyResult(
        "property_2",
        "||N(q, q')|| <= k2 over the velocity box (eq. 3); N q' equals the "
        "Euler-Lagrange Coriolis vector of M",
        passed=bool(cons <= tol["coriolis_consistency"] and np.isfinite(k2)),
        value=k2,
        unit="kg m^2/s",
        max_error=cons,
        tolerance=tol["coriolis_consistency"],
        samples=smp.size,
        summary=f"k2 = {k2:.4g} ({k2u:.4g} per rad/s)",
        details=d2,
    )


def _refine_property_2(dyn, smp: Samples, per_unit, nNv):
    """Refined (||N|| / ||q'||, ||N|| over the box, evaluations) in (q, q') space."""
    nv, vl = dyn.nv, dyn.vlim
    TH, V = smp.theta, smp.v

    def unit_fun(x):
        u = x[nv:]
        nu = np.linalg.norm(u)
        return norm2(dyn.N(x[:nv], u)) / nu if nu > 0 else 0.0

    def box_fun(x):
        return norm2(dyn.N(x[:nv], x[nv:]))

    lo2, hi2 = np.concatenate([dyn.lo, -vl]), np.concatenate([dyn.hi, vl])
    Vv = np.where(V >= 0, vl, -vl)
    r1, n1 = refine(unit_fun, np.hstack([TH, V])[worst(per_unit)], lo2, hi2, REFINE_EVALS)
    r2, n2 = refine(box_fun, np.hstack([TH, Vv])[worst(nNv)], lo2, hi2, REFINE_EVALS)
    return r1, r2, n1 + n2


def check_property_3(dyn, smp: Samples, tol: dict) -> PropertyResult:
    """||H(q')|| <= k3 ||q'|| + H0 (eq. 4).

    A Robot's k3 and H0 come from its friction coefficients; a closed-form
    H is estimated on one half of the samples and checked on the other.
    """
    S, V, vnorm = smp.size, smp.v, smp.vnorm
    Hs = np.array([dyn.H(v) for v in V])
    nH = np.linalg.norm(Hs, axis=1)
    if dyn.kind == "robot":
        k3, H0 = float(np.max(np.abs(dyn.viscous))), float(np.linalg.norm(dyn.coulomb))
        how = "from the friction coefficients: k3 = max F_v, H0 = ||F_c||"
        check_set = nH, vnorm
    elif dyn.cf.H is None:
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
    return PropertyResult(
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


def check_property_4(dyn, smp: Samples, tol: dict, refined: bool) -> PropertyResult:
    """||G(q)|| <= k4 (eq. 5); for a Robot, G is also compared with RNEA at rest."""
    is_robot = dyn.kind == "robot"
    Gs = smp.G
    nG = np.linalg.norm(Gs, axis=1)
    k4 = float(nG.max())
    d4 = {"k4_sampled": k4}
    if refined:
        r, n = refine(
            lambda x: np.linalg.norm(dyn.G(x)), smp.theta[worst(nG)], dyn.lo, dyn.hi, REFINE_EVALS
        )
        k4 = max(k4, r)
        d4["refine_evaluations"] = n
    d4["k4"] = k4
    err4 = None
    if is_robot:
        Grnea = smp.G_rnea
        err4 = float(
            np.max(
                np.linalg.norm(Gs - Grnea, axis=1)
                / np.maximum(np.linalg.norm(Grnea, axis=1), 1e-300 + 1e-12 * k4)
            )
        )
        d4["gravity_vs_rnea"] = err4
    return PropertyResult(
        "property_4",
        "||G(q)|| <= k4 (eq. 5)",
        passed=bool(np.isfinite(k4) and (err4 is None or err4 <= tol["gravity_vs_rnea"])),
        value=k4,
        unit="N m",
        max_error=err4,
        tolerance=tol["gravity_vs_rnea"] if is_robot else None,
        samples=smp.size,
        summary=f"k4 = {k4:.4g}",
        details=d4,
    )


def check_property_5(disturbance_bound: float | None) -> PropertyResult:
    """||tau_d|| <= D+ (eq. 6): an assumption on the disturbance [N m], reported, not checked."""
    return PropertyResult(
        "property_5",
        "||tau_d|| <= D+ (eq. 6): an assumption on the disturbance, not checkable",
        passed=None,
        value=disturbance_bound,
        unit="N m",
        samples=0,
        summary="D+ not given" if disturbance_bound is None else f"D+ = {disturbance_bound:.4g}",
        details={"D+": disturbance_bound},
    )


def check_property_6(smp: Samples, tol: dict) -> PropertyResult:
    """x^T (M' - 2N) x = 0 for all x (eq. 7), with M' by finite differences of M (never N + N^T)."""
    Askew = smp.M_dot - 2 * smp.N
    sym = 0.5 * (Askew + np.swapaxes(Askew, 1, 2))
    scale6 = norm2(smp.M_dot) + 2 * norm2(smp.N) + 1e-8 * norm2(smp.M) * smp.vnorm
    # max_x |x^T A x| / ||x||^2 is the 2-norm of the symmetric part of A.
    r6 = norm2(sym) / scale6
    e6 = float(np.max(r6))
    return PropertyResult(
        "property_6",
        "x^T (M' - 2N) x = 0 for all x (eq. 7), M' by finite differences of M",
        passed=bool(e6 <= tol["skew"]),
        value=None,
        max_error=e6,
        tolerance=tol["skew"],
        samples=smp.size,
        summary=f"max |x'(M'-2N)x| / ((||M'||+2||N||) |x|^2) = {e6:.2g}",
        details={
            "max_relative_residual": e6,
            "worst_q": smp.theta[int(np.argmax(r6))],
            "worst_v": smp.v[int(np.argmax(r6))],
            "fd_step": smp.fd_step,
        },
    )
