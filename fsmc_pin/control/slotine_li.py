"""The Slotine-Li adaptive controller (Slotine & Li 1987), with a projected adaptation law.

With ``E = qd - q``, ``E' = qd' - q'``:

    s    = E' + Lambda E,      qr' = qd' + Lambda E,      qr'' = qd'' + Lambda E'
    tau  = Y(q, q', qr', qr'') theta_hat + armature qr'' + KD s
    theta_hat <- Proj(theta_hat + dt Gamma Y^T s)          (after the torque is formed)

where ``Y theta = M(q) qr'' + C(q, q') qr' + g(q) + F_v q' + F_c sgn(q')`` is
the Slotine-Li regressor, C Pinocchio's Coriolis matrix (``M' - 2C`` skew;
``pin.computeJointTorqueRegressor`` is ``Y(q, q', q', q'')`` only), ``sgn``
the robot's own Coulomb law (``tanh(q' / coulomb_velocity_scale)`` when that
scale is positive) and the armature (rotor inertia, on M's diagonal) a known
constant of the nominal model, not estimated. The parameters theta are, per
body, the 10 inertial parameters of ``pin.Inertia.toDynamicParameters``
(m, m c, the rotational inertia about the joint frame's origin), then the
viscous F_v and Coulomb F_c coefficient of each joint.

Projection (``Proj``, in the metric Gamma^-1 of the Lyapunov function, so
that it never increases the parameter error): every parameter stays in a
box around its nominal value, and the estimate stays *physically
consistent* in this sense: mass >= ``MIN_MASS_FRACTION`` times its nominal
value, F_v >= 0, F_c >= 0, and the diagonal of each body's rotational inertia
about its joint frame satisfies the triangle inequalities
``Iyy + Izz - Ixx >= 0`` (and permutations; each relaxed to the nominal
body's own value if a URDF's inertia breaks it). Not enforced: the full
positive definiteness of the 4 x 4 pseudo-inertia (off-diagonal products,
centre of mass inside the body).

The compiled kernel is in :mod:`.regressor_kernel` (it imports numba); the
Python path here computes the same regressor from Pinocchio's kinematics,
Jacobians and ``pin.bodyRegressor``, independently of those loops.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import ControllerError, GainError
from .base import Controller, as_gain
from .gain_rule import model_free_bound, torque_gains
from .kernel import lazy_law

__all__ = [
    "SlotineLi",
    "INERTIAL_NAMES",
    "BOUND_FRACTION",
    "MIN_MASS_FRACTION",
    "ADAPTATION_RATIO",
    "suggested_gamma",
]

#: The 10 inertial parameters of a body, in Pinocchio's order (signal row names).
INERTIAL_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: Default half-width of the box around each nominal parameter, relative to its scale.
BOUND_FRACTION = 0.5
#: The smallest mass an estimate may take, as a fraction of the body's nominal mass.
MIN_MASS_FRACTION = 1e-3
#: The adaptation rate asked of the blind gain rule, as a fraction of the bandwidth.
ADAPTATION_RATIO = 0.1

_SUPPORTED = {
    **dict.fromkeys(("JointModelRX", "JointModelRY", "JointModelRZ"), 0),
    **dict.fromkeys(("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"), 0),
    "JointModelRevoluteUnaligned": 0,
    "JointModelRevoluteUnboundedUnaligned": 0,
    **dict.fromkeys(("JointModelPX", "JointModelPY", "JointModelPZ"), 1),
    "JointModelPrismaticUnaligned": 1,
}


def suggested_gamma(scales, kd) -> float:
    """The blind rule's normalized adaptation gain [1/J] (the one place of the formula).

    Linearized, the normalized parameter error obeys ``phi' = -gamma (Y D)^T
    KD^-1 (Y D) phi`` (D the parameter scales); a column of Y D carrying the
    torque scale T then adapts at ``gamma T^2 / KD``. Asking that rate to be
    ``ADAPTATION_RATIO omega`` on the stiffest joint gives

        gamma = ADAPTATION_RATIO omega min(KD) / T^2,

    with T the largest ``gravity_max + friction_max + coriolis_max`` (the
    torques Y models; ``inertia_max omega^2`` if they are all zero).
    """
    w = float(scales.bandwidth_rad_s)
    T = float(np.max(model_free_bound(scales)))
    if T <= 0.0:
        T = float(np.max(scales.inertia_max)) * w * w
    return ADAPTATION_RATIO * w * float(np.min(kd)) / (T * T)


def _joint_axis(jm) -> tuple[int, np.ndarray]:
    """(kind, unit axis in the joint frame) of a supported one-DoF joint."""
    kind = _SUPPORTED[jm.shortname()]
    jd = jm.createData()
    # The motion subspace is constant for these joints: read it at the neutral coordinate.
    jm.calc(jd, np.array([1.0, 0.0]) if jm.nq == 2 else np.zeros(1))
    S = np.asarray(jd.S, dtype=float).reshape(6)
    return kind, (S[3:] if kind == 0 else S[:3]).copy()


def _check_model(robot) -> None:
    model = robot.model
    if model.njoints - 1 != model.nv:
        raise ControllerError(
            f"slotine_li: robot '{robot.name}' has {model.njoints - 1} joints for {model.nv} "
            "degrees of freedom; the estimates are logged one body per joint, so every joint "
            "must move exactly one body with one degree of freedom"
        )
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        if jm.shortname() not in _SUPPORTED or jm.nv != 1 or jm.idx_v != jid - 1:
            raise ControllerError(
                f"slotine_li: joint '{model.names[jid]}' of robot '{robot.name}' is a "
                f"{jm.shortname()}; the regressor handles one-DoF revolute and prismatic joints"
            )


def _gamma(value, n: int) -> np.ndarray:
    """gamma as 12 n values: a scalar, one per parameter kind (12) or one per parameter."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GainError(f"gain 'gamma': {value!r} is not a number or a vector") from None
    if arr.ndim == 0:
        arr = np.full(12 * n, float(arr))
    elif arr.shape == (12,) and n != 1:
        arr = np.concatenate([np.tile(arr[:10], n), np.repeat(arr[10:], n)])
    if arr.shape != (12 * n,):
        raise GainError(f"gain 'gamma': expected 1, 12 or {12 * n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise GainError(f"gain 'gamma': {arr.tolist()} must be finite and >= 0")
    return arr


class SlotineLi(Controller):
    """Slotine-Li adaptive control: ``tau = Y(q, q', qr', qr'') theta_hat + KD s``.

    Parameters
    ----------
    robot : Robot
        The nominal model: the regressor's structure (kinematics, friction
        law, armature) and the initial estimate theta_hat(0).
    lam : float or array_like
        Lambda [1/s], scalar or one per joint: ``s = E' + Lambda E``.
    kd : float or array_like
        KD [N m s/rad or N s/m], scalar or one per joint.
    gamma : float or array_like
        Normalized adaptation gain [1/J], >= 0 (0 freezes a parameter): a
        scalar, 12 values (one per kind: the 10 inertial ones, F_v, F_c) or
        one per parameter (12 nv). The law uses ``Gamma_k = gamma_k
        sigma_k^2`` with sigma_k the parameter's scale (see Notes), so
        that Gamma_k has the units [u^2/J] of its parameter's unit u.
    bound_fraction : float
        Half-width of each parameter's box [1], > 0: nominal +-
        ``bound_fraction max(|nominal|, sigma_k)``. Default 0.5.
    dt : float
        Sample time [s] (the adaptation is integrated at it, explicit Euler).

    Notes
    -----
    Scales sigma (per body, from the nominal model): mass m; first moments
    ``m l``; inertias ``m l^2`` with ``l = (trace(Ibar) / 2m)^(1/2)`` the
    body's radius of gyration about its joint frame; F_v and F_c the
    largest nominal coefficient of the arm. A zero scale (a massless body, a
    point mass at its joint's origin, an arm without friction) pins those
    parameters at their nominal value.

    Signals: ``e``, ``s``, and per joint j the estimate of body j's
    parameters (rows ``m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz``) and
    of joint j's friction (``fv``, ``fc``): the estimate the torque of the
    sample used. State: ``theta_hat`` (12 nv: the bodies' 10 each, then
    F_v, then F_c).
    """

    name = "slotine_li"
    model_based = True
    signal_names = ("e", "s", *INERTIAL_NAMES, "fv", "fc")
    state_names = ("theta_hat",)
    law = lazy_law("fsmc_pin.control.regressor_kernel:slotine_li_law")

    def __init__(self, robot, lam, kd, gamma, bound_fraction: float = BOUND_FRACTION, dt=1e-3):
        super().__init__(robot, dt)
        _check_model(robot)
        self.robot = robot
        n = self.n
        self.lam = as_gain(lam, n, "lam")
        self.kd = as_gain(kd, n, "kd")
        self.gamma = _gamma(gamma, n)
        frac = float(bound_fraction)
        if not (math.isfinite(frac) and frac > 0):
            raise GainError(f"parameter 'bound_fraction': {bound_fraction} must be > 0")
        self.bound_fraction = frac
        self._data = robot.model.createData()
        self.theta_nominal = self._nominal_parameters()
        self.scales = self._parameter_scales()
        self.Gamma = self.gamma * self.scales**2
        self.lower, self.upper, self.triangle = self._bounds()
        self.theta_hat = self.theta_nominal.copy()
        self._joints = [_joint_axis(robot.model.joints[j]) for j in range(1, n + 1)]
        self._geometry = self._geometry_array()

    # -- parameters and their bounds ---------------------------------------
    def _nominal_parameters(self) -> np.ndarray:
        model = self.robot.model
        inertial = [model.inertias[j].toDynamicParameters() for j in range(1, self.n + 1)]
        return np.concatenate([*inertial, self.robot.viscous, self.robot.coulomb])

    def _parameter_scales(self) -> np.ndarray:
        n, th = self.n, self.theta_nominal
        sig = np.empty(12 * n)
        for i in range(n):
            p = th[10 * i : 10 * i + 10]
            m = max(p[0], 0.0)
            trace = p[4] + p[6] + p[9]
            ell = math.sqrt(max(trace, 0.0) / (2.0 * m)) if m > 0 else 0.0
            sig[10 * i] = m
            sig[10 * i + 1 : 10 * i + 4] = m * ell
            sig[10 * i + 4 : 10 * i + 10] = m * ell * ell
        sig[10 * n : 11 * n] = np.max(np.abs(th[10 * n : 11 * n]))
        sig[11 * n :] = np.max(np.abs(th[11 * n :]))
        return sig

    def _bounds(self):
        n, th, f = self.n, self.theta_nominal, self.bound_fraction
        half = f * np.maximum(np.abs(th), self.scales)
        lo, hi = th - half, th + half
        for i in range(n):
            m = th[10 * i]
            lo[10 * i] = max(lo[10 * i], MIN_MASS_FRACTION * m)
            for k in (4, 6, 9):  # implied by the triangle inequalities, kept for the box
                lo[10 * i + k] = max(lo[10 * i + k], min(0.0, th[10 * i + k]))
        lo[10 * n :] = np.maximum(lo[10 * n :], 0.0)
        d = th[: 10 * n].reshape(n, 10)[:, [4, 6, 9]]
        tri = np.minimum(0.0, d.sum(axis=1, keepdims=True) - 2.0 * d).reshape(-1)
        return lo, hi, tri

    @property
    def parameter_names(self) -> list[str]:
        """``"<name>[<joint>]"`` for every entry of theta_hat."""
        names = [f"{p}[{j}]" for j in self.joint_names for p in INERTIAL_NAMES]
        return (
            names + [f"fv[{j}]" for j in self.joint_names] + [f"fc[{j}]" for j in self.joint_names]
        )

    def project(self, theta) -> np.ndarray:
        """theta projected onto the bounds (a new array; see the module docstring)."""
        return _project(
            np.array(theta, dtype=float), self.lower, self.upper, self.Gamma, self.triangle
        )

    # -- the regressor -------------------------------------------------------
    def regressor(self, q, v, w, a) -> np.ndarray:
        """Y (nv, 12 nv): Y theta = M(q) a + C(q, v) w + g(q) + F_v v + F_c sgn(v).

        ``q`` are joint coordinates (nv) or a configuration (nq); the
        armature term is not in Y (it is not estimated).
        """
        rob, n = self.robot, self.n
        model, data = rob.model, self._data
        cfg = rob._config(q)
        v, w, a = (rob._vec(x, n, what) for x, what in ((v, "v"), (w, "qr'"), (a, "qr''")))
        pin.forwardKinematics(model, data, cfg, v)
        J = pin.computeJointJacobians(model, data, cfg).copy()
        Y = np.zeros((n, 12 * n))
        W = [pin.Motion.Zero()] * (n + 1)
        A = [pin.Motion(-model.gravity.linear, np.zeros(3))] + [None] * n
        zero = pin.Motion.Zero()
        for i in range(1, n + 1):
            X, vi = data.liMi[i], data.v[i]
            S = data.oMi[i].actInv(pin.Motion(J[:, i - 1]))
            p = model.parents[i]
            W[i] = X.actInv(W[p]) + S * w[i - 1]
            A[i] = X.actInv(A[p]) + S * a[i - 1] + vi.cross(S * w[i - 1])
            # B(I, v) w through bodyRegressor's v x* I v, which is quadratic in v.
            vv, ww = vi, W[i]
            F = (
                pin.bodyRegressor(zero, A[i])
                - 0.5 * pin.bodyRegressor(zero, vv.cross(ww))
                + 0.5 * pin.bodyRegressor(vv + ww, zero)
                - 0.5 * pin.bodyRegressor(vv, zero)
                - 0.5 * pin.bodyRegressor(ww, zero)
            )
            Fw = data.oMi[i].toDualActionMatrix() @ F
            for j in model.supports[i].tolist()[1:]:
                Y[j - 1, 10 * (i - 1) : 10 * i] = J[:, j - 1] @ Fw
        idx = np.arange(n)
        Y[idx, 10 * n + idx] = v
        scale = rob.coulomb_velocity_scale
        Y[idx, 11 * n + idx] = np.tanh(v / scale) if scale > 0 else np.sign(v)
        return Y

    # -- the law -------------------------------------------------------------
    def reset(self) -> None:
        super().reset()
        self.theta_hat[:] = self.theta_nominal

    def _geometry_array(self) -> np.ndarray:
        """The nominal model's geometry as the law's regressor reads it (regressor_kernel)."""
        from .regressor_kernel import HEADER, JOINT_BLOCK

        model, n = self.robot.model, self.n
        head = [n, self.robot.coulomb_velocity_scale, self.dt, *model.gravity.linear]
        joints = []
        for j in range(1, n + 1):
            kind, axis = self._joints[j - 1]
            M = model.jointPlacements[j]
            joints += [model.parents[j] - 1, kind, *axis, *M.rotation.reshape(-1)]
            joints += [*M.translation, model.armature[j - 1]]
        geometry = np.array(head + joints, dtype=float)
        assert geometry.size == HEADER + JOINT_BLOCK * n
        return geometry

    def scratch_shape(self) -> tuple[int, ...]:
        return (2 * self.n + 12 * self.n * self.n,)  # w, ar and the regressor Y

    def params(self) -> dict:
        return {
            "dt": self.dt,
            "lam": self.lam.tolist(),
            "kd": self.kd.tolist(),
            "gamma": self.gamma.tolist(),
            "bound_fraction": self.bound_fraction,
        }

    @classmethod
    def suggest_params(cls, scales) -> dict:
        """The blind gain rule: Lambda = omega, KD = 2 inertia_max omega, gamma of
        :func:`suggested_gamma`; the box keeps :data:`BOUND_FRACTION`.
        """
        _, kd = torque_gains(scales)
        lam = float(scales.bandwidth_rad_s) * np.ones(scales.nv)
        return {"lam": lam, "kd": kd, "gamma": suggested_gamma(scales, kd)}


def _project(theta, lo, hi, gam, tri) -> np.ndarray:
    """The projection of :func:`.regressor_kernel.project_into`, in numpy (same steps)."""
    raw = theta.copy()
    out = np.clip(theta, lo, hi)
    for i in range(tri.size // 3):
        idx = [10 * i + 4, 10 * i + 6, 10 * i + 9]
        b = tri[3 * i : 3 * i + 3]
        if np.all(out[idx].sum() - 2.0 * out[idx] >= b):
            continue
        x = _nearest_diagonal(raw[idx], gam[idx], lo[idx], hi[idx], b)
        if x is not None:
            out[idx] = np.minimum(np.maximum(x, lo[idx]), hi[idx])
    return out


_T = np.array([[-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, -1.0]])


def _nearest_diagonal(y, g, lo, hi, b):
    """The exact projection of ``regressor_kernel._nearest_diagonal`` (active sets in the
    same order: fewest first, then by bit mask); None if no active set satisfies KKT."""
    A = np.vstack([np.eye(3), -np.eye(3), _T])
    c = np.concatenate([lo, -hi, b])
    tol = 1e-12 * max(float(np.max(np.abs(hi))), 1e-300)
    for size in range(4):
        for mask in range(512):
            act = [k for k in range(9) if (mask >> k) & 1]
            if len(act) != size:
                continue
            As = A[act]
            G = (As * g) @ As.T
            if size and (np.linalg.matrix_rank(G, tol=1e-12 * np.abs(G).max() + 1e-300) < size):
                continue
            mu = np.linalg.solve(G, c[act] - As @ y) if size else np.zeros(0)
            if np.any(mu < -1e-12 * (1.0 + np.abs(mu))):
                continue
            x = y + g * (As.T @ mu)
            if np.all(A @ x >= c - tol):
                return x
    return None
