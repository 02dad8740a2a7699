"""What both tuning studies share: the runs, the criterion, the evaluated points.

One run (:func:`run_one`) is one controller on one bundled arm, recorded as a
JSON-ready dict; :func:`evaluate` judges a run against the PD of its arm
(IAE relative to the PD's, the chattering bound) and :func:`choose` picks one
parameter set for all arms. See :mod:`fsmc_pin.studies.tuning` for the
criterion in full.
"""

from __future__ import annotations

import json
import math
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ...errors import InputError, SimulationDiverged
from ...log import PROGRESS
from ...threads import limit_thread_pools
from ..scenarios import load_scenario

__all__ = [
    "ARMS",
    "STUDY_DURATION",
    "QUICK_DURATION",
    "TV_RATIO_MAX",
    "HF_SHARE_MAX",
    "run_one",
    "evaluate",
    "choose",
]

#: The two bundled scenarios of the paper's arms the study runs on.
ARMS = ("paper_two_link", "paper_scara")
#: Simulated time of the grid stages [s]: the initial transient plus more than
#: one period (2 pi s) of the slowest reference component on both arms.
STUDY_DURATION = 10.0
QUICK_DURATION = 2.0
#: Chattering bound: total variation of tau per second at most this times the PD's.
TV_RATIO_MAX = 3.0
#: Chattering bound: share of torque power above 10 Hz at most this (most of
#: the power below 10 Hz; see docs/tuning.md for why not lower).
HF_SHARE_MAX = 0.5
_TIE = 1e-9


def run_one(task: dict) -> dict:
    """Simulate one controller on one bundled arm; returns a JSON-ready record.

    ``task``: ``arm`` (bundled scenario name), ``label`` ("fsmc" or "pd"),
    ``params`` (overrides of the scenario's controller table), ``duration`` [s].
    A :class:`~fsmc_pin.errors.SimulationDiverged` is recorded, not raised.
    """
    sc = load_scenario(task["arm"])
    label = task["label"]
    params = {k: v for k, v in task.get("params", {}).items()}
    sc.controllers[label]["params"].update(params)
    rec = {
        "arm": task["arm"],
        "label": label,
        "stage": task.get("stage"),
        "point": task.get("point"),
        "params": params,
        "duration": task["duration"],
    }
    t0 = time.perf_counter()
    try:
        result = sc.run(label, duration=task["duration"])
    except SimulationDiverged as exc:
        rec.update(diverged=True, reason=str(exc), wall_time_s=time.perf_counter() - t0)
        return rec
    m = result.metrics()
    rec.update(
        diverged=False,
        joint_names=list(result.joint_names),
        iae=m["iae"],
        iae_sum=float(np.sum(m["iae"])),
        chattering_index=m["chattering_index"],
        hf_power_share=m["hf_power_share"],
        max_abs_tau=np.max(np.abs(result.tau), axis=0).tolist(),
        max_abs_tau_cmd=np.max(np.abs(result.tau_cmd), axis=0).tolist(),
        saturated=bool(result.metadata["saturation"]["hit"]),
        wall_time_s=time.perf_counter() - t0,
    )
    return rec


def evaluate(rec: dict, pd: dict) -> dict:
    """The criterion's quantities for one FSMC run against the PD of its arm.

    Returns ``nIAE`` (mean over joints of IAE / IAE_PD), ``tv_ratio`` (max
    over joints of chattering index / PD's), ``hf_max`` (max over joints of
    the high-frequency share) and ``admissible`` (the chattering bound).
    """
    if rec["diverged"]:
        return {"nIAE": math.inf, "tv_ratio": math.inf, "hf_max": 1.0, "admissible": False}
    n_iae = float(np.mean(np.asarray(rec["iae"]) / np.asarray(pd["iae"])))
    tv = float(np.max(np.asarray(rec["chattering_index"]) / np.asarray(pd["chattering_index"])))
    hf = float(np.max(rec["hf_power_share"]))
    ok = tv <= TV_RATIO_MAX and hf <= HF_SHARE_MAX
    return {"nIAE": n_iae, "tv_ratio": tv, "hf_max": hf, "admissible": bool(ok)}


def point_key(params: dict) -> str:
    """A hashable, order-independent key of a parameter point (its sorted JSON)."""
    return json.dumps(params, sort_keys=True)


def choose(points: list[dict]) -> dict | None:
    """The criterion: among points admissible on every arm, min worst-arm nIAE.

    ``points``: one dict per parameter set, with ``per_arm`` = {arm: evaluate(...)}.
    Ties (within 1e-9) go to the smaller worst-arm ``tv_ratio``. None if no
    point is admissible.
    """
    ok = [p for p in points if all(e["admissible"] for e in p["per_arm"].values())]
    if not ok:
        return None

    def score(p):
        return (
            max(e["nIAE"] for e in p["per_arm"].values()),
            max(e["tv_ratio"] for e in p["per_arm"].values()),
        )

    best = min(score(p)[0] for p in ok)
    near = [p for p in ok if score(p)[0] <= best + _TIE]
    return min(near, key=lambda p: score(p)[1])


def evaluated_points(records: list[dict], pds: dict) -> list[dict]:
    """Group FSMC records by parameter set and attach the per-arm evaluation."""
    by = {}
    for rec in records:
        p = by.setdefault(point_key(rec["point"]), {"point": rec["point"], "per_arm": {}})
        p["per_arm"][rec["arm"]] = {**evaluate(rec, pds[rec["arm"]]), "record": rec}
    for p in by.values():
        ev = p["per_arm"].values()
        p["worst_nIAE"] = max(e["nIAE"] for e in ev)
        p["worst_tv_ratio"] = max(e["tv_ratio"] for e in ev)
        p["admissible"] = all(e["admissible"] for e in ev)
    return list(by.values())


def map_tasks(tasks: list[dict], jobs: int, fn=None) -> list[dict]:
    """``fn`` (default :func:`run_one`) of every task, in order; ``jobs`` > 1 in a process pool."""
    fn = run_one if fn is None else fn  # looked up at the call: the module's current run_one
    if jobs <= 1:
        return [fn(t) for t in tasks]
    with ProcessPoolExecutor(max_workers=jobs, initializer=limit_thread_pools) as pool:
        return list(pool.map(fn, tasks, chunksize=1))


def pd_runs(arms, duration, jobs):
    """The PD run of each arm, by arm, at ``duration[arm]`` [s]."""
    tasks = [{"arm": a, "label": "pd", "params": {}, "duration": duration[a]} for a in arms]
    return {r["arm"]: r for r in map_tasks(tasks, jobs)}


def points_json(points):
    """The evaluated points as the study's JSON holds them (records by params only)."""
    # JSON form of the evaluated points without duplicating the records.
    out = []
    for p in points:
        q = {k: v for k, v in p.items() if k != "per_arm"}
        q["per_arm"] = {
            arm: {k: v for k, v in e.items() if k != "record"} | {"params": e["record"]["params"]}
            for arm, e in p["per_arm"].items()
        }
        out.append(q)
    return out


def round3(x: float) -> float:
    """``x`` rounded to 3 significant digits (the parameters the reports quote)."""
    return float(f"{x:.3g}")


def stderr_log(msg: str) -> None:
    """The studies' default log: progress of a long run (:data:`fsmc_pin.log.PROGRESS`, INFO)."""
    PROGRESS.info("%s", msg)


def check_jobs(jobs: int) -> None:
    """Refuse a worker count below 1 (InputError)."""
    if jobs < 1:
        raise InputError(f"jobs={jobs}: must be >= 1")


def pick_point(points: list[dict], quick: bool, what: str = "point") -> dict:
    """:func:`choose`, or in a quick (smoke) run the point of smallest worst-arm TV ratio.

    A full run with no admissible point raises InputError ("no ``what`` meets
    the chattering bound on every arm").
    """
    best = choose(points)
    if best is None:
        if not quick:
            raise InputError(f"tuning: no {what} meets the chattering bound on every arm")
        best = min(points, key=lambda p: p["worst_tv_ratio"])
    return best


def criterion_statement(label: str, what: str) -> dict:
    """The criterion as the study's JSON states it, for controller ``label`` over ``what``."""
    return {
        "nIAE": f"mean over joints of IAE_j({label}) / IAE_j(pd), pd = kp E + kd E', same gains",
        "admissible": (
            f"every joint of every arm: chattering index <= {TV_RATIO_MAX:g} x the pd's "
            f"and high-frequency share (> 10 Hz) <= {HF_SHARE_MAX:g}; not diverged"
        ),
        "choice": f"min over admissible {what} of max over arms of nIAE; ties: min tv_ratio",
    }
