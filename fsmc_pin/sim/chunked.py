"""One simulation run chunk by chunk by an engine, and its divergence errors.

:func:`~fsmc_pin.sim.simulate.simulate` checks the options and builds a
:class:`ChunkedRun`; the run walks its chunks (:mod:`~fsmc_pin.sim.recording`),
precomputes each chunk's grids (reference, disturbance and wrench at the RK4
stage times, noise), hands them to the engine with the carried state
(plant, sensing and actuation), records, accumulates the metrics and turns a
divergence into :class:`~fsmc_pin.errors.SimulationDiverged`. A payload
change (:class:`~fsmc_pin.sim.events.PayloadChange`) splits the chunk it
falls in: the samples from it on run on the changed plant.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, SimulationDiverged
from . import recording as _recording
from .engines import Engine, EngineRun
from .initial import position_bounds
from .metrics import SummaryAccumulator
from .python_loop import LoopInputs
from .recording import Chunk, NoiseStream, Recording, SaturationCount, chunks

__all__ = ["ChunkedRun", "check_torque", "diverged_error", "controller_name"]


def controller_name(controller) -> str:
    return getattr(controller, "name", type(controller).__name__)


class ChunkedRun:
    """One simulation, run chunk by chunk (:mod:`~fsmc_pin.sim.recording`) by an engine."""

    def __init__(self, plant, controller, ref, dist, devices, dt, substeps, n_steps, bounds):
        self.plant, self.controller, self.ref, self.dist = plant, controller, ref, dist
        self.devices, self.bounds = devices, bounds
        self.dt, self.substeps, self.n_steps = dt, substeps, n_steps
        self.label = None  # the controller's label (None: its plugin's, else its name)
        self.payloads: list = []  # (sample index, the plant from there on), in time order
        self.wrenches: list = []  # ExternalWrench at one frame
        self.wrench = None  # where they act (events.wrench_frame)

    def set_events(self, payloads, wrenches, wrench) -> None:
        """The run's payload changes (each from the first sample at or after its time).

        Each changed plant is built now, before any sample runs, so that an
        unknown frame or a drop that empties a body is refused at once.
        """
        self.payloads = []
        plant = self.plant
        for e in payloads:
            k = math.ceil(e.time / self.dt - 1e-9)
            if k >= self.n_steps:
                raise InputError(
                    f"payload event at t={e.time:g} s: after the run's last integrated sample "
                    f"(t={(self.n_steps - 1) * self.dt:g} s)"
                )
            plant = e.apply(plant)
            self.payloads.append((k, plant))
        self.wrenches, self.wrench = list(wrenches), wrench

    def _chunks(self, record_every):
        """The run's chunks, split at the payload changes' samples."""
        cuts = sorted({k for k, _ in self.payloads if k > 0})
        out = []
        for c in chunks(self.n_steps, record_every, _chunk_size(self.substeps)):
            k0, end = c.k0, c.k0 + c.m
            for k in (k for k in cuts if c.k0 < k < end):
                out.append(Chunk(k0, k - k0, False))
                k0 = k
            out.append(Chunk(k0, end - k0, c.final))
        return out

    def _changed_plant(self, plant, engine, plan, k0):
        """(plant, plan) from sample k0 on: with the payload changes due there."""
        for k, changed in self.payloads:
            if k == k0:
                plant = changed
                plan = None if engine.prepare is None else engine.prepare(plant, self.controller)
        return plant, plan

    def execute(self, engine: Engine, plan, record_every, theta, v):
        """(Recording, SaturationCount, SummaryAccumulator or None) of the whole run."""
        plant, controller, n_steps = self.plant, self.controller, self.n_steps
        controller.reset()
        rec = Recording(n_steps, record_every, plant.nv)
        sat = SaturationCount(plant.nv, self.bounds["sat_on"], self.bounds["limit"])
        limits = position_bounds(plant)
        acc = SummaryAccumulator(n_steps + 1, plant.nv, limits=limits) if record_every > 1 else None
        noise = None
        dev = self.devices
        if dev.levels is not None:
            noise = NoiseStream(dev.levels, dev.sensing.noise_seed, n_steps + 1, plant.nv)
        theta, v = theta.copy(), v.copy()
        q = plant.configuration(theta)
        state = self.devices.new_state()  # carried across the chunks
        for chunk in self._chunks(record_every):
            plant, plan = self._changed_plant(plant, engine, plan, chunk.k0)
            li = self._inputs(chunk, noise, state)
            Q, V, TAU, TAU_CMD, QM, VM, TAU_APP = rec.buffers(chunk, plant.nv)
            out = engine.run(
                EngineRun(plant, controller, li, q, theta, v, Q, V, TAU, TAU_CMD, chunk.k0,
                          self.label, plan, QM, VM, TAU_APP)
            )  # fmt: skip
            if not engine.devices:  # ideal devices (checked): what the controller saw
                QM[:] = Q if li.NQ is None else Q + li.NQ
                VM[:] = V if li.NV is None else V + li.NV
                TAU_APP[:] = TAU
            q, theta, v, sigs = out.q, out.theta, out.v, out.signals
            if out.diverged is not None:
                raise self._diverged(chunk.k0 + out.diverged + 1, theta, v, li)
            check_torque(li.T, TAU_CMD, plant, controller)
            sat.add(li.T, TAU_CMD)
            series = {"q": Q, "v": V, "qd": li.QD, "vd": li.VD, "ad": li.AD, "tau": TAU,
                      "tau_cmd": TAU_CMD, "q_measured": QM, "v_measured": VM,
                      "tau_applied": TAU_APP}  # fmt: skip
            rec.store(chunk, li.T, series, sigs)
            if acc is not None:
                acc.add(li.T, li.QD - Q, TAU_APP, Q)
        return rec, sat, acc

    def _inputs(self, chunk, noise, state) -> LoopInputs:
        """The chunk's grids: reference, disturbance at the RK4 stage times, noise."""
        nv, dt, h = self.plant.nv, self.dt, self.dt / self.substeps
        T = (chunk.k0 + np.arange(chunk.count)) * dt
        QD, VD, AD = (np.ascontiguousarray(x) for x in self.ref.sample(T))
        D = W = None
        first = 2 * chunk.k0 * self.substeps
        t_half = (first + np.arange(2 * chunk.m * self.substeps + 1)) * (h / 2)
        if self.dist is not None:
            D = np.ascontiguousarray(self.dist.sample(t_half, nv))
            if D.shape != (t_half.size, nv):
                raise InputError(f"disturbance: expected {nv} values per time, got {D.shape[1:]}")
        if self.wrenches:
            W = np.ascontiguousarray(sum(w.sample(t_half) for w in self.wrenches))
        NQ, NV = (None, None) if noise is None else noise.draw(chunk.count)
        return LoopInputs(
            n_steps=chunk.m, final=chunk.final, substeps=self.substeps, h=h, T=T, QD=QD, VD=VD,
            AD=AD, D=D, NQ=NQ, NV=NV, **self.bounds, dt=dt, devices=self.devices, ST=state,
            first=chunk.k0 == 0, W=W, wrench=self.wrench,
        )  # fmt: skip

    def _diverged(self, k_next, theta, v, li):
        t = k_next * self.dt
        return diverged_error(t, theta, v, li, self.plant, self.controller, self.label)


#: Substeps up to which a chunk has the full :data:`~.recording.CHUNK_SAMPLES` samples.
_FULL_CHUNK_SUBSTEPS = 8


def _chunk_size(substeps: int) -> int:
    """Controller samples per chunk: fewer with many substeps, so the grids stay small.

    The disturbance is sampled at ``2 substeps`` stage times per sample; past
    :data:`_FULL_CHUNK_SUBSTEPS` the chunk shrinks so that its grid never holds
    more stage times than at that count (the chunking does not change a number).
    """
    full = _recording.CHUNK_SAMPLES
    if substeps <= _FULL_CHUNK_SUBSTEPS:
        return full
    return max(1, full * _FULL_CHUNK_SUBSTEPS // substeps)


def check_torque(T, TAU_CMD, plant, controller):
    bad = ~np.isfinite(TAU_CMD)
    if bad.any():
        k, jj = np.argwhere(bad)[0]
        raise SimulationDiverged(
            f"simulation diverged at t={T[k]:.6g} s: controller "
            f"'{controller_name(controller)}' commands {TAU_CMD[k, jj]} for joint "
            f"'{plant.joint_names[jj]}'",
            time=T[k],
            joint=plant.joint_names[jj],
        )


def diverged_error(t, theta, v, li: LoopInputs, plant, controller, label=None):
    """Build the SimulationDiverged error for the first offending joint."""
    center, inv_halfwidth, vbound = li.center, li.inv_halfwidth, li.vbound
    names, kinds = plant.joint_names, plant.joint_types
    who = f"controller '{label or controller_name(controller)}': "
    for j, name in enumerate(names):
        unit = "m" if kinds[j] == "prismatic" else "rad"
        if not math.isfinite(theta[j]) or not math.isfinite(v[j]):
            return SimulationDiverged(
                f"simulation diverged at t={t:.6g} s: {who}joint '{name}' has position "
                f"{theta[j]} {unit} and velocity {v[j]} {unit}/s (not finite)",
                time=t,
                joint=name,
            )
        if abs(v[j]) > vbound[j]:
            return SimulationDiverged(
                f"simulation diverged at t={t:.6g} s: {who}joint '{name}' velocity "
                f"{v[j]:.4g} {unit}/s is beyond the bound {vbound[j]:.4g} {unit}/s",
                time=t,
                joint=name,
            )
        if abs(theta[j] - center[j]) * inv_halfwidth[j] > 1.0:
            return SimulationDiverged(
                f"simulation diverged at t={t:.6g} s: {who}joint '{name}' position "
                f"{theta[j]:.4g} {unit} is far beyond its limits",
                time=t,
                joint=name,
            )
    return SimulationDiverged(  # pragma: no cover - the caller saw an offence
        f"simulation diverged at t={t:.6g} s", time=t, joint=names[0]
    )
