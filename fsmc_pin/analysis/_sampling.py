"""The sampled states of a property check and the model terms evaluated at them.

States (q, q') are drawn from the joint-limit box (continuous joints: the
whole circle) and the velocity box of a provider (:mod:`._dynamics`); each
check then works on the arrays of :class:`Samples`, so that M, N and G are
evaluated once per state.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ._numerics import FD_STEP, derivative

__all__ = ["Samples", "available_memory", "sample_bytes", "sample_states"]


@dataclass
class Samples:
    """Seeded random states and the model terms at each of them (S states, nv joints).

    Attributes
    ----------
    theta, v, a : ndarray, shape (S, nv)
        Joint coordinates [rad or m], velocities [rad/s or m/s] and test
        accelerations [rad/s^2 or m/s^2] (the latter for the regressor
        identities only).
    M : ndarray, shape (S, nv, nv)
        M(q), symmetrized from its upper triangle [kg m^2].
    N : ndarray, shape (S, nv, nv)
        N(q, q') [kg m^2/s].
    N_vertex : ndarray, shape (S, nv, nv)
        N(q, q'_vertex), q'_vertex the corner of the velocity box in the
        orthant of q' (for N linear in q', ||N|| is convex in q', so its
        maximum over the box lies at a corner).
    G : ndarray, shape (S, nv)
        G(q) [N m or N].
    M_dot : ndarray, shape (S, nv, nv)
        M' along the motion, by central differences of M.
    coriolis_el : ndarray, shape (S, nv)
        Euler-Lagrange Coriolis vector ``M' q' - 1/2 d(q'^T M q')/dq`` from M alone.
    fd_step : float
        Finite-difference step [rad or m].
    G_rnea, M_rnea : ndarray or None
        Robot only: G from RNEA at rest and the unsymmetrized M from RNEA
        columns (armature included, as in CRBA).
    Y_full : ndarray or None
        Robot only: ``[Y, diag(q'), diag(sgn q')(, diag(q''))]`` stacked, shape (S nv, p).
    err_a, err_b : ndarray or None
        Robot only: relative residuals of the regressor identities
        (Pinocchio's regressor vs RNEA; full regressor vs inverse dynamics).
    """

    theta: np.ndarray
    v: np.ndarray
    a: np.ndarray
    M: np.ndarray
    N: np.ndarray
    N_vertex: np.ndarray
    G: np.ndarray
    M_dot: np.ndarray
    coriolis_el: np.ndarray
    fd_step: float
    G_rnea: np.ndarray | None = None
    M_rnea: np.ndarray | None = None
    Y_full: np.ndarray | None = None
    err_a: np.ndarray | None = None
    err_b: np.ndarray | None = None

    @property
    def size(self) -> int:
        """Number of sampled states S."""
        return self.theta.shape[0]

    @property
    def vnorm(self) -> np.ndarray:
        """||q'|| of each state, shape (S,)."""
        return np.linalg.norm(self.v, axis=1)


def sample_bytes(nv: int, n_params: int) -> int:
    """Bytes :class:`Samples` holds per state, for nv joints and n_params parameters.

    Five (nv, nv) matrices (M, N, N_vertex, M', M from RNEA), six nv vectors
    and the nv x n_params rows of the stacked regressor, in float64.
    """
    return 8 * (5 * nv * nv + 6 * nv + nv * n_params + 2)


def available_memory() -> int | None:
    """Memory the system can still give [bytes] (``MemAvailable``), or None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def sample_states(dyn, samples: int, rng: np.random.Generator) -> Samples:
    """Draw ``samples`` states from the provider's boxes and evaluate the model terms.

    The draws come in a fixed order (theta, v, a) so that a seed gives the
    same states whatever the model; the caller's ``rng`` goes on to draw the
    Slotine-Li test vectors.
    """
    S, nv = int(samples), dyn.nv
    lo, hi, vl = dyn.lo, dyn.hi, dyn.vlim
    TH = rng.uniform(lo, hi, (S, nv))
    V = rng.uniform(-vl, vl, (S, nv))
    A = rng.uniform(-vl, vl, (S, nv))  # test accelerations for the regressor identities
    smp = Samples(TH, V, A, fd_step=FD_STEP, **model_terms(dyn, TH, V, FD_STEP))
    if dyn.kind == "robot":
        _add_robot_terms(dyn, smp)
    return smp


def model_terms(dyn, TH, V, h) -> dict:
    """M, N, N at the velocity-box vertex, G, M' and the Euler-Lagrange vector per state."""
    S, nv = TH.shape
    vl = dyn.vlim
    eye = np.eye(nv)
    out = {
        "M": np.empty((S, nv, nv)),
        "N": np.empty((S, nv, nv)),
        "N_vertex": np.empty((S, nv, nv)),
        "G": np.empty((S, nv)),
        "M_dot": np.empty((S, nv, nv)),
        "coriolis_el": np.empty((S, nv)),
    }
    for i in range(S):
        th, v = TH[i], V[i]
        out["M"][i] = dyn.M(th)
        out["N"][i] = dyn.N(th, v)
        out["N_vertex"][i] = dyn.N(th, np.where(v >= 0, vl, -vl))
        out["G"][i] = dyn.G(th)
        # Property 6: M' by central differences along the motion.
        nrm = float(np.linalg.norm(v))
        Md = derivative(dyn.M, th, v / nrm, h) * nrm
        out["M_dot"][i] = Md
        # Property 2: Euler-Lagrange Coriolis vector from M alone.
        grad = np.array([v @ derivative(dyn.M, th, eye[k], h) @ v for k in range(nv)])
        out["coriolis_el"][i] = Md @ v - 0.5 * grad
    return out


def _add_robot_terms(dyn, smp: Samples) -> None:
    """RNEA-based M and G, and the regressor identities, at every state of a Robot."""
    S, nv = smp.theta.shape
    mdl, dat = dyn.model, dyn.data
    zero, eye = np.zeros(nv), np.eye(nv)
    phi_rb = dyn.nominal_parameters()
    nb10 = 10 * (dyn.model.njoints - 1)
    smp.G_rnea = np.empty((S, nv))
    smp.M_rnea = np.empty((S, nv, nv))
    smp.Y_full = np.empty((S * nv, len(dyn.parameter_names())))
    smp.err_a, smp.err_b = np.empty(S), np.empty(S)
    for i in range(S):
        v, a = smp.v[i], smp.a[i]
        q = dyn.conf(smp.theta[i])
        g0 = pin.rnea(mdl, dat, q, zero, zero).copy()
        smp.G_rnea[i] = g0
        # Unsymmetrized M from RNEA columns (armature included, as in CRBA).
        smp.M_rnea[i] = np.column_stack(
            [pin.rnea(mdl, dat, q, zero, eye[j]) - g0 for j in range(nv)]
        )
        Y = pin.computeJointTorqueRegressor(mdl, dat, q, v, a)
        tau = pin.rnea(mdl, dat, q, v, a).copy()
        scale = np.linalg.norm(tau) + 1e-300
        smp.err_a[i] = np.linalg.norm(Y @ phi_rb[:nb10] + dyn.armature * a - tau) / scale
        cols = [Y, np.diag(v), np.diag(dyn.sgn(v))]
        if dyn.has_armature:
            cols.append(np.diag(a))
        Yf = np.hstack(cols)
        smp.Y_full[i * nv : (i + 1) * nv] = Yf
        tau_f = dyn.robot.inverse_dynamics(q, v, a)
        smp.err_b[i] = np.linalg.norm(Yf @ phi_rb - tau_f) / (np.linalg.norm(tau_f) + 1e-300)
