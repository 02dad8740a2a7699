"""Running the reproduction's closed-loop runs: one run, its metrics, all of them on a pool.

:func:`execute_run` builds the scenario a :class:`RunSpec` describes, runs
it, saves it as ``.npz`` and returns its metrics (:func:`run_metrics`);
:func:`run_all` does that for every spec, in this process or on the
process pool of :func:`make_pool`. The records are keyed by their spec;
:func:`lookup` finds one.
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import inspect
import math
import multiprocessing
import os
import time
from pathlib import Path

import numpy as np

from ...errors import InputError, SimulationDiverged
from ...files import safe_name
from ...log import ElapsedLog
from ...sim import metrics
from ...sim.recording import thinned
from ...sim.simulate import simulate
from ...threads import limit_thread_pools
from ..runner import compile_scenario_kernels, die_with
from ..scenarios import load_scenario
from .experiment import CLAIM_THRESHOLDS, ROBOTS, STORE_DT, URDF_PAYLOAD, RunSpec

__all__ = [
    "settling_time",
    "run_metrics",
    "scenario_for",
    "execute_run",
    "spec_dict",
    "make_pool",
    "Progress",
    "run_all",
    "lookup",
    "metrics_of",
]


def settling_time(t, e, band: float) -> np.ndarray:
    """Per joint, the time after which ``|e| < band`` holds until the end [s].

    0 if it holds from the start, ``inf`` if it does not hold at the last sample.
    """
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(e, dtype=float)).reshape(t.size, -1)
    out = np.empty(a.shape[1])
    for j in range(a.shape[1]):
        above = np.flatnonzero(a[:, j] >= band)
        if above.size == 0:
            out[j] = t[0]
        elif above[-1] == t.size - 1:
            out[j] = math.inf
        else:
            out[j] = t[above[-1] + 1]
    return out


def run_metrics(result, *, band: float, t_start: float) -> dict:
    """The metrics the tables and claims use, JSON-ready (per joint lists).

    Parameters
    ----------
    result : Result
        One run.
    band : float
        Settling band of :func:`settling_time` [rad or m].
    t_start : float
        End of "the start" [s]: the ``*_late`` metrics are over ``[t_start, T]``,
        ``effort_start`` over ``[0, t_start]``.
    """
    t = result.t
    m = metrics.summary(result)
    early = t <= t_start + 1e-12
    late = t >= t_start - 1e-12
    if early.sum() >= 2 and late.sum() >= 2:
        m["effort_start"] = metrics.effort(t[early], result.tau[early]).tolist()
        m["effort_late"] = metrics.effort(t[late], result.tau[late]).tolist()
    else:  # a run shorter than t_start: no "after the start"
        m["effort_start"] = m["effort"]
        m["effort_late"] = None
    if late.sum() >= 3:
        # Chattering is judged after the start, like the effort: the initial
        # transient (a torque step) has power at every frequency.
        m["hf_power_share_late"] = metrics.high_frequency_share(t[late], result.tau[late]).tolist()
        m["chattering_index_late"] = metrics.chattering_index(t[late], result.tau[late]).tolist()
    else:
        m["hf_power_share_late"] = m["hf_power_share"]
        m["chattering_index_late"] = m["chattering_index"]
    params = (result.metadata.get("controller") or {}).get("params") or {}
    if "ds" in result.signals and params.get("ds_scale") is not None and late.sum() >= 1:
        # How far Table 1's second input (s' / ds_scale) actually moves.
        scale = np.broadcast_to(np.asarray(params["ds_scale"], float), result.q.shape[1:])
        m["ds_input_max_late"] = (np.abs(result.signals["ds"][late]).max(axis=0) / scale).tolist()
    ts = settling_time(t, result.error, band)
    m["settling_time"] = [None if math.isinf(x) else float(x) for x in ts]
    m["band"] = band
    m["t_start"] = t_start
    return m


def scenario_for(spec: RunSpec):
    """The bundled scenario changed as ``spec`` says (a private copy)."""
    sc = copy.deepcopy(load_scenario(ROBOTS[spec.robot][0]))
    if spec.coulomb is not None:
        sc.robot["coulomb"] = float(spec.coulomb)
    if spec.dt is not None:
        sc.simulation = dict(sc.simulation, dt=float(spec.dt))  # the controller is built at it
    if spec.substeps is not None:
        sc.simulation = dict(sc.simulation, substeps=int(spec.substeps))
    if spec.plant == "nominal":
        sc.perturbation = dict(sc.perturbation, mass=0.0, inertia=0.0, friction=0.0)
    if spec.params:
        entry = sc.controllers[spec.label]
        entry["params"] = dict(entry["params"], **dict(spec.params))
    if spec.payload is not None:
        if spec.robot != "two_link":
            raise InputError(f"payload variant: robot '{spec.robot}' has no payload")
        base = sc.nominal_robot
        extra = float(spec.payload) - URDF_PAYLOAD

        # The payload is a point mass at the tip of link 2, in the frame of
        # joint2; the nominal model (and so the plant made from it) carries it.
        def nominal_robot():
            return base().with_point_mass("joint2", extra, [1.0, 0.0, 0.0])

        sc.nominal_robot = nominal_robot
    return sc


def _simulate_accepts(name: str) -> bool:
    """Whether :func:`fsmc_pin.sim.simulate.simulate` takes the keyword ``name``."""
    return name in inspect.signature(simulate).parameters


def execute_run(spec: RunSpec, out_dir, th: dict | None = None) -> dict:
    """Run one spec, save it to ``out_dir/<stem>.npz``, return its metrics.

    A diverged run is recorded (time, joint, message) rather than raised.
    Module-level so that a spawned worker process can import it.

    Parameters
    ----------
    spec : RunSpec
        The run.
    out_dir : path
        Folder of the saved runs.
    th : dict, optional
        Claim thresholds (``band`` [rad or m], ``t_start`` [s]); default
        :data:`CLAIM_THRESHOLDS`.
    """
    th = CLAIM_THRESHOLDS if th is None else th
    t0 = time.perf_counter()
    sc = scenario_for(spec)
    overrides = {}
    if _simulate_accepts("engine"):
        overrides["engine"] = "auto"
    record = {"spec": spec_dict(spec), "stem": spec.stem}
    try:
        result = sc.run(spec.label, duration=spec.duration, **overrides)
    except SimulationDiverged as exc:
        record.update(
            diverged={"time": exc.time, "joint": exc.joint, "message": str(exc)},
            metrics=None,
            file=None,
            wall_s=time.perf_counter() - t0,
        )
        return record
    result.metadata["reproduce"] = spec_dict(spec)
    metrics_ = run_metrics(result, band=th["band"], t_start=th["t_start"])  # on every sample
    stored = result
    if not spec.signals:
        # Only the figures' runs are kept whole: the others are stored at
        # STORE_DT without signals, their metrics those of the whole run.
        result.signals = {}
        stored = thinned(result, max(1, round(STORE_DT / float(sc.simulation["dt"]))))
    path = Path(out_dir) / f"{safe_name(spec.stem, 'run name')}.npz"
    stored.save(path)
    record.update(
        diverged=None,
        metrics=metrics_,
        file=path.name,
        joint_names=result.joint_names,
        joint_types=result.metadata.get("joint_types"),
        saturation=result.metadata.get("saturation"),
        sim_wall_s=result.metadata.get("wall_time_s"),
        wall_s=time.perf_counter() - t0,
    )
    return record


def spec_dict(spec: RunSpec) -> dict:
    """``spec`` as a JSON-ready dict (without ``signals``)."""
    return {
        "robot": spec.robot,
        "label": spec.label,
        "variant": spec.variant,
        "plant": spec.plant,
        "duration": spec.duration,
        "payload": spec.payload,
        "coulomb": spec.coulomb,
        "params": {k: v for k, v in spec.params},
        "dt": spec.dt,
        "substeps": spec.substeps,
    }


def _worker_init(main_pid: int | None = None) -> None:
    """Set up a pool worker: end with the main process ``main_pid``, one thread each.

    Workers report through the parent; numba/BLAS keep to one thread each so
    that two workers do not oversubscribe two cores.
    """
    if main_pid is not None:
        die_with(main_pid)
    limit_thread_pools()


def make_pool(workers: int):
    """A process pool of ``workers`` processes, or None for ``workers == 1`` (in this process).

    Its workers end with this process however it ends, SIGKILL included
    (:func:`fsmc_pin.studies.runner.lifeline.die_with`); end them early with
    :func:`fsmc_pin.studies.runner.lifeline.stop_pool`.
    """
    if workers <= 1:
        return None
    # spawn, not fork: forking a process that has loaded numba/pinocchio threads is unsafe.
    ctx = multiprocessing.get_context("spawn")
    return cf.ProcessPoolExecutor(
        workers, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),)
    )


class Progress(ElapsedLog):
    """The study's progress (:data:`fsmc_pin.log.PROGRESS`): ``say`` a line, ``step`` a run."""

    def __init__(self, total: int):
        super().__init__()
        self.total = total
        self.done = 0

    def step(self, text: str) -> None:
        self.done += 1
        self.say(f"{self.done:3d}/{self.total} {text}")


def compile_loop() -> float:
    """Compile (or load from the disk cache) the closed loop in this process; returns seconds."""
    from ...sim import compiled  # numba: imported only when something is compiled

    return compiled.warm_up()


def compile_study_kernels() -> list[tuple[str, float]]:
    """Compile (or load) the kernel of every controller of the paper scenarios, in this process.

    Returns ``(label, seconds)`` per kernel compiled (a step shared by two
    controllers, ``smc`` and ``smc_bl``, once). Module-level: a worker runs it.
    """
    seen, out = set(), []
    for scen_name, _ in ROBOTS.values():
        sc = load_scenario(scen_name)
        out += compile_scenario_kernels(sc, sc.nominal_robot(), list(sc.controllers), seen)
    return out


#: Seconds between "still compiling" lines while the workers compile.
HEARTBEAT_S = 5.0


def compile_kernels(progress: Progress, pool=None) -> float:
    """Compile (or load from the disk cache) the loop and every kernel of the study.

    Done before any run, with progress lines: on a machine that never
    compiled them (the first run) this is the longest step, and every run
    would otherwise compile the same code again. With a ``pool`` the loop and
    the kernels compile in two workers at once (and are cached on disk for
    every other process); a line every :data:`HEARTBEAT_S` s says it is
    still at it. Returns the seconds taken.
    """
    t0 = time.perf_counter()
    progress.say("compiling the closed loop and the kernels (the first run on a machine only)")

    def kernels_ready(kernels) -> None:
        slow = [f"{label} {sec:.1f} s" for label, sec in kernels if sec > 0.2]
        progress.say(
            f"{len(kernels)} kernels ready" + (f" (compiled: {', '.join(slow)})" if slow else "")
        )

    if pool is None:
        progress.say(f"closed loop ready ({compile_loop():.1f} s)")
        kernels_ready(compile_study_kernels())
    else:
        loop = pool.submit(compile_loop)
        kern = pool.submit(compile_study_kernels)
        pending = {loop, kern}
        while pending:
            finished, pending = cf.wait(
                pending, timeout=HEARTBEAT_S, return_when=cf.FIRST_COMPLETED
            )
            if loop in finished:
                progress.say(f"closed loop ready ({loop.result():.1f} s)")
            if kern in finished:
                kernels_ready(kern.result())
            if not finished:
                progress.say(f"still compiling ({time.perf_counter() - t0:.0f} s)")
        compile_loop()  # this process runs the pilot runs: load it from the cache
    seconds = time.perf_counter() - t0
    progress.say(f"compiled in {seconds:.1f} s")
    return seconds


def run_all(specs, runs_dir, pool, progress: Progress, th: dict) -> dict:
    """Every spec run (:func:`execute_run`), on ``pool`` if given: spec -> record."""
    records = {}
    if pool is None:
        for spec in specs:
            rec = execute_run(spec, runs_dir, th)
            records[spec] = rec
            progress.step(_describe(spec, rec))
        return records
    futures = {pool.submit(execute_run, s, str(runs_dir), th): s for s in specs}
    for fut in cf.as_completed(futures):
        spec = futures[fut]
        rec = fut.result()
        records[spec] = rec
        progress.step(_describe(spec, rec))
    return records


def _describe(spec: RunSpec, rec: dict) -> str:
    what = f"{spec.robot} {spec.variant} {spec.plant} {spec.label}"
    if rec["diverged"]:
        return f"{what}: DIVERGED at t = {rec['diverged']['time']} s"
    iae = ", ".join(f"{x:.3g}" for x in rec["metrics"]["iae"])
    return f"{what}: IAE {iae} ({rec['wall_s']:.1f} s)"


def lookup(records, robot, label, variant="baseline", plant="perturbed"):
    """The record of that run, or None if it was not run."""
    for spec, rec in records.items():
        if (spec.robot, spec.label, spec.variant, spec.plant) == (robot, label, variant, plant):
            return rec
    return None


def metrics_of(records, *key):
    """The metrics of the run :func:`lookup` finds (None: not run, or diverged)."""
    rec = lookup(records, *key)
    return None if rec is None else rec["metrics"]
