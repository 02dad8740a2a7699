"""The boundary-layer width rule of the smc_bl baseline: ``phi = rho K dt / m_min``.

``m_min`` (:func:`mass_scale`) is the smallest eigenvalue of the nominal mass
matrix along a scenario's run. Inside the layer ``sat(s / phi)`` is a gain
``K / phi`` on ``s``, and with the zero-order hold one sample changes ``s`` by
about ``dt K / (m phi) s``: the slowest-inertia direction over-corrects when
``rho < 1`` and diverges within the layer when ``rho < 1/2``. Used by the
smc_bl study, the reproduction and examples/own_urdf/arm_gains.py.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from ..scenarios import load_scenario
from .common import round3

__all__ = ["mass_scale", "smallest_mass_eigenvalue", "phi_rule"]

#: Samples of the reference over the run at which :func:`mass_scale` looks.
_MASS_SAMPLES = 2001


def mass_scale(scenario) -> float:
    """Smallest eigenvalue of the nominal mass matrix along a scenario's run [kg m^2].

    The minimum over ``q(0)`` and the reference ``qd(t)`` at
    :data:`_MASS_SAMPLES` evenly spaced times over the scenario's duration:
    the configurations the arm visits (up to its tracking error). Mixed
    revolute/prismatic arms mix kg m^2 and kg, as ``M`` itself does in joint
    coordinates; the eigenvalue is that of the matrix the sampled loop sees.
    ``scenario`` is a :class:`~fsmc_pin.studies.scenarios.Scenario` or a bundled name.
    """
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    rob = sc.nominal_robot()
    qd, _, _ = sc.make_reference().sample(np.linspace(0.0, sc.duration, _MASS_SAMPLES))
    q0 = np.asarray(sc._vector(sc.initial["q0"], rob.nv, "initial.q0"), dtype=float)
    return smallest_mass_eigenvalue(rob, itertools.chain([q0], np.asarray(qd)))


def smallest_mass_eigenvalue(robot, thetas) -> float:
    """min over ``thetas`` (joint coordinates, nv each) of the smallest eigenvalue of M [kg m^2]."""
    lam = math.inf
    for q in thetas:
        m = robot.mass_matrix(robot.configuration(q))
        lam = min(lam, float(np.linalg.eigvalsh(0.5 * (m + m.T))[0]))
    return lam


def phi_rule(rho: float, k, dt: float, m_min: float):
    """Boundary-layer width ``phi = rho K dt / m_min`` [rad/s or m/s], 3 significant digits.

    ``k``: switching gain K [N m or N], scalar or per joint; ``dt``: sample
    time [s]; ``m_min``: :func:`mass_scale` [kg m^2]. With per-joint K the rule
    gives every joint the same layer gain ``K_j / phi_j = m_min / (rho dt)``,
    so one sample of the sampled loop ``s <- (1 - dt M^-1 K / phi) s`` moves
    the slowest-inertia direction by at most ``1 / rho`` of ``s``. Returns a
    float for a scalar ``k``, else a list.
    """
    kk = np.asarray(k, dtype=float)
    phi = rho * kk * dt / m_min
    if kk.ndim == 0:
        return round3(float(phi))
    return [round3(float(x)) for x in phi]
