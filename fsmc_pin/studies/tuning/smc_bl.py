"""The smc_bl study: the boundary-layer width ``phi`` of the smc_bl baseline.

``phi`` is swept relative to what the sampled loop can hold, ``phi = rho K dt
/ m_min`` (:func:`~fsmc_pin.studies.tuning.rule.phi_rule`), and one ``rho`` is
chosen for both arms by the FSMC study's kind of criterion (IAE relative to
the PD, the same chattering bound); the FSMC is never run.
"""

from __future__ import annotations

import time
from pathlib import Path

from ...errors import InputError
from ...files import write_atomic, write_json
from ..scenarios import bundled_scenarios, load_scenario
from .common import (
    ARMS,
    QUICK_DURATION,
    STUDY_DURATION,
    check_jobs,
    choose,
    criterion_statement,
    evaluated_points,
    map_tasks,
    pd_runs,
    pick_point,
    points_json,
    stderr_log,
)
from .report import smc_bl_report
from .rule import mass_scale, phi_rule

__all__ = [
    "SMC_BL_RHOS",
    "QUICK_SMC_BL_RHOS",
    "SMC_BL_RHO",
    "SMC_BL_PREVIOUS_PHI",
    "run_smc_bl_study",
]

#: smc_bl stage: boundary-layer width ``phi = rho K dt / m_min`` (:func:`phi_rule`);
#: sqrt(2) steps where the sampled loop's limits lie (rho = 1/2 and 1), then octaves.
SMC_BL_RHOS = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 4.0, 8.0, 16.0)
QUICK_SMC_BL_RHOS = (1.0, 4.0)
#: rho chosen by the smc_bl stage (docs/tuning.md), with which the bundled
#: scenarios' ``phi`` were written; rerun the stage to check it.
SMC_BL_RHO = 0.7
#: The width the scenarios carried before the study [rad/s], rerun for the record.
SMC_BL_PREVIOUS_PHI = 0.05


def _smc_bl_setup(arm: str) -> dict:
    """The switching gain, sample time and mass scale of a scenario's smc_bl."""
    sc = load_scenario(arm)
    if "smc_bl" not in sc.controllers:
        raise InputError(f"tuning: scenario {arm} has no [controllers.smc_bl]")
    k = sc.controllers["smc_bl"]["params"]["k"]
    return {"k": k, "dt": float(sc.simulation["dt"]), "m_min": mass_scale(sc)}


def _phi_of(st: dict, rho: float):
    """:func:`phi_rule` for the setup ``st`` of one arm (:func:`_smc_bl_setup`) [rad/s or m/s]."""
    return phi_rule(rho, st["k"], st["dt"], st["m_min"])


def _tasks(points, duration, stage, arms, setup: dict) -> list[dict]:
    """smc_bl runs of ``points`` (``rho``, or a fixed ``phi``) on every arm.

    ``duration`` [s] is one for all arms or a dict by arm.
    """
    return [
        {
            "arm": arm,
            "label": "smc_bl",
            "point": p,
            "params": {"phi": p["phi"] if "phi" in p else _phi_of(setup[arm], p["rho"])},
            "duration": duration[arm] if isinstance(duration, dict) else duration,
            "stage": stage,
        }
        for p in points
        for arm in arms
    ]


def _per_arm_best(pts: list[dict], arms) -> dict:
    """The rho :func:`choose` would pick on each arm alone (None: nothing admissible)."""
    per_arm_best = {}
    for arm in arms:
        single = [{"point": p["point"], "per_arm": {arm: p["per_arm"][arm]}} for p in pts]
        b = choose(single)
        per_arm_best[arm] = None if b is None else b["point"]["rho"]
    return per_arm_best


def _rule(rho: float) -> dict:
    """K, dt, m_min and phi by the rule with ``rho`` for every bundled scenario with an smc_bl."""
    rule = {}
    for name in bundled_scenarios():
        sc = load_scenario(name)
        if "smc_bl" in sc.controllers:
            st = _smc_bl_setup(name)
            rule[name] = {**st, "phi": phi_rule(rho, st["k"], st["dt"], st["m_min"])}
    return rule


def run_smc_bl_study(out=None, *, quick: bool = False, jobs: int = 1, arms=ARMS, log=None):
    """Choose smc_bl's ``phi`` on the paper's arms; return (and with ``out``, write) the study.

    The grid is ``rho`` in :data:`SMC_BL_RHOS`, ``phi = phi_rule(rho, K, dt,
    mass_scale(arm))`` per arm, at :data:`STUDY_DURATION`; each point is
    judged by :func:`evaluate` against the PD with the same kp, kd (IAE
    relative to the PD's, the same chattering bound as the FSMC study) and
    :func:`choose` picks one ``rho`` for both arms (smallest worst-arm nIAE
    among the points admissible on both). The best ``rho`` of each arm alone
    is reported too, and so is the previous width
    :data:`SMC_BL_PREVIOUS_PHI`. The choice is rerun at the full duration.
    The FSMC and the conventional SMC are never run.

    Returns
    -------
    dict
        ``setup`` (per arm K, dt, m_min), ``pd``, ``points`` (evaluated grid),
        ``previous`` (the old phi, evaluated), ``chosen`` (rho), ``chosen_phi``
        (SI per arm), ``per_arm_best`` (rho per arm), ``final`` (full
        duration), ``rule`` (phi for every bundled scenario with an smc_bl,
        by the chosen rho), ``records``.
    """
    log = log or stderr_log
    check_jobs(jobs)
    rhos = QUICK_SMC_BL_RHOS if quick else SMC_BL_RHOS
    dur = QUICK_DURATION if quick else STUDY_DURATION
    full = {a: load_scenario(a).duration for a in arms}
    setup = {a: _smc_bl_setup(a) for a in arms}
    t_start = time.perf_counter()

    pd = pd_runs(arms, {a: dur for a in arms}, jobs)
    grid = [{"rho": r} for r in rhos]
    prev = [{"phi": SMC_BL_PREVIOUS_PHI}]
    t0 = time.perf_counter()
    tasks = _tasks(grid, dur, "smc_bl", arms, setup)
    recs = map_tasks(tasks + _tasks(prev, dur, "smc_bl_previous", arms, setup), jobs)
    log(f"stage smc_bl: {len(recs)} runs in {time.perf_counter() - t0:.0f} s")
    pts = evaluated_points([r for r in recs if r["stage"] == "smc_bl"], pd)
    pts.sort(key=lambda p: p["point"]["rho"])
    previous = evaluated_points([r for r in recs if r["stage"] == "smc_bl_previous"], pd)
    chosen = pick_point(pts, quick, "phi")["point"]
    per_arm_best = _per_arm_best(pts, arms)

    pd_full = pd_runs(arms, full, jobs)
    rec_full = map_tasks(_tasks([chosen], full, "smc_bl_full", arms, setup), jobs)
    final = evaluated_points(rec_full, pd_full)

    study = {
        "format": "fsmc_pin.tuning.smc_bl/1",
        "quick": quick,
        "arms": list(arms),
        "setup": setup,
        "criterion": criterion_statement("smc_bl", "rho"),
        "normalization": {"phi": "rho * K * dt / m_min [rad/s or m/s]"},
        "rhos": list(rhos),
        "duration": dur,
        "full_duration": full,
        "pd": {"study": pd, "full": pd_full},
        "points": points_json(pts),
        "previous": points_json(previous),
        "chosen": chosen,
        "chosen_phi": {a: _phi_of(setup[a], chosen["rho"]) for a in arms},
        "per_arm_best": per_arm_best,
        "final": points_json(final),
        "rule": _rule(chosen["rho"]),
        "records": recs + rec_full,
        "wall_time_s": time.perf_counter() - t_start,
    }
    if out is not None:
        write_json(Path(out) / "smc_bl.json", study)
        write_atomic(Path(out) / "smc_bl.md", smc_bl_report(study))
    return study
