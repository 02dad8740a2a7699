"""Closed-loop simulation of a robot arm (the plant) under a controller.

Numerics (see docs/simulation.md for the reasoning):

* The controller is sampled every ``dt`` [s] (default 1 ms, 1 kHz). At
  ``t_k = k dt`` it receives the measured joint coordinates and velocity
  (plus optional seeded Gaussian noise) and the reference at ``t_k``; its
  torque is saturated to the plant's effort limits and held constant
  (zero-order hold) until ``t_k+1``.
* Between samples the plant is integrated with ``substeps`` steps of the
  classical fixed-step Runge-Kutta 4 scheme, step ``h = dt / substeps``, in
  Pinocchio's configuration space: stage configurations are
  ``pin.integrate(model, q, c h v)``, so continuous joints (cos/sin pairs)
  stay on the circle. The acceleration is eq. (1) solved by ABA:
  ``M q'' + N q' + G + H(q') + tau_d = tau`` with the plant's friction
  H(q') = F_v q' + F_c sgn(q') and the disturbance tau_d (which opposes tau,
  as eq. (1) writes it) evaluated at each stage time.
* Divergence: after every step the state is checked; a non-finite value, a
  speed beyond ``divergence_factor`` times the URDF velocity limit, or a
  position beyond its limits by more than the width of the limit range
  raises :class:`~fsmc_pin.errors.SimulationDiverged` naming the time and
  the joint. No NaN ever reaches a result.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..errors import InputError, SimulationDiverged
from .result import Result
from .trajectories import as_reference, check_limits

__all__ = ["simulate", "SineDisturbance", "as_disturbance"]

# Speed bound used when a joint has no velocity limit in its URDF [rad/s or m/s].
_FALLBACK_SPEED = 1e3


class SineDisturbance:
    """tau_d(t) = amplitude sin(omega t + phase) on the selected joints.

    The paper's experiments use ``SineDisturbance(5.0, 3.0)`` (d = 5 sin 3t)
    on every joint.

    Parameters
    ----------
    amplitude : float or array_like
        Amplitude [N m or N], one value or one per joint.
    omega : float
        Angular frequency [rad/s].
    phase : float
        Phase [rad].
    joints : sequence of int, optional
        Joint indices that feel it; all joints when None.
    """

    def __init__(self, amplitude, omega: float, phase: float = 0.0, joints=None):
        self.amplitude = np.asarray(amplitude, dtype=float)
        self.omega = float(omega)
        self.phase = float(phase)
        self.joints = None if joints is None else [int(j) for j in joints]
        if not (np.all(np.isfinite(self.amplitude)) and math.isfinite(self.omega)):
            raise InputError("disturbance: amplitude and omega must be finite")

    def sample(self, t, n: int) -> np.ndarray:
        """tau_d at the times t [s], shape (len(t), n)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        amp = np.broadcast_to(self.amplitude, (n,)).copy()
        if self.joints is not None:
            mask = np.zeros(n, dtype=bool)
            for j in self.joints:
                if not 0 <= j < n:
                    raise InputError(f"disturbance: joint index {j} not in 0..{n - 1}")
                mask[j] = True
            amp[~mask] = 0.0
        return np.sin(self.omega * t + self.phase)[:, None] * amp[None, :]

    def __call__(self, t: float) -> np.ndarray:
        n = self.amplitude.size if self.amplitude.ndim else 1
        return self.sample([t], n)[0]

    def describe(self) -> dict:
        return {
            "kind": "sine",
            "amplitude": self.amplitude.tolist(),
            "omega": self.omega,
            "phase": self.phase,
            "joints": self.joints,
        }


class _FunctionDisturbance:
    def __init__(self, fn: Callable):
        self.fn = fn

    def sample(self, t, n: int) -> np.ndarray:
        out = np.empty((len(t), n))
        for k, tk in enumerate(t):
            try:
                val = np.asarray(self.fn(float(tk)), dtype=float)
                out[k] = np.broadcast_to(val, (n,))
            except (TypeError, ValueError) as exc:
                raise InputError(
                    f"disturbance: at t={tk:g} s it must return a number or {n} numbers: {exc}"
                ) from None
        bad = ~np.isfinite(out)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise InputError(f"disturbance: joint {j} is {out[k, j]} at t={t[k]:g} s")
        return out

    def describe(self) -> dict:
        return {"kind": "function", "name": getattr(self.fn, "__name__", repr(self.fn))}


def as_disturbance(obj):
    """None, an object with ``sample(t, n)``, or a callable ``t -> tau_d`` (scalar or nv)."""
    if obj is None or hasattr(obj, "sample"):
        return obj
    if callable(obj):
        return _FunctionDisturbance(obj)
    raise InputError(f"disturbance: {obj!r} is neither callable nor has sample(t, n)")


def _noise_levels(noise_std, nv):
    """(position std, velocity std) as nv-vectors, or None."""
    if noise_std is None:
        return None
    if isinstance(noise_std, dict):
        unknown = set(noise_std) - {"q", "v"}
        if unknown:
            raise InputError(f"noise_std: unknown keys {sorted(unknown)} (use 'q' and 'v')")
        pair = (noise_std.get("q", 0.0), noise_std.get("v", 0.0))
    elif np.ndim(noise_std) == 0:
        pair = (noise_std, noise_std)
    else:
        pair = tuple(noise_std)
        if len(pair) != 2:
            raise InputError("noise_std: give one value, (q_std, v_std) or {'q': .., 'v': ..}")
    out = []
    for label, val in zip(("q", "v"), pair):
        arr = np.broadcast_to(np.asarray(val, dtype=float), (nv,)).copy()
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise InputError(f"noise_std[{label}]: {arr.tolist()} must be finite and >= 0")
        out.append(arr)
    if not (out[0].any() or out[1].any()):
        return None
    return out


def _state_vector(x, n, what, robot):
    arr = np.asarray(x, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{what}: expected {n} finite values for robot '{robot.name}', got {x!r}")
    return arr.copy()


def _versions() -> dict:
    from .._version import __version__

    return {"fsmc_pin": __version__, "pinocchio": pin.__version__, "numpy": np.__version__}


def _diverged(t, theta, v, center, inv_halfwidth, vbound, names, kinds):
    """Build the SimulationDiverged error for the first offending joint."""
    for j, name in enumerate(names):
        unit = "m" if kinds[j] == "prismatic" else "rad"
        if not math.isfinite(theta[j]) or not math.isfinite(v[j]):
            return SimulationDiverged(
                f"simulation diverged at t={t:.6g} s: joint '{name}' has position "
                f"{theta[j]} {unit} and velocity {v[j]} {unit}/s (not finite)",
                time=t,
                joint=name,
            )
        if abs(v[j]) > vbound[j]:
            return SimulationDiverged(
                f"simulation diverged at t={t:.6g} s: joint '{name}' velocity "
                f"{v[j]:.4g} {unit}/s is beyond the bound {vbound[j]:.4g} {unit}/s",
                time=t,
                joint=name,
            )
        if abs(theta[j] - center[j]) * inv_halfwidth[j] > 1.0:
            return SimulationDiverged(
                f"simulation diverged at t={t:.6g} s: joint '{name}' position "
                f"{theta[j]:.4g} {unit} is far beyond its limits",
                time=t,
                joint=name,
            )
    return SimulationDiverged(  # pragma: no cover - the caller saw an offence
        f"simulation diverged at t={t:.6g} s", time=t, joint=names[0]
    )


_ENGINES = ("auto", "python", "compiled")


def _compiled_plan(engine, plant, controller):
    """(plan of the compiled loop or None, why not) for the engine option."""
    if engine not in _ENGINES:
        raise InputError(f"engine={engine!r}: must be one of " + ", ".join(_ENGINES))
    if engine == "python":
        return None, None
    try:
        from . import _compiled  # imports numba: only when the compiled engine may run
    except ImportError as exc:  # pragma: no cover - numba is a dependency
        plan, why = None, f"numba cannot be imported ({exc})"
    else:
        plan, why = _compiled.plan(plant, controller)
    if plan is None and engine == "compiled":
        raise InputError(f"engine='compiled' cannot run this case: {why}")
    return plan, why


def simulate(
    plant,
    controller,
    reference,
    duration: float,
    *,
    dt: float = 1e-3,
    substeps: int = 1,
    disturbance=None,
    noise_std=None,
    seed: int | None = None,
    saturate: bool = True,
    q0=None,
    v0=None,
    check_reference: bool = True,
    divergence_factor: float = 10.0,
    scenario: str | None = None,
    metadata: dict | None = None,
    engine: str = "auto",
) -> Result:
    """Simulate the plant under the controller, tracking the reference.

    Parameters
    ----------
    plant : Robot
        The arm that is simulated (possibly :meth:`~fsmc_pin.robot.Robot.perturbed`).
        Its friction and effort limits are used.
    controller : Controller
        Called as ``controller(t, q, v, qd, vd, ad)`` every ``dt``; q are the
        plant's joint coordinates (nv, continuous joints unwrapped). It is
        :meth:`reset` first. Its ``dt`` must equal ``dt``.
    reference : reference or callable
        ``t -> (qd, qd', qd'')``, see :mod:`fsmc_pin.trajectories`.
    duration : float
        Simulated time [s], a multiple of ``dt``.
    dt : float
        Controller sample time [s]; the torque is held over each sample.
    substeps : int
        RK4 steps per sample (integration step ``dt / substeps``).
    disturbance : callable or SineDisturbance, optional
        tau_d(t) [N m or N], a scalar (every joint) or nv values; with the
        sign of eq. (1), it opposes the applied torque.
    noise_std : float, (float, float) or {'q': .., 'v': ..}, optional
        Standard deviation of zero-mean Gaussian noise added to the measured
        position [rad or m] and velocity [rad/s or m/s] the controller sees.
    seed : int, optional
        Seed of the noise generator; drawn and recorded when noise is on and
        no seed is given.
    saturate : bool
        Clip the torque to the plant's URDF effort limits (joints whose limit
        is 0 or infinite are not clipped).
    q0, v0 : array_like, optional
        Initial joint coordinates (nv, or an nq configuration) and velocity;
        zero (the neutral configuration, at rest) by default.
    check_reference : bool
        Check the reference against the position and velocity limits first
        (:func:`~fsmc_pin.trajectories.check_limits`).
    divergence_factor : float
        A speed above this multiple of the velocity limit counts as divergence.
    scenario : str, optional
        Scenario name recorded in the metadata.
    metadata : dict, optional
        Extra JSON-ready entries merged into the result's metadata.
    engine : {"auto", "python", "compiled"}
        "python": the loop below, the reference. "compiled": the same loop
        compiled with numba (:mod:`fsmc_pin._compiled`; plants of one-DoF
        revolute, continuous or prismatic joints under any registry
        controller: ``pd``, ``fsmc``, ``fuzzy_smc``, ``smc``, ``smc_bl``,
        ``pd_gravity``, ``ctc``), an InputError saying why if the case is not
        supported. "auto": compiled when supported, else Python. The engine
        used is recorded in ``metadata["simulate"]["engine"]``.

    Returns
    -------
    Result

    Raises
    ------
    InputError
        On malformed options or a reference outside the limits.
    SimulationDiverged
        When the state blows up (naming time and joint).
    """
    nv, nq = plant.nv, plant.nq
    model, data = plant.model, plant.data
    names = plant.joint_names
    kinds = plant.joint_types

    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"dt={dt}: must be a positive sample time [s]")
    if int(substeps) != substeps or substeps < 1:
        raise InputError(f"substeps={substeps}: must be an integer >= 1")
    substeps = int(substeps)
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration={duration}: must be a positive time [s]")
    n_steps = int(round(duration / dt))
    if n_steps < 1 or abs(n_steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise InputError(f"duration={duration} s is not a whole number of samples dt={dt} s")
    cdt = getattr(controller, "dt", dt)
    if abs(float(cdt) - dt) > 1e-12 * dt:
        raise InputError(
            f"controller '{getattr(controller, 'name', controller)}' has dt={cdt} s "
            f"but the simulation samples every dt={dt} s"
        )
    if getattr(controller, "n", nv) != nv:
        raise InputError(f"controller is built for {controller.n} joints, the plant has {nv}")
    if not (math.isfinite(divergence_factor) and divergence_factor > 1):
        raise InputError(f"divergence_factor={divergence_factor}: must be > 1")

    ref = as_reference(reference, nv)
    if check_reference:
        check_limits(ref, plant, duration, dt=dt)
    dist = as_disturbance(disturbance)

    # -- initial state -------------------------------------------------------
    if q0 is None:
        theta = np.zeros(nv)
    else:
        arr = np.asarray(q0, dtype=float)
        if arr.shape == (nq,) and nq != nv:
            theta = plant.joint_coordinates(_state_vector(arr, nq, "q0", plant))
        else:
            theta = _state_vector(arr, nv, "q0", plant)
    v = np.zeros(nv) if v0 is None else _state_vector(v0, nv, "v0", plant)
    q = plant.configuration(theta)
    euclidean = nq == nv  # then q is theta and pin.integrate is q + dq

    # -- everything the loop reads, precomputed --------------------------------
    T = np.arange(n_steps + 1) * dt
    QD, VD, AD = (np.ascontiguousarray(x) for x in ref.sample(T))
    h = dt / substeps
    if dist is not None:
        t_half = np.arange(2 * n_steps * substeps + 1) * (h / 2)
        D = np.ascontiguousarray(dist.sample(t_half, nv))
        if D.shape != (t_half.size, nv):
            raise InputError(f"disturbance: expected {nv} values per time, got {D.shape[1:]}")
    else:
        D = None

    levels = _noise_levels(noise_std, nv)
    if levels is not None and seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**32))
    if levels is not None:
        rng = np.random.default_rng(seed)
        NQ = rng.standard_normal((n_steps + 1, nv)) * levels[0]
        NV = rng.standard_normal((n_steps + 1, nv)) * levels[1]
    else:
        NQ = NV = None

    limit = plant.effort_limits
    limit = np.where(np.isfinite(limit) & (limit > 0), limit, np.inf)
    sat_on = bool(saturate) and bool(np.isfinite(limit).any())
    neg_limit = -limit

    lo, hi = plant.position_limits
    # A URDF without <limit lower/upper> gives lo == hi (Pinocchio reads 0, 0): no limit.
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    lo_f, hi_f = np.where(finite, lo, 0.0), np.where(finite, hi, 1.0)
    center = np.where(finite, 0.5 * (lo_f + hi_f), 0.0)
    # |theta - center| <= 1.5 (hi - lo): beyond the limits by more than the range width.
    inv_halfwidth = np.where(finite, 1.0 / (1.5 * (hi_f - lo_f)), 0.0)
    vlim = plant.velocity_limits
    vbound = np.where(np.isfinite(vlim) & (vlim > 0), divergence_factor * vlim, _FALLBACK_SPEED)
    inv_vbound = 1.0 / vbound

    fv = plant.viscous.copy()
    fc = plant.coulomb.copy()
    cscale = plant.coulomb_velocity_scale
    has_coulomb = bool(np.any(fc != 0))

    Q = np.empty((n_steps + 1, nv))
    V = np.empty((n_steps + 1, nv))
    TAU = np.empty((n_steps + 1, nv))
    TAU_CMD = np.empty((n_steps + 1, nv))

    plan, fallback = _compiled_plan(engine, plant, controller)
    controller.reset()
    sig_names = tuple(getattr(controller, "signal_names", ()))
    sig_bufs = None

    aba = pin.aba
    integrate = pin.integrate
    sign = np.sign
    tanh = np.tanh
    h2 = 0.5 * h
    h6 = h / 6.0

    def friction(vel):
        # Inline H(q') of the plant (Robot._friction without the checks).
        if not has_coulomb:
            return fv * vel
        if cscale > 0:
            return fv * vel + fc * tanh(vel / cscale)
        return fv * vel + fc * sign(vel)

    if plan is not None:
        from . import _compiled

        _compiled.warm_up()  # compile (or load) once per process, outside the timing
    wall0 = _time.perf_counter()
    if plan is not None:
        status, k, theta_end, v_end, sig_bufs = plan.run(
            theta=theta, v=v, T=T, QD=QD, VD=VD, AD=AD, D=D, NQ=NQ, NV=NV,
            Q=Q, V=V, TAU=TAU, TAU_CMD=TAU_CMD, fv=fv, fc=fc, cscale=cscale,
            has_coulomb=has_coulomb, limit=limit, sat_on=sat_on, center=center,
            inv_halfwidth=inv_halfwidth, inv_vbound=inv_vbound, euclidean=euclidean,
            n_steps=n_steps, substeps=substeps, h=h,
        )  # fmt: skip
        if status == 1:
            raise _diverged(T[k + 1], theta_end, v_end, center, inv_halfwidth, vbound, names, kinds)
        if status == 2:  # a NaN reached the fuzzy engine: rerun in Python for its exact error
            plan, fallback, sig_bufs = None, "NaN controller input", None
            controller.reset()
    if plan is None:
        j = 0  # index into the half-step disturbance grid
        for k in range(n_steps + 1):
            t = T[k]
            if NQ is None:
                qm, vm = theta, v
            else:
                qm, vm = theta + NQ[k], v + NV[k]
            tc = controller(t, qm, vm, QD[k], VD[k], AD[k])
            TAU_CMD[k] = tc
            if sat_on:
                tau = np.minimum(np.maximum(TAU_CMD[k], neg_limit), limit)
                TAU[k] = tau
            else:
                tau = TAU_CMD[k].copy()
                TAU[k] = tau
            Q[k] = theta
            V[k] = v
            if sig_names:
                sig = controller.signals
                if sig_bufs is None:
                    sig_bufs = [
                        (name, np.zeros((n_steps + 1, *np.shape(sig[name])))) for name in sig_names
                    ]
                for name, buf in sig_bufs:
                    buf[k] = sig[name]
            if k == n_steps:
                break  # the last sample records the state and the next command only

            for _ in range(substeps):
                if D is None:
                    f0 = fm = f1 = tau
                else:
                    f0 = tau - D[j]
                    fm = tau - D[j + 1]
                    f1 = tau - D[j + 2]
                j += 2
                a1 = aba(model, data, q, v, f0 - friction(v))
                v2 = v + h2 * a1
                q2 = integrate(model, q, h2 * v)
                a2 = aba(model, data, q2, v2, fm - friction(v2))
                v3 = v + h2 * a2
                q3 = integrate(model, q, h2 * v2)
                a3 = aba(model, data, q3, v3, fm - friction(v3))
                v4 = v + h * a3
                q4 = integrate(model, q, h * v3)
                a4 = aba(model, data, q4, v4, f1 - friction(v4))
                dq = h6 * (v + 2.0 * (v2 + v3) + v4)
                q = integrate(model, q, dq)
                theta = q if euclidean else theta + dq
                v = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)

            # Divergence: NaN makes the comparisons False, so it is caught too.
            if not (
                (np.abs(v) * inv_vbound).max() <= 1.0
                and (np.abs(theta - center) * inv_halfwidth).max() <= 1.0
                and (euclidean or np.isfinite(theta).all())
            ):
                raise _diverged(T[k + 1], theta, v, center, inv_halfwidth, vbound, names, kinds)
    wall = _time.perf_counter() - wall0

    bad = ~np.isfinite(TAU_CMD)
    if bad.any():
        k, jj = np.argwhere(bad)[0]
        raise SimulationDiverged(
            f"simulation diverged at t={T[k]:.6g} s: the controller's torque for joint "
            f"'{names[jj]}' is {TAU_CMD[k, jj]}",
            time=T[k],
            joint=names[jj],
        )

    signals = {name: buf for name, buf in (sig_bufs or [])}
    hit = TAU != TAU_CMD
    count = hit.sum(axis=0)
    first_time = [float(T[np.argmax(hit[:, i])]) if count[i] else None for i in range(nv)]
    saturation = {
        "enabled": sat_on,
        "limits": [None if not math.isfinite(x) else float(x) for x in limit],
        "hit": bool(count.any()),
        "count": count.tolist(),
        "fraction": (count / T.size).tolist(),
        "first_time": first_time,
    }
    try:
        ctrl_params = controller.params()
    except Exception:  # a params() that fails must not lose the run
        ctrl_params = {}
    meta = {
        "scenario": scenario,
        "joint_names": names,
        "joint_types": kinds,
        "robot": {
            "spec": plant.name,
            "urdf": str(plant.urdf_path),
            "locked_joints": plant.locked_joints,
            "coulomb_velocity_scale": plant.coulomb_velocity_scale,
            "perturbation": plant.perturbation,
            "viscous": plant.viscous.tolist(),
            "coulomb": plant.coulomb.tolist(),
        },
        "controller": {
            "name": getattr(controller, "name", type(controller).__name__),
            "class": type(controller).__name__,
            "model_based": bool(getattr(controller, "model_based", False)),
            "params": ctrl_params,
        },
        "simulate": {
            "duration": duration,
            "dt": dt,
            "substeps": substeps,
            "integrator": "rk4",
            "zero_order_hold": True,
            "saturate": bool(saturate),
            "noise_std": None if levels is None else [levels[0].tolist(), levels[1].tolist()],
            "seed": seed,
            "q0": Q[0].tolist(),
            "v0": V[0].tolist(),
            "disturbance": None if dist is None else dist.describe(),
            "reference": ref.describe() if hasattr(ref, "describe") else None,
            "divergence_factor": divergence_factor,
            "engine": "python" if plan is None else "compiled",
            "engine_fallback": fallback,
        },
        "saturation": saturation,
        "versions": _versions(),
        "wall_time_s": wall,
    }
    if metadata:
        meta.update(metadata)
    return Result(
        t=T, q=Q, v=V, qd=QD, vd=VD, ad=AD, tau=TAU, tau_cmd=TAU_CMD, signals=signals, metadata=meta
    )
