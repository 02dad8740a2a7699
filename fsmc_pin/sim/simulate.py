"""Closed-loop simulation of a robot arm (the plant) under a controller.

Numerics (see docs/simulation.md for the reasoning):

* The controller is sampled every ``dt`` [s] (default 1 ms, 1 kHz). At
  ``t_k = k dt`` it receives the measured joint coordinates and velocity
  (plus optional seeded Gaussian noise) and the reference at ``t_k``; its
  torque is saturated to the plant's effort limits and held constant
  (zero-order hold) until ``t_k+1``. The sensing and actuation models
  (:mod:`~fsmc_pin.sim.sensing`, :mod:`~fsmc_pin.sim.actuation`) add encoder
  resolution, filtering, latency, delay, rate limits and a current-loop lag.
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

import dataclasses
import math
import time as _time

import numpy as np
import pinocchio as pin

from .. import limits
from .._version import __version__
from ..errors import InputError
from . import recording as _recording
from .actuation import Actuation
from .chunked import ChunkedRun, controller_name
from .devices import Devices, device_options
from .disturbances import SineDisturbance, as_disturbance
from .engines import (
    ENGINES,
    Engine,
    EngineRefused,
    EngineRun,
    available_engines,
    choose_engine,
    register_engine,
)
from .events import split_events, wrench_frame
from .initial import initial_state, position_bounds
from .recording import (
    check_record_every,
    check_run_memory,
)
from .result import Result
from .sensing import Sensing
from .trajectories import as_reference, check_limits

# SineDisturbance and as_disturbance are re-exported: this was their module; the
# engines registry's names are re-exported beside the engine option they serve.
__all__ = [
    "simulate",
    "Sensing",
    "Actuation",
    "SineDisturbance",
    "as_disturbance",
    "ENGINES",
    "Engine",
    "EngineRun",
    "register_engine",
    "available_engines",
]

# Speed bound used when a joint has no velocity limit in its URDF [rad/s or m/s].
_FALLBACK_SPEED = 1e3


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
    saturate: bool | None = None,
    sensing=None,
    actuation=None,
    events=None,
    q0=None,
    v0=None,
    check_reference: bool = True,
    divergence_factor: float = 10.0,
    scenario: str | None = None,
    metadata: dict | None = None,
    engine: str = "auto",
    record_every: int = 1,
) -> Result:
    """Simulate the plant under the controller, tracking the reference.

    Parameters
    ----------
    plant : Robot
        The arm that is simulated (possibly :meth:`~fsmc_pin.model.robot.Robot.perturbed`).
        Its friction and effort limits are used.
    controller : Controller
        Called as ``controller(t, q, v, qd, vd, ad)`` every ``dt``; q are the
        plant's joint coordinates (nv, continuous joints unwrapped). It is
        :meth:`reset` first. Its ``dt`` must equal ``dt``.
    reference : reference or callable
        ``t -> (qd, qd', qd'')``, see :mod:`fsmc_pin.sim.trajectories`.
    duration : float
        Simulated time [s], a multiple of ``dt``.
    dt : float
        Controller sample time [s]; the torque is held over each sample.
    substeps : int
        RK4 steps per sample (integration step ``dt / substeps``).
    disturbance : disturbance, callable or list of them, optional
        tau_d(t) [N m or N], a scalar (every joint) or nv values; with the
        sign of eq. (1), it opposes the applied torque. A list is summed
        (:mod:`~fsmc_pin.sim.disturbances`: sine, step, band-limited random).
    noise_std : float, (float, float) or {'q': .., 'v': ..}, optional
        Standard deviation of zero-mean Gaussian noise added to the measured
        position [rad or m] and velocity [rad/s or m/s] the controller sees
        (``sensing``'s ``noise_q, noise_v``, which it must not also set).
    seed : int, optional
        Seed of the noise generator; drawn and recorded when noise is on and
        no seed is given (``sensing.noise_seed``).
    saturate : bool, optional
        Clip the torque to the effort limits (the URDF's unless ``actuation``
        gives others; joints whose limit is 0 or infinite are not clipped).
        Default: ``actuation.saturate`` (True).
    sensing : Sensing or dict, optional
        What the controller measures (:class:`~fsmc_pin.sim.sensing.Sensing`:
        encoder resolution, velocity by difference and low-pass, noise,
        latency); default: the plant's exact state.
    actuation : Actuation or dict, optional
        How the command becomes the plant's torque
        (:class:`~fsmc_pin.sim.actuation.Actuation`: compute delay,
        resolution, effort and rate limits, current-loop lag); default: the
        command clipped to the URDF's limits and held over the sample.
    events : list, optional
        :class:`~fsmc_pin.sim.events.PayloadChange` (a payload fixed to or
        removed from a frame at a time: the plant changes, the controller's
        model does not) and :class:`~fsmc_pin.sim.events.ExternalWrench` (a
        force and torque at a frame, ``tau = J^T F`` at every RK4 stage; one
        frame per run).
    q0, v0 : array_like, optional
        Initial joint coordinates (nv, or an nq configuration) and velocity;
        zero (the neutral configuration, at rest) by default.
    check_reference : bool
        Check the reference against the position and velocity limits first
        (:func:`~fsmc_pin.sim.trajectories.check_limits`).
    divergence_factor : float
        A speed above this multiple of the velocity limit counts as divergence.
    scenario : str, optional
        Scenario name recorded in the metadata.
    metadata : dict, optional
        Extra JSON-ready entries merged into the result's metadata. Its
        ``"controller_label"`` (a scenario's ``[controllers.LABEL]``, which
        :meth:`Scenario.run <fsmc_pin.studies.scenarios.Scenario.run>` gives)
        is the name errors of the controller's own code give it.
    engine : {"auto", "python", "compiled", "debug"} or a registered name
        "python": :mod:`~fsmc_pin.sim.python_loop`, the reference (a
        controller's law runs compiled and bounds-checked there). "debug":
        the Python loop with the law run as plain Python (pdb and ``print``
        work inside it; slow).
        "compiled": the same loop compiled with numba
        (:mod:`fsmc_pin.sim.compiled`; plants of one-DoF revolute,
        continuous or prismatic joints under any controller with a kernel,
        :mod:`fsmc_pin.control.kernel`), an InputError saying why if the
        case is not supported. "auto": compiled when supported, else Python.
        Any other name is an engine of the registry
        (:func:`~fsmc_pin.sim.engines.register_engine`,
        :func:`~fsmc_pin.sim.engines.available_engines`).
        The engine used is recorded in ``metadata["simulate"]["engine"]``.
    record_every : int
        Keep every ``record_every``-th sample (k = 0, N, 2N, ...) in the
        result. The metrics are computed on every sample all the same and
        stored in ``metadata["metrics"]`` (``Result.metrics()`` returns
        them). The reference, disturbance and noise are precomputed in chunks
        of :data:`~fsmc_pin.sim.recording.CHUNK_SAMPLES` samples, so memory
        grows with the recorded samples only; a run that would not fit in
        the available memory is refused before it starts, with the estimate
        and the ``record_every`` that fits.

    Returns
    -------
    Result

    Raises
    ------
    InputError
        On malformed options or a reference outside the limits.
    SimulationDiverged
        When the state blows up (naming time, joint and controller).
    KernelError
        When the controller's compiled kernel is malformed or does not compile.
    ControllerError
        When the controller's own code raises or calls ``sys.exit`` during the
        run (naming the time, and its file and line); a
        :class:`~fsmc_pin.errors.PluginError` when its ``params()`` fails or
        is not a JSON-ready dict (:func:`~fsmc_pin.control.registry.checked_params`).
    """
    dt, substeps, duration, n_steps = _check_timing(dt, substeps, duration)
    record_every = check_record_every(record_every, n_steps)
    _check_controller(controller, dt, plant.nv, plant)
    if not (math.isfinite(divergence_factor) and divergence_factor > 1):
        raise InputError(f"divergence_factor={divergence_factor}: must be > 1")
    ref = as_reference(reference, plant.nv)
    dist = as_disturbance(disturbance)
    theta, v = initial_state(plant, q0, v0)
    _check_step_stability(plant, theta, dt, substeps)
    devices = _devices(sensing, actuation, noise_std, seed, saturate, plant, dt, substeps)
    seed, act = devices.sensing.noise_seed, devices.actuation
    if devices.latency >= n_steps:
        raise InputError(
            f"sensing.latency={devices.latency} samples: at least the whole run ({n_steps} "
            "samples): the controller would never see the plant move"
        )
    payloads, wrenches = split_events(events)
    wrench = wrench_frame(plant, wrenches[0].frame) if wrenches else None
    check_run_memory(controller, n_steps, record_every, plant.nv)
    if check_reference:
        check_limits(ref, plant, duration, dt=dt)
    bounds = _plant_bounds(plant, act, divergence_factor)
    used, plan, fallback = choose_engine(engine, plant, controller)  # prepared: untimed
    _check_engine(used, devices, wrenches)
    run = ChunkedRun(plant, controller, ref, dist, devices, dt, substeps, n_steps, bounds)
    run.set_events(payloads, wrenches, wrench)
    run.label = _label(metadata)  # the name the controller's own errors give it
    wall0 = _time.perf_counter()
    try:
        rec, sat, acc = run.execute(used, plan, record_every, theta, v)
    except EngineRefused as exc:  # e.g. the kernel refused an input: Python says why
        used, plan, fallback = ENGINES["python"], None, str(exc)
        wall0 = _time.perf_counter()
        rec, sat, acc = run.execute(used, None, record_every, theta, v)
    wall = _time.perf_counter() - wall0
    a, levels = rec.arrays, devices.levels
    options = {
        "duration": duration, "dt": dt, "substeps": substeps, "saturate": bool(act.saturate),
        "noise_std": None if levels is None else [levels[0].tolist(), levels[1].tolist()],
        "events": [e.describe() for e in (*payloads, *wrenches)],
        "seed": seed, "q0": a["q"][0].tolist(), "v0": a["v"][0].tolist(),
        "disturbance": None if dist is None else dist.describe(),
        "reference": ref.describe() if hasattr(ref, "describe") else None,
        "divergence_factor": divergence_factor, "record_every": record_every,
        "engine": used.name, "engine_fallback": fallback, **devices.describe(),
    }  # fmt: skip
    meta = _metadata(plant, controller, scenario, options, sat.report(), wall, run.label)
    _run_metrics(meta, acc, ref, rec.t, a["q"])
    if metadata:
        meta.update(metadata)
    return Result(
        t=rec.t, q=a["q"], v=a["v"], qd=a["qd"], vd=a["vd"], ad=a["ad"], tau=a["tau"],
        tau_cmd=a["tau_cmd"], tau_applied=a["tau_applied"], q_measured=a["q_measured"],
        v_measured=a["v_measured"], signals=rec.signals, metadata=meta,
        signal_units=_recording.signal_units(controller, rec.signals),
    )  # fmt: skip


def _devices(sensing, actuation, noise_std, seed, saturate, plant, dt, substeps) -> Devices:
    """The run's :class:`Devices`; a noise seed drawn (and recorded) when none is given."""
    sens, act = device_options(sensing, actuation, noise_std, seed, saturate, plant.nv)
    if sens.has_noise and sens.noise_seed is None:
        sens = dataclasses.replace(sens, noise_seed=int(np.random.SeedSequence().entropy % 2**32))
    return Devices(sens, act, plant.nv, dt, substeps, act.limits(plant)[0])


def _run_metrics(meta: dict, acc, ref, t, q) -> None:
    """Into ``meta``: the metrics of every sample (``record_every`` > 1) and, for a
    task-space reference (:mod:`~fsmc_pin.sim.cartesian`), its frame error on the
    recorded samples (``meta["task_space"]``)."""
    if acc is not None:
        meta["metrics"] = acc.summary()
    if hasattr(ref, "task_space_metrics"):
        meta["task_space"] = ref.task_space_metrics(t, q)


def _check_engine(engine, devices, wrenches) -> None:
    """An engine without device support runs ideal devices and no wrench only."""
    if not engine.devices and (not devices.ideal or wrenches):
        raise InputError(
            f"engine={engine.name!r} does not apply sensing and actuation models or external "
            "wrenches (Engine.devices): run it without them, or use engine 'python' or 'compiled'"
        )


def _check_timing(dt, substeps, duration):
    """(dt, substeps, duration, n_steps), validated (bounds: :mod:`fsmc_pin.limits`)."""
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"dt={dt}: must be a positive sample time [s]")
    limits.check_dt(dt, f"dt={dt:.4g}")
    if isinstance(substeps, bool) or not limits.is_whole(substeps) or substeps < 1:
        raise InputError(f"substeps={limits.quote(substeps)}: must be an integer >= 1")
    limits.check_at_most(substeps, limits.MAX_SUBSTEPS, "substeps", "RK4 steps per sample")
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration={duration}: must be a positive time [s]")
    limits.check_at_most(duration, limits.MAX_DURATION_S, "duration", "s")
    n_steps = int(round(duration / dt))
    if n_steps < 1 or abs(n_steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise InputError(f"duration={duration} s is not a whole number of samples dt={dt} s")
    return dt, int(substeps), duration, n_steps


def _label(metadata) -> str | None:
    """The controller's label given in ``metadata`` (``"controller_label"``), or None."""
    label = metadata.get("controller_label") if isinstance(metadata, dict) else None
    return label if isinstance(label, str) and label else None


def _check_controller(controller, dt, nv, plant=None):
    cdt = getattr(controller, "dt", dt)
    if abs(float(cdt) - dt) > 1e-12 * dt:
        raise InputError(
            f"controller '{controller_name(controller)}' has dt={cdt} s "
            f"but the simulation samples every dt={dt} s"
        )
    if getattr(controller, "n", nv) != nv:
        raise InputError(
            f"controller '{controller_name(controller)}' is built for {controller.n} joints, "
            f"the plant has {nv}"
        )
    if plant is not None and getattr(controller, "robot", None) is plant:
        # Model error is the difference between the nominal model and the plant: the
        # controller must hold its own Robot, never the object being simulated.
        raise InputError(
            f"controller '{controller_name(controller)}': its nominal model is the plant "
            "object itself; give it its own Robot (load_robot(...) again, or simulate "
            "nominal.perturbed(...))"
        )


#: RK4's stability limit on the negative real axis: h lambda < 2.785 for x' = -lambda x.
RK4_REAL_LIMIT = 2.785


def _check_step_stability(plant, theta, dt: float, substeps: int) -> None:
    """Refuse an RK4 step too long for the plant's viscous friction, before any work.

    A light joint with a large viscous coefficient is a stiff first-order
    system (time constant M_ii / F_v): past RK4's stability limit the state
    explodes within one sample whatever the controller does, and a
    divergence report would blame the controller. Measured at the initial
    pose on ``M^-1 diag(F_v)`` (its eigenvalues are real and >= 0).
    """
    fv = np.asarray(plant.viscous, dtype=float)
    if not np.any(fv > 0):
        return
    h = dt / substeps
    M = plant.mass_matrix(plant.configuration(theta))
    with np.errstate(all="ignore"):  # an unusable ratio is refused below, not warned about
        ratio = np.linalg.solve(M, np.diag(fv))
    if not np.all(np.isfinite(ratio)):
        raise InputError(
            f"the plant's viscous friction (max F_v = {fv.max():.3g}) against its mass matrix "
            f"at the start (min M_jj = {np.diag(M).min():.3g}) is not a usable number: "
            "the friction is too large or the inertia too small"
        )
    lam = float(np.max(np.linalg.eigvals(ratio).real))
    if h * lam <= RK4_REAL_LIMIT:
        return
    j = int(np.argmax(fv / np.diag(M)))
    need = math.ceil(dt * lam / RK4_REAL_LIMIT)
    if need > limits.MAX_SUBSTEPS:
        raise InputError(
            f"the plant's viscous friction is too stiff for dt = {dt:g} s: joint "
            f"'{plant.joint_names[j]}' (F_v = {fv[j]:g}, M_jj = {M[j, j]:.3g} at the start) "
            f"has a time constant of {1.0 / lam:.3g} s, and RK4 would need {need} substeps, "
            f"more than {limits.MAX_SUBSTEPS} (limits.MAX_SUBSTEPS): lower the friction or dt"
        )
    raise InputError(
        f"integration step h = {h:g} s is unstable for the plant's viscous friction: "
        f"joint '{plant.joint_names[j]}' (F_v = {fv[j]:g}, M_jj = {M[j, j]:.3g} at the start) "
        f"has a time constant of {1.0 / lam:.3g} s and RK4 needs h < "
        f"{RK4_REAL_LIMIT / lam:.3g} s: use substeps >= {need} (simulation.substeps)"
    )


def _plant_bounds(plant, actuation: Actuation, divergence_factor) -> dict:
    """The plant's arrays of the loop: friction, effort limits, divergence bounds."""
    limit, sat_on = actuation.limits(plant)
    lo, hi = plant.position_limits
    # A URDF without <limit lower/upper> gives lo == hi (Pinocchio reads 0, 0): no limit.
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    lo_f, hi_f = np.where(finite, lo, 0.0), np.where(finite, hi, 1.0)
    vlim = plant.velocity_limits
    vbound = np.where(np.isfinite(vlim) & (vlim > 0), divergence_factor * vlim, _FALLBACK_SPEED)
    fc = plant.coulomb.copy()
    return dict(
        fv=plant.viscous.copy(), fc=fc, cscale=plant.coulomb_velocity_scale,
        has_coulomb=bool(np.any(fc != 0)), limit=limit, sat_on=sat_on,
        center=np.where(finite, 0.5 * (lo_f + hi_f), 0.0),
        # |theta - center| <= 1.5 (hi - lo): beyond the limits by more than the range width.
        inv_halfwidth=np.where(finite, 1.0 / (1.5 * (hi_f - lo_f)), 0.0),
        vbound=vbound, inv_vbound=1.0 / vbound, euclidean=plant.nq == plant.nv,
    )  # fmt: skip


def _metadata(plant, controller, scenario, options, saturation, wall, label=None) -> dict:
    # Deferred: the registry imports every controller, which `import fsmc_pin` does not.
    from ..control.registry import checked_params

    # A params() that fails or is not JSON is the controller's error (PluginError,
    # naming its file and line), never gains silently lost from the result.
    ctrl_params = checked_params(controller, label) if hasattr(controller, "params") else {}
    return {
        "scenario": scenario,
        "joint_names": plant.joint_names,
        "joint_types": plant.joint_types,
        # [rad or m]; None: no limit (continuous joints). For the limit-excursion metric.
        "position_limits": {
            side: [None if not math.isfinite(x) else float(x) for x in bound]
            for side, bound in zip(("lower", "upper"), position_bounds(plant))
        },
        "robot": {
            "spec": plant.name,
            "urdf": str(plant.urdf_path),
            # where its package:// URIs resolved, so that a viewer finds the meshes again
            "package_dirs": list(getattr(plant, "package_dirs", [])),
            "locked_joints": plant.locked_joints,
            # Opt-in URDF repairs (fsmc_pin.model.repairs) and what each one changed.
            "repairs": list(getattr(plant, "repairs", [])),
            "repair_report": list(getattr(plant, "repair_report", [])),
            "coulomb_velocity_scale": plant.coulomb_velocity_scale,
            "perturbation": plant.perturbation,
            "viscous": plant.viscous.tolist(),
            "coulomb": plant.coulomb.tolist(),
        },
        "controller": {
            "name": controller_name(controller),
            "class": type(controller).__name__,
            "model_based": bool(getattr(controller, "model_based", False)),
            "params": ctrl_params,
        },
        "simulate": {"integrator": "rk4", "zero_order_hold": True, **options},
        "saturation": saturation,
        "versions": {
            "fsmc_pin": __version__,
            "pinocchio": pin.__version__,
            "numpy": np.__version__,
        },  # fmt: skip
        "wall_time_s": wall,
    }
