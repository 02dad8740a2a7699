"""The reaching condition of eq. (31): is the FSMC's smallest reaching gain above rho + D+?

rho bounds ||Y phi|| (eq. 22-23) from the bounds of Properties 1-4:
rho = k1 A + (k2 + k3) V + H0 + k4, with A a bound of ||qr''|| and V the
norm of the velocity limits.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .report import PropertyResult

__all__ = ["KF_MIN", "check_reaching_gain", "reaching_gain_margin"]

#: Smallest output of the kr supervisor: centroid defuzzification of four
#: evenly spaced triangles on [0, 1] gives kf in [1/9, 8/9] (docs/paper.md, E4, U6),
#: so kr_min = k_min / 9 (the paper prints 0.1 k_min, eq. 28).
KF_MIN = 1.0 / 9.0


def reaching_gain_margin(k, rho: float, disturbance_bound: float) -> dict:
    """Margin of eq. (31): kr_min - (rho + D+), with kr_min = min(k) / 9.

    Parameters
    ----------
    k : array_like
        Reaching gain k of the FSMC (one value per joint) [N m or N].
    rho : float
        Bound of ||Y phi|| (eq. 22-23) [N m].
    disturbance_bound : float
        D+ of Property 5 [N m].

    Returns
    -------
    dict
        ``kr_min``, ``delta`` (= rho + D+) and ``margin``; the sufficient
        condition of eq. (31) holds when ``margin > 0``.
    """
    k = np.atleast_1d(np.asarray(k, dtype=float))
    kr_min = KF_MIN * float(np.min(k))
    delta = float(rho) + float(disturbance_bound)
    return {"k_min": float(np.min(k)), "kr_min": kr_min, "delta": delta, "margin": kr_min - delta}


def check_reaching_gain(
    results: Sequence[PropertyResult],
    velocity_limits: np.ndarray,
    k_gain: np.ndarray,
    acceleration_bound: float,
    disturbance_bound: float | None,
    samples: int,
) -> PropertyResult:
    """The reaching-gain result from the results of Properties 1-4.

    Parameters
    ----------
    results : sequence of PropertyResult
        Holding ``"property_1"`` ... ``"property_4"`` (k1 [kg m^2],
        k2 [kg m^2/s], k3 and H0, k4 [N m]), found by name.
    velocity_limits : ndarray, shape (nv,)
        The sampled velocity box [rad/s or m/s]; V is its norm.
    k_gain : ndarray, shape (nv,)
        Reaching gain k [N m or N].
    acceleration_bound : float
        A [rad/s^2].
    disturbance_bound : float or None
        D+ [N m]; None is taken as 0.
    samples : int
        Sample count, for the report.
    """
    bounds = {r.name: r for r in results}
    k1, k2, k4 = (bounds[f"property_{i}"].value for i in (1, 2, 4))
    k3v = bounds["property_3"].details["k3"]
    H0v = bounds["property_3"].details["H0"]
    Vmax = float(np.linalg.norm(velocity_limits))
    rho = k1 * acceleration_bound + (k2 + k3v) * Vmax + H0v + k4
    D = 0.0 if disturbance_bound is None else disturbance_bound
    m = reaching_gain_margin(k_gain, rho, D)
    m.update(
        {
            "rho": rho,
            "D+": D,
            "acceleration_bound": acceleration_bound,
            "velocity_bound": Vmax,
            "rho_formula": "k1 A + (k2 + k3) V + H0 + k4",
        }
    )
    return PropertyResult(
        "reaching_gain",
        "kr_min = min(k)/9 > rho + D+ (eq. 31), rho = k1 A + (k2 + k3) V + H0 + k4",
        passed=bool(m["margin"] > 0),
        value=m["margin"],
        unit="N m",
        samples=samples,
        summary=(
            f"kr_min = {m['kr_min']:.4g}, rho + D+ = {m['delta']:.4g}, margin = {m['margin']:.4g}"
        ),
        details=m,
    )
