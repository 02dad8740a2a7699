"""The time constants of the blind gain rule: a boundary layer's rate and an s' filter's cut-off.

The gain rule (docs/tuning.md, "The blind gain rule") gives every family its
error dynamics and surface slopes from one omega. Two time constants came
from elsewhere: the boundary layer of ``smc_bl`` and ``ismc`` from the
sample time (``phi = 0.7 k dt / m``, a layer acting at ``1 / (0.7 dt)``,
about 1400 1/s at 1 kHz, whatever the bandwidth) and the FSMC family's
low-pass on ``s'`` (50 Hz, the FSMC study's choice on the paper's arms at
their own gains). Both are now tied to omega:

* **the layer** is not chosen here: ``phi = max(0.2 k / kd, 0.7 k dt /
  m)`` with the torque gains' ``kd = 2 inertia_max omega``
  (:func:`~fsmc_pin.control.gain_rule.boundary_layer`). ``0.2 k / kd`` is
  the FSMC's own layer: with ``s' = 0`` its Table 1 is exactly ``sat(s /
  s_scale)``, ``s_scale = 0.2 k / kd``, so inside its layer every sliding
  family has the same gain on ``s``, ``k / phi = 5 kd``, and the layer acts
  at 10 omega on the heaviest inertia.
  The study runs the ratio ``n`` of the layer's rate to omega over
  :data:`RATIOS` for the record: what a layer at ``n omega`` costs in
  tracking against the sample-time floor alone.
* **the filter**: a cut-off of ``n`` times the bandwidth
  (:func:`~fsmc_pin.control.gain_rule.derivative_cutoff_hz`), ``n`` chosen
  by a criterion fixed before the study ran, that asks each controller only
  about itself and never looks at which controller wins:

  * *reference*: the same controller, arm and bandwidth with no filter on
    ``s'``, under the ``ideal`` condition (exact q, q', as the bundled
    scenarios run);
  * *passes*: not diverged and, on every joint, ``IAE_j(n) <= (1 +``
    :data:`IAE_TOLERANCE` ``) IAE_j(reference)``: the filter costs at most
    10 % of the tracking of the loop without it;
  * *choice*: the smallest ``n`` of :data:`RATIOS` at which, and at every
    larger ``n`` of the grid, every case passes: every arm of :data:`ARMS`,
    every bandwidth of :data:`BANDWIDTHS_HZ`, every controller of the
    family (:data:`FAMILIES`). A case whose reference diverges says nothing
    of the filter and is left out (and listed).

  The slowest filter that keeps the loop's own tracking is the one that
  removes most of what a real sensor adds; how much that helps under
  ``lab`` and ``field`` is for ``fsmc-pin compare`` to measure.

The same criterion run on the layer passes at no ``n`` below the floor: a
layer's width sets the error inside it (``E`` of order ``phi Delta / k``),
so the floor's tracking is that of a layer gain far above the bandwidth,
which is what a matched comparison removes. Rerun: ``fsmc-pin tune --stage
time_constants --out results/time_constants``.
"""

from __future__ import annotations

import functools
import math
import time
from pathlib import Path

import numpy as np

from ...analysis.gains import gain_scales, suggest_gains
from ...control.gain_rule import (
    DS_CUTOFF_PER_BANDWIDTH,
    LAYER_RATE_PER_OMEGA,
    boundary_layer,
    derivative_cutoff_hz,
)
from ...control.registry import make_controller
from ...errors import InputError, SimulationDiverged
from ...files import write_atomic, write_json
from ...sim.simulate import simulate
from ..markdown import md_table
from ..scenarios import load_scenario
from .common import check_jobs, map_tasks, stderr_log

__all__ = [
    "ARMS",
    "BANDWIDTHS_HZ",
    "FAMILIES",
    "RATIOS",
    "IAE_TOLERANCE",
    "scenario_scales",
    "run_case",
    "choose_ratio",
    "run_time_constant_study",
    "time_constant_report",
]

#: Every bundled arm.
ARMS = ("paper_two_link", "paper_scara", "ur5", "panda", "z1")
#: The benchmark's bandwidth ladder [Hz].
BANDWIDTHS_HZ = (1.0, 2.0, 4.0, 8.0)
#: Family -> (the constructor parameter it sets, the controllers that carry it,
#: whether the study chooses its ratio: the layer's is the FSMC's, run for the record).
FAMILIES = {
    "layer": ("phi", ("smc_bl", "ismc"), False),
    "filter": ("ds_cutoff_hz", ("fsmc", "fuzzy_smc", "fsmc_i"), True),
}
#: The ratios n tried [1]: about sqrt(2) steps over a factor of 50.
RATIOS = (1.0, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 50.0)
#: A time constant may cost at most this fraction of any joint's IAE.
IAE_TOLERANCE = 0.10
QUICK = {"arms": ("paper_two_link",), "bandwidths": (2.0,), "ratios": (2.0, 10.0), "duration": 2.0}


def scenario_scales(sc, bandwidth: float):
    """The rule's :class:`~fsmc_pin.control.gain_rule.GainScales` of a scenario at ``bandwidth``.

    ``bandwidth`` [Hz]. Measured on the scenario's nominal model at its sample
    time; the switching gains cover the scenario's own disturbance (as ``fsmc-pin
    init`` and ``fsmc-pin compare --gains auto`` do).
    """
    nominal = sc.nominal_robot()
    dist = sc.make_disturbance()
    bound = None if dist is None else dist.bound(nominal.nv)
    dt = float(sc.simulation["dt"])
    return gain_scales(nominal, bandwidth=bandwidth, dt=dt, disturbance_bound=bound)


@functools.lru_cache(maxsize=8)
def _setup(arm: str, bandwidth: float):
    """The scenario and its scales at ``bandwidth``, once per worker process."""
    sc = load_scenario(arm)
    return sc, scenario_scales(sc, bandwidth)


def _time_constant(family: str, gains: dict, scales, ratio):
    """The family's parameter at ``ratio`` (None: the reference, fastest)."""
    if family == "layer":
        return boundary_layer(gains["k"], scales, rate_per_omega=ratio).tolist()
    return None if ratio is None else derivative_cutoff_hz(scales, ratio)


def run_case(task: dict) -> dict:
    """One run: ``arm``, ``bandwidth_hz``, ``controller``, ``family``, ``ratio`` (None: reference).

    The rule's gains at the bandwidth with the family's parameter set by
    ``ratio``, on the scenario's plant, reference, disturbance and devices,
    for ``duration`` [s] (default the scenario's). Returns a JSON-ready
    record; a divergence is recorded, not raised.
    """
    sc, scales = _setup(task["arm"], float(task["bandwidth_hz"]))
    name, family = task["controller"], task["family"]
    nominal = sc.nominal_robot()
    gains = suggest_gains(nominal, name, scales=scales)
    param = FAMILIES[family][0]
    gains[param] = _time_constant(family, gains, scales, task["ratio"])
    dt = float(sc.simulation["dt"])
    controller = make_controller(name, sc.nominal_robot(), dt=dt, **gains)
    plant = sc.plant(nominal)
    duration = task.get("duration") or sc.duration
    rec = {k: task[k] for k in ("arm", "bandwidth_hz", "controller", "family", "ratio")}
    rec[param] = gains[param]
    try:
        res = simulate(
            plant,
            controller,
            sc.make_reference(nominal, duration=duration),
            duration,
            **sc.simulate_options(plant.nv),
        )
    except SimulationDiverged as exc:
        return {**rec, "diverged": True, "reason": str(exc)}
    m = res.metrics()
    return {
        **rec,
        "diverged": False,
        "iae": [float(x) for x in m["iae"]],
        "hf_power_share": [float(x) for x in m["hf_power_share"]],
    }


def _worst_ratio(rec: dict, ref: dict) -> float:
    """max over joints of IAE_j(rec) / IAE_j(ref); inf for a diverged run."""
    if rec["diverged"]:
        return math.inf
    iae, base = np.asarray(rec["iae"]), np.asarray(ref["iae"])
    return float(np.max(iae / np.maximum(base, 1e-300)))


def choose_ratio(records: list[dict], family: str, ratios=RATIOS) -> dict:
    """The criterion (module docstring) for one family over the study's records.

    Returns ``{"chosen": n or None, "cells": {(ratio, bandwidth): worst IAE
    ratio over arms and controllers}, "per_arm": {arm: {bandwidth: smallest
    passing n}}, "excluded": [cases whose reference diverged]}``.
    """
    mine = [r for r in records if r["family"] == family]
    refs = {(r["arm"], r["bandwidth_hz"], r["controller"]): r for r in mine if r["ratio"] is None}
    excluded = sorted(k for k, r in refs.items() if r["diverged"])
    worst: dict = {}
    for r in mine:
        key = (r["arm"], r["bandwidth_hz"], r["controller"])
        if r["ratio"] is None or key in excluded:
            continue
        worst[(*key, r["ratio"])] = _worst_ratio(r, refs[key])
    limit = 1.0 + IAE_TOLERANCE

    def passes_from(n, cases) -> bool:  # n and every larger ratio pass on these cases
        return all(worst[(*c, m)] <= limit for c in cases for m in ratios if m >= n)

    cases = sorted({k[:3] for k in worst})
    chosen = next((n for n in sorted(ratios) if passes_from(n, cases)), None)
    bws = sorted({c[1] for c in cases})
    cells = {
        (n, b): max((worst[(*c, n)] for c in cases if c[1] == b), default=math.nan)
        for n in ratios
        for b in bws
    }
    per_arm = {}
    for arm in dict.fromkeys(c[0] for c in cases):
        per_arm[arm] = {}
        for b in bws:
            sub = [c for c in cases if c[0] == arm and c[1] == b]
            per_arm[arm][b] = next((n for n in sorted(ratios) if passes_from(n, sub)), None)
    return {"chosen": chosen, "cells": cells, "per_arm": per_arm, "excluded": excluded}


def _tasks(arms, bandwidths, ratios, duration) -> list[dict]:
    return [
        {
            "arm": arm,
            "bandwidth_hz": bw,
            "controller": name,
            "family": family,
            "ratio": n,
            "duration": duration,
        }
        for arm in arms
        for bw in bandwidths
        for family, (_, names, _) in FAMILIES.items()
        for name in names
        for n in (None, *ratios)
    ]


def run_time_constant_study(out=None, *, quick: bool = False, jobs: int = 1, log=None) -> dict:
    """Choose the layer's and the filter's ratio; return (and with ``out``, write) the study.

    Writes ``time_constants.json`` (every run, the criterion, the choices)
    and ``time_constants.md`` (the tables), each atomically. ``quick``: one
    arm, one bandwidth, two ratios, 2 s (a smoke run; no choice is
    refused). A full run where some family has no passing ratio raises
    :class:`~fsmc_pin.errors.InputError`.
    """
    log = log or stderr_log
    check_jobs(jobs)
    plan = QUICK if quick else {"arms": ARMS, "bandwidths": BANDWIDTHS_HZ, "ratios": RATIOS}
    t0 = time.perf_counter()
    tasks = _tasks(plan["arms"], plan["bandwidths"], plan["ratios"], plan.get("duration"))
    records = map_tasks(tasks, jobs, fn=run_case)
    log(f"stage time_constants: {len(records)} runs in {time.perf_counter() - t0:.0f} s")
    choices = {f: choose_ratio(records, f, plan["ratios"]) for f in FAMILIES}
    study = {
        "format": "fsmc_pin.tuning.time_constants/1",
        "quick": quick,
        "arms": list(plan["arms"]),
        "bandwidths_hz": list(plan["bandwidths"]),
        "ratios": list(plan["ratios"]),
        "iae_tolerance": IAE_TOLERANCE,
        "criterion": (
            f"passes: not diverged and IAE_j(n) <= {1 + IAE_TOLERANCE:g} IAE_j(reference) on "
            "every joint, the reference the same controller with the time constant at its "
            "fastest (layer: the sample-time floor alone; filter: none), ideal sensing; "
            "chosen: the smallest n at which and above which every arm, bandwidth and "
            "controller of the family passes"
        ),
        "families": {
            f: {"param": p, "controllers": list(c), "chooses": chooses}
            for f, (p, c, chooses) in FAMILIES.items()
        },
        "chosen": {f: c["chosen"] for f, c in choices.items()},
        "in_use": {"layer": LAYER_RATE_PER_OMEGA, "filter": DS_CUTOFF_PER_BANDWIDTH},
        "choices": {f: _choice_json(c) for f, c in choices.items()},
        "records": records,
        "wall_time_s": time.perf_counter() - t0,
    }
    if out is not None:  # written whatever the outcome: the records say why
        write_json(Path(out) / "time_constants.json", study)
        write_atomic(Path(out) / "time_constants.md", time_constant_report(study))
    for family, c in choices.items():
        if FAMILIES[family][2] and c["chosen"] is None and not quick:
            where = "" if out is None else f" (every run: {Path(out) / 'time_constants.json'})"
            raise InputError(
                f"tuning: no {family} ratio keeps every case's IAE within the bound{where}"
            )
    return study


def _choice_json(c: dict) -> dict:
    """:func:`choose_ratio`'s answer with string keys (JSON)."""
    return {
        "chosen": c["chosen"],
        "cells": [{"ratio": n, "bandwidth_hz": b, "worst": v} for (n, b), v in c["cells"].items()],
        "per_arm": {a: {f"{b:g}": n for b, n in v.items()} for a, v in c["per_arm"].items()},
        "excluded": [list(k) for k in c["excluded"]],
    }


def _fmt(x) -> str:
    return "diverged" if not math.isfinite(x) else f"{x:.3f}"


def time_constant_report(study: dict) -> str:
    """The study's tables (docs/tuning.md, "The time constants of the rule")."""
    lines = [f"Criterion: {study['criterion']}.", ""]
    for family, c in study["choices"].items():
        param, names = study["families"][family]["param"], study["families"][family]["controllers"]
        bws = study["bandwidths_hz"]
        lines += [
            f"**{family}** (`{param}` of {', '.join(names)}): the worst, over arms and "
            "controllers, of max over joints of IAE_j(n) / IAE_j(reference):",
            "",
        ]
        cell = {(x["ratio"], x["bandwidth_hz"]): x["worst"] for x in c["cells"]}
        rows = [[f"{n:g}"] + [_fmt(cell[(n, b)]) for b in bws] for n in study["ratios"]]
        lines += [md_table(["n"] + [f"{b:g} Hz" for b in bws], rows), ""]
        per_arm = [[a] + [_ratio(v.get(f"{b:g}")) for b in bws] for a, v in c["per_arm"].items()]
        lines += [
            "Smallest passing n per arm (every controller of the family):",
            "",
            md_table(["arm"] + [f"{b:g} Hz" for b in bws], per_arm),
            "",
        ]
        if c["excluded"]:
            cases = "; ".join(f"{a} at {b:g} Hz, {n}" for a, b, n in c["excluded"])
            lines += [f"Left out (the reference diverged): {cases}.", ""]
        if study["families"][family]["chooses"]:
            lines.append(
                f"**Chosen: n = {_ratio(c['chosen'])}** (in use: {study['in_use'][family]:g})."
            )
        else:
            lines.append(
                f"Not chosen here: the rule's n = {study['in_use'][family]:g} is the FSMC's "
                f"layer (phi = 0.2 k / kd); by the criterion above n = {_ratio(c['chosen'])}."
            )
        lines.append("")
    return "\n".join(lines)


def _ratio(n) -> str:
    return "none" if n is None else f"{n:g}"
