"""The study that picks the FSMC's open parameters (docs/tuning.md), rerunnable.

The paper leaves open the normalization of ``s`` and ``s'`` before Table 1
(``s_scale`` [rad/s], ``ds_scale`` [rad/s^2], ``s_sup_scale`` for the
supervisor) and how ``s'`` is estimated (``ds_cutoff_hz`` of the low-pass on
the backward difference, ``ds_init``). This module sweeps them for the
adaptive FSMC on both of the paper's arms, as bundled (``paper_two_link``
and ``paper_scara``: perturbed plant, ``d = 5 sin 3t``, the paper's gains),
and picks ONE parameter set by a criterion fixed before the sweep and blind
to every other controller except the FSMC's own PD part:

* **tracking**: the normalized IAE of an arm is the mean over its joints of
  ``IAE_j(FSMC) / IAE_j(PD)``, where PD is ``kp E + kd E'`` with the same
  gains, i.e. the FSMC with its robust term removed. It is dimensionless,
  so revolute and prismatic joints and both arms can be compared; 1 means
  the fuzzy term removes nothing of the PD error, 0 all of it.
* **chattering bound** (admissibility): on every joint of both arms, the
  chattering index (total variation of the applied torque per second) is
  at most :data:`TV_RATIO_MAX` times the PD's on the same joint, and the
  share of torque power above 10 Hz is at most :data:`HF_SHARE_MAX`. A run
  that diverges is not admissible.
* **choice**: among admissible points, the smallest worst-arm normalized
  IAE (``max`` over the two arms); ties (within 1e-9) go to the smaller
  worst-arm chattering ratio.

The conventional SMC is never run here. Stages, each on both arms:

1. full grid :data:`GRID` of ``s_scale x ds_scale x ds_cutoff_hz``
   (``s_sup_scale = s_scale``, ``ds_init = "zero"``) at :data:`STUDY_DURATION`;
2. around the stage-1 choice, one factor at a time: ``ds_init`` in
   ``{"zero", "difference"}`` and ``s_sup_scale / s_scale`` in
   :data:`SUP_RATIOS`; the same criterion decides;
3. the chosen point and the PD at the scenarios' full duration (20 s), to
   check that the choice stands on the full run.

Run ``python -m fsmc_pin.tuning --out DIR [--jobs N] [--quick]``; it writes
``DIR/tuning.json`` (every run, the criterion, the choice), ``DIR/tuning.md``
(the tables) and ``DIR/tuning_iae_vs_chattering.png``, each atomically.

A second stage, ``--stage smc_bl`` (:func:`run_smc_bl_study`), picks the
boundary-layer width ``phi`` of the ``smc_bl`` baseline by the same kind of
criterion (IAE relative to the PD, the same chattering bound, the FSMC never
run). ``phi`` is swept relative to what the sampled loop can hold:
``phi = rho K dt / m_min`` (:func:`phi_rule`), where ``m_min`` is the
smallest eigenvalue of the nominal mass matrix along the run
(:func:`mass_scale`). Inside the layer ``sat(s / phi)`` is a gain ``K / phi``
on ``s``, and with the zero-order hold one sample changes ``s`` by about
``dt K / (m phi) s``: the slowest-inertia direction over-corrects (a
sampled-loop oscillation) when ``rho < 1`` and diverges within the layer
when ``rho < 1/2``. It writes ``DIR/smc_bl.json`` and ``DIR/smc_bl.md``.
"""

from __future__ import annotations

import argparse
import io
import itertools
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

__all__ = [
    "ARMS",
    "GRID",
    "SI_GRID",
    "QUICK_GRID",
    "SUP_RATIOS",
    "STUDY_DURATION",
    "TV_RATIO_MAX",
    "HF_SHARE_MAX",
    "gains",
    "si_params",
    "run_one",
    "evaluate",
    "choose",
    "run_study",
    "markdown_report",
    "SMC_BL_RHOS",
    "SMC_BL_RHO",
    "mass_scale",
    "smallest_mass_eigenvalue",
    "phi_rule",
    "run_smc_bl_study",
    "smc_bl_report",
    "main",
]

#: The two bundled scenarios of the paper's arms the study runs on.
ARMS = ("paper_two_link", "paper_scara")

#: Stage-1 grid, normalized by the gains (:func:`si_params`): ``s_scale =
#: sigma k / kd`` (k / kd is the ``s`` at which the PD part ``kd s`` equals the
#: reaching gain k), ``ds_scale = delta k kp / kd^2`` (the table's
#: acceleration feedback ``kr_max / ds_scale`` is then ``(8/9) / delta`` times
#: ``kd^2 / kp``, the inertia the gains imply: ``4 zeta^2 M`` for a PD
#: designed with damping ratio zeta on inertia M).
GRID = {
    "sigma": [0.05, 0.1, 0.2, 0.4, 1.0],
    "delta": [1.0, 10.0, 100.0, 1000.0],
    "ds_cutoff_hz": [10.0, 50.0, 200.0],  # [Hz]
}
#: SI grid for the transfer check (one SI set on both arms) [rad/s, rad/s^2].
SI_GRID = {"s_scale": [0.3, 1.0, 2.0, 3.0, 5.0], "ds_scale": [1000.0, 10000.0]}
#: Tiny grids for a smoke run (``--quick``).
QUICK_GRID = {"sigma": [0.2, 1.0], "delta": [10.0, 1000.0], "ds_cutoff_hz": [50.0]}
QUICK_SI_GRID = {"s_scale": [3.0], "ds_scale": [10000.0]}
#: Stage 2: s_sup_scale as a multiple of s_scale (1: the controller's default).
SUP_RATIOS = (1.0 / 3.0, 1.0, 3.0)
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
#: smc_bl stage: boundary-layer width ``phi = rho K dt / m_min`` (:func:`phi_rule`);
#: sqrt(2) steps where the sampled loop's limits lie (rho = 1/2 and 1), then octaves.
SMC_BL_RHOS = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 4.0, 8.0, 16.0)
QUICK_SMC_BL_RHOS = (1.0, 4.0)
#: rho chosen by the smc_bl stage (docs/tuning.md), with which the bundled
#: scenarios' ``phi`` were written; rerun the stage to check it.
SMC_BL_RHO = 0.7
#: The width the scenarios carried before the study [rad/s], rerun for the record.
SMC_BL_PREVIOUS_PHI = 0.05


def run_one(task: dict) -> dict:
    """Simulate one controller on one bundled arm; returns a JSON-ready record.

    ``task``: ``arm`` (bundled scenario name), ``label`` ("fsmc" or "pd"),
    ``params`` (overrides of the scenario's controller table), ``duration`` [s].
    A :class:`~fsmc_pin.errors.SimulationDiverged` is recorded, not raised.
    """
    from ..errors import SimulationDiverged
    from .scenarios import load_scenario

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


def _key(params: dict) -> str:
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


def _points(records: list[dict], pds: dict) -> list[dict]:
    """Group FSMC records by parameter set and attach the per-arm evaluation."""
    by = {}
    for rec in records:
        p = by.setdefault(_key(rec["point"]), {"point": rec["point"], "per_arm": {}})
        p["per_arm"][rec["arm"]] = {**evaluate(rec, pds[rec["arm"]]), "record": rec}
    for p in by.values():
        ev = p["per_arm"].values()
        p["worst_nIAE"] = max(e["nIAE"] for e in ev)
        p["worst_tv_ratio"] = max(e["tv_ratio"] for e in ev)
        p["admissible"] = all(e["admissible"] for e in ev)
    return list(by.values())


def _map(tasks: list[dict], jobs: int) -> list[dict]:
    if jobs <= 1:
        return [run_one(t) for t in tasks]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(run_one, tasks, chunksize=1))


def gains(arm: str) -> dict:
    """The scalar ``kp, kd, k`` of a bundled scenario's ``[controllers.fsmc]``."""
    from ..errors import InputError
    from .scenarios import load_scenario

    p = load_scenario(arm).controllers["fsmc"]["params"]
    out = {}
    for name in ("kp", "kd", "k"):
        v = np.atleast_1d(np.asarray(p[name], dtype=float))
        if np.ptp(v) != 0:
            raise InputError(f"tuning: {arm} controllers.fsmc.{name} is not one value per arm")
        out[name] = float(v[0])
    return out


def _round3(x: float) -> float:
    return float(f"{x:.3g}")


def si_params(point: dict, g: dict) -> dict:
    """SI controller parameters of a point for gains ``g`` (3 significant digits).

    A normalized point (``sigma``, ``delta``, ``sup_ratio``) maps to
    ``s_scale = sigma k / kd`` [rad/s], ``ds_scale = delta k kp / kd^2``
    [rad/s^2], ``s_sup_scale = sup_ratio s_scale``; an SI point (``s_scale``,
    ``ds_scale``) is taken as it is.
    """
    if "sigma" in point:
        s = _round3(point["sigma"] * g["k"] / g["kd"])
        out = {"s_scale": s, "ds_scale": _round3(point["delta"] * g["k"] * g["kp"] / g["kd"] ** 2)}
        if point.get("sup_ratio", 1.0) != 1.0:
            out["s_sup_scale"] = _round3(point["sup_ratio"] * s)
    else:
        out = {"s_scale": point["s_scale"], "ds_scale": point["ds_scale"]}
    out["ds_cutoff_hz"] = point["ds_cutoff_hz"]
    out["ds_init"] = point["ds_init"]
    return out


def _norm_grid(grid: dict) -> list[dict]:
    keys = ("sigma", "delta", "ds_cutoff_hz")
    return [
        {**dict(zip(keys, vals)), "ds_init": "zero", "sup_ratio": 1.0}
        for vals in itertools.product(*(grid[k] for k in keys))
    ]


def _stage(points, arms, g, duration, stage, jobs, log):
    tasks = [
        {
            "arm": arm,
            "label": "fsmc",
            "point": p,
            "params": si_params(p, g[arm]),
            "duration": duration,
            "stage": stage,
        }
        for p in points
        for arm in arms
    ]
    t0 = time.perf_counter()
    recs = _map(tasks, jobs)
    log(f"stage {stage}: {len(tasks)} runs in {time.perf_counter() - t0:.0f} s")
    return recs


def _pd(arms, duration, jobs):
    tasks = [{"arm": a, "label": "pd", "params": {}, "duration": duration[a]} for a in arms]
    return {r["arm"]: r for r in _map(tasks, jobs)}


def _strip(points):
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


def run_study(
    out=None, *, quick: bool = False, jobs: int = 1, arms=ARMS, log=None, figure=None
) -> dict:
    """Run the four stages and return (and with ``out``, write) the study.

    Parameters
    ----------
    out : path-like, optional
        Folder for ``tuning.json``, ``tuning.md`` and the figure.
    quick : bool
        Tiny grids at 2 s, for a smoke run; its choice is not the study's
        (when nothing is admissible it carries on with the point of smallest
        worst-arm chattering ratio, flagged ``"admissible": false``).
    jobs : int
        Worker processes (1: run in this process).
    arms : sequence of str
        Bundled scenario names.
    figure : path-like, optional
        Where to write the IAE vs chattering figure (default ``out``/
        ``tuning_iae_vs_chattering.png``).

    Returns
    -------
    dict
        ``criterion``, ``grid``, ``gains``, ``pd`` (per arm, study and full
        duration), ``stage1``, ``stage2``, ``stage_si`` (evaluated points),
        ``chosen`` (normalized point), ``chosen_si`` (SI point), ``final``
        (both at full duration), ``records`` (every run).
    """
    from ..errors import InputError
    from .scenarios import load_scenario

    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    if jobs < 1:
        raise InputError(f"jobs={jobs}: must be >= 1")
    grid = QUICK_GRID if quick else GRID
    si_grid = QUICK_SI_GRID if quick else SI_GRID
    dur = QUICK_DURATION if quick else STUDY_DURATION
    full = {a: load_scenario(a).duration for a in arms}
    g = {a: gains(a) for a in arms}
    t_start = time.perf_counter()

    def pick(points):
        best = choose(points)
        if best is None:
            if not quick:
                raise InputError("tuning: no point meets the chattering bound on every arm")
            best = min(points, key=lambda p: p["worst_tv_ratio"])
        return best

    pd = _pd(arms, {a: dur for a in arms}, jobs)
    rec1 = _stage(_norm_grid(grid), arms, g, dur, 1, jobs, log)
    pts1 = _points(rec1, pd)
    best1 = pick(pts1)
    base = best1["point"]

    variants = []
    for init, ratio in itertools.product(("zero", "difference"), SUP_RATIOS):
        variants.append({**base, "ds_init": init, "sup_ratio": ratio})
    new = [p for p in variants if _key(p) != _key(base)]
    rec2 = _stage(new, arms, g, dur, 2, jobs, log)
    pts2 = _points(rec2 + [best1["per_arm"][a]["record"] for a in arms], pd)
    best2 = pick(pts2)
    chosen = best2["point"]

    # Does one SI set transfer? Same criterion on an SI grid (filter as chosen).
    si_points = [
        {"s_scale": s, "ds_scale": ds, "ds_cutoff_hz": chosen["ds_cutoff_hz"], "ds_init": "zero"}
        for s, ds in itertools.product(si_grid["s_scale"], si_grid["ds_scale"])
    ]
    rec_si = _stage(si_points, arms, g, dur, "si", jobs, log)
    pts_si = _points(rec_si, pd)
    chosen_si = pick(pts_si)["point"]

    # The choices at each scenario's full duration.
    pd_full = _pd(arms, full, jobs)
    tasks = [
        {
            "arm": a,
            "label": "fsmc",
            "point": p,
            "params": si_params(p, g[a]),
            "duration": full[a],
            "stage": "full",
        }
        for p in (chosen, chosen_si)
        for a in arms
    ]
    rec_full = _map(tasks, jobs)
    final = _points(rec_full, pd_full)

    study = {
        "format": "fsmc_pin.tuning/1",
        "quick": quick,
        "arms": list(arms),
        "gains": g,
        "criterion": {
            "nIAE": "mean over joints of IAE_j(fsmc) / IAE_j(pd), pd = kp E + kd E', same gains",
            "admissible": (
                f"every joint of every arm: chattering index <= {TV_RATIO_MAX:g} x the pd's "
                f"and high-frequency share (> 10 Hz) <= {HF_SHARE_MAX:g}; not diverged"
            ),
            "choice": "min over admissible points of max over arms of nIAE; ties: min tv_ratio",
            "tv_ratio_max": TV_RATIO_MAX,
            "hf_share_max": HF_SHARE_MAX,
        },
        "normalization": {
            "s_scale": "sigma * k / kd [rad/s]",
            "ds_scale": "delta * k * kp / kd^2 [rad/s^2]",
            "s_sup_scale": "sup_ratio * s_scale",
        },
        "grid": grid,
        "si_grid": si_grid,
        "sup_ratios": list(SUP_RATIOS),
        "duration": dur,
        "full_duration": full,
        "pd": {"study": pd, "full": pd_full},
        "stage1": _strip(pts1),
        "stage1_choice": base,
        "stage2": _strip(pts2),
        "chosen": chosen,
        "chosen_params": {a: si_params(chosen, g[a]) for a in arms},
        "stage_si": _strip(pts_si),
        "chosen_si": chosen_si,
        "final": _strip(final),
        "records": rec1 + rec2 + rec_si + rec_full,
        "wall_time_s": time.perf_counter() - t_start,
    }
    if out is not None:
        write_study(study, out, figure=figure)
    return study


def _fmt_point(p: dict) -> str:
    if "sigma" in p:
        txt = f"sigma {p['sigma']:g}, delta {p['delta']:g}"
        if p.get("sup_ratio", 1.0) != 1.0:
            txt += f", s_sup/s {p['sup_ratio']:.3g}"
    else:
        txt = f"s_scale {p['s_scale']:g}, ds_scale {p['ds_scale']:g}"
    return txt + f", fc {p['ds_cutoff_hz']:g} Hz, {p['ds_init']}"


def _fmt_si(q: dict) -> str:
    txt = f"s {q['s_scale']:g}, ds {q['ds_scale']:g}"
    return txt + (f", s_sup {q['s_sup_scale']:g}" if "s_sup_scale" in q else "")


def _vals(x, fmt="{:.3g}"):
    return " ".join(fmt.format(v) for v in x)


def _short(arm: str) -> str:
    return arm.replace("paper_", "")


def _point_rows(points, arms, lines):
    head = ["point"]
    for arm in arms:
        head += [
            f"{_short(arm)} SI",
            f"{_short(arm)} nIAE",
            f"{_short(arm)} TV/TV_PD",
            f"{_short(arm)} HF",
        ]
    head += ["worst nIAE", "ok"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in points:
        row = [_fmt_point(p["point"])]
        for arm in arms:
            e = p["per_arm"][arm]
            row += [
                _fmt_si(e["params"]),
                f"{e['nIAE']:.3f}",
                f"{e['tv_ratio']:.3g}",
                f"{e['hf_max']:.2f}",
            ]
        row += [f"{p['worst_nIAE']:.3f}", "yes" if p["admissible"] else "no"]
        lines.append("| " + " | ".join(row) + " |")


def _pd_table(study: dict, arms) -> list[str]:
    """Markdown lines: the PD reference runs of a study (grid and full duration)."""
    lines = [
        "PD reference (same kp, kd):",
        "",
        "| arm | duration [s] | IAE per joint | chattering index per joint [N m/s] | HF share |",
        "|---|---|---|---|---|",
    ]
    for which in ("study", "full"):
        for arm in arms:
            r = study["pd"][which][arm]
            lines.append(
                f"| {arm} | {r['duration']:g} | {_vals(r['iae'])} | "
                f"{_vals(r['chattering_index'])} | {_vals(r['hf_power_share'], '{:.2f}')} |"
            )
    return lines


def markdown_report(study: dict) -> str:
    """The study's tables as Markdown (what ``tuning.md`` holds)."""
    arms = study["arms"]
    crit = study["criterion"]
    lines = [
        "# FSMC tuning study (generated by `python -m fsmc_pin.tuning`)",
        "",
        f"Arms: {', '.join(arms)}; grid stages at {study['duration']:g} s. "
        f"Normalization: s_scale = {study['normalization']['s_scale']}, "
        f"ds_scale = {study['normalization']['ds_scale']}. Admissible: {crit['admissible']}. "
        f"Choice: {crit['choice']}. nIAE: {crit['nIAE']}.",
        "",
        *_pd_table(study, arms),
        "",
        "## Stage 1: normalized grid",
        "",
    ]
    key = lambda p: (p["point"]["sigma"], p["point"]["delta"], p["point"]["ds_cutoff_hz"])  # noqa: E731
    _point_rows(sorted(study["stage1"], key=key), arms, lines)
    lines += [
        "",
        f"Stage-1 choice: {_fmt_point(study['stage1_choice'])}.",
        "",
        "## Stage 2: ds_init and s_sup_scale around it",
        "",
    ]
    _point_rows(study["stage2"], arms, lines)
    lines += [
        "",
        f"**Chosen (normalized):** {_fmt_point(study['chosen'])}; SI: "
        + "; ".join(f"{a}: {_fmt_si(q)}" for a, q in study["chosen_params"].items())
        + ".",
        "",
        "## One SI set on both arms (transfer check)",
        "",
    ]
    _point_rows(study["stage_si"], arms, lines)
    lines += [
        "",
        f"**Best SI set:** {_fmt_point(study['chosen_si'])}.",
        "",
        "## The choices at full duration",
        "",
        "| point | arm | duration [s] | IAE per joint | chattering index [N m/s] | "
        "HF share | max abs tau | nIAE | TV ratio | ok |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    recs = {(_key(r["point"]), r["arm"]): r for r in study["records"] if r.get("stage") == "full"}
    for p in study["final"]:
        for arm in arms:
            r, e = recs[(_key(p["point"]), arm)], p["per_arm"][arm]
            if r["diverged"]:
                lines.append(f"| {_fmt_point(p['point'])} | {arm} | diverged: {r['reason']} |")
                continue
            lines.append(
                f"| {_fmt_point(p['point'])} | {arm} | {r['duration']:g} | {_vals(r['iae'])} | "
                f"{_vals(r['chattering_index'])} | {_vals(r['hf_power_share'], '{:.2f}')} | "
                f"{_vals(r['max_abs_tau'])} | {e['nIAE']:.3f} | {e['tv_ratio']:.3g} | "
                f"{'yes' if e['admissible'] else 'no'} |"
            )
    lines.append("")
    return "\n".join(lines)


def _figure_png(study: dict) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arms = study["arms"]
    fig, axes = plt.subplots(1, len(arms), figsize=(5.2 * len(arms), 4.2), squeeze=False)
    marks = {_key(study["chosen"]): "tab:red", _key(study["chosen_si"]): "tab:orange"}
    groups = (("stage1", "o"), ("stage2", "o"), ("stage_si", "s"))
    for ax, arm in zip(axes[0], arms):
        for name, marker in groups:
            for p in study[name]:
                e = p["per_arm"][arm]
                if not math.isfinite(e["nIAE"]):
                    continue
                ok = p["admissible"]
                ax.scatter(
                    e["tv_ratio"],
                    e["nIAE"],
                    s=18,
                    c=("tab:blue" if marker == "o" else "tab:green") if ok else "tab:gray",
                    marker=marker if ok else "x",
                    alpha=0.8,
                )
                if _key(p["point"]) in marks:
                    ax.scatter(
                        e["tv_ratio"],
                        e["nIAE"],
                        s=140,
                        facecolors="none",
                        edgecolors=marks[_key(p["point"])],
                        linewidths=1.5,
                    )
        ax.axvline(TV_RATIO_MAX, color="tab:red", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_xlabel("chattering index / PD's (worst joint)")
        ax.set_ylabel("IAE / PD's IAE (mean over joints)")
        ax.set_title(f"{arm}, {study['duration']:g} s")
        ax.grid(True, which="both", lw=0.3)
    fig.suptitle(
        "FSMC tuning. Circles: normalized grid, squares: SI grid; grey x: not admissible on both "
        "arms; red ring: chosen, orange ring: best SI set; dashed: TV bound",
        fontsize=8,
    )
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def write_study(study: dict, out, *, figure=None) -> None:
    """Write ``tuning.json``, ``tuning.md`` and the figure, each atomically."""
    from ..io import write_atomic, write_json

    out = Path(out)
    write_json(out / "tuning.json", study)
    write_atomic(out / "tuning.md", markdown_report(study))
    fig = Path(figure) if figure is not None else out / "tuning_iae_vs_chattering.png"
    write_atomic(fig, _figure_png(study))


# -- smc_bl stage: the boundary-layer width --------------------------------------
#: Samples of the reference over the run at which :func:`mass_scale` looks.
_MASS_SAMPLES = 2001


def mass_scale(scenario) -> float:
    """Smallest eigenvalue of the nominal mass matrix along a scenario's run [kg m^2].

    The minimum over ``q(0)`` and the reference ``qd(t)`` at
    :data:`_MASS_SAMPLES` evenly spaced times over the scenario's duration:
    the configurations the arm visits (up to its tracking error). Mixed
    revolute/prismatic arms mix kg m^2 and kg, as ``M`` itself does in joint
    coordinates; the eigenvalue is that of the matrix the sampled loop sees.
    ``scenario`` is a :class:`~fsmc_pin.scenarios.Scenario` or a bundled name.
    """
    from .scenarios import load_scenario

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
        return _round3(float(phi))
    return [_round3(float(x)) for x in phi]


def _smc_bl_setup(arm: str) -> dict:
    """The switching gain, sample time and mass scale of a scenario's smc_bl."""
    from ..errors import InputError
    from .scenarios import load_scenario

    sc = load_scenario(arm)
    if "smc_bl" not in sc.controllers:
        raise InputError(f"tuning: scenario {arm} has no [controllers.smc_bl]")
    k = sc.controllers["smc_bl"]["params"]["k"]
    return {"k": k, "dt": float(sc.simulation["dt"]), "m_min": mass_scale(sc)}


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
    from ..errors import InputError
    from .scenarios import bundled_scenarios, load_scenario

    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    if jobs < 1:
        raise InputError(f"jobs={jobs}: must be >= 1")
    rhos = QUICK_SMC_BL_RHOS if quick else SMC_BL_RHOS
    dur = QUICK_DURATION if quick else STUDY_DURATION
    full = {a: load_scenario(a).duration for a in arms}
    setup = {a: _smc_bl_setup(a) for a in arms}
    t_start = time.perf_counter()

    def phi_of(rho, arm):
        st = setup[arm]
        return phi_rule(rho, st["k"], st["dt"], st["m_min"])

    def tasks(points, duration, stage):
        return [
            {
                "arm": arm,
                "label": "smc_bl",
                "point": p,
                "params": {"phi": p["phi"] if "phi" in p else phi_of(p["rho"], arm)},
                "duration": duration[arm] if isinstance(duration, dict) else duration,
                "stage": stage,
            }
            for p in points
            for arm in arms
        ]

    pd = _pd(arms, {a: dur for a in arms}, jobs)
    grid = [{"rho": r} for r in rhos]
    prev = [{"phi": SMC_BL_PREVIOUS_PHI}]
    t0 = time.perf_counter()
    recs = _map(tasks(grid, dur, "smc_bl") + tasks(prev, dur, "smc_bl_previous"), jobs)
    log(f"stage smc_bl: {len(recs)} runs in {time.perf_counter() - t0:.0f} s")
    pts = _points([r for r in recs if r["stage"] == "smc_bl"], pd)
    pts.sort(key=lambda p: p["point"]["rho"])
    previous = _points([r for r in recs if r["stage"] == "smc_bl_previous"], pd)
    best = choose(pts)
    if best is None:
        if not quick:
            raise InputError("tuning: no phi meets the chattering bound on every arm")
        best = min(pts, key=lambda p: p["worst_tv_ratio"])
    chosen = best["point"]
    per_arm_best = {}
    for arm in arms:
        single = [{"point": p["point"], "per_arm": {arm: p["per_arm"][arm]}} for p in pts]
        b = choose(single)
        per_arm_best[arm] = None if b is None else b["point"]["rho"]

    pd_full = _pd(arms, full, jobs)
    rec_full = _map(tasks([chosen], full, "smc_bl_full"), jobs)
    final = _points(rec_full, pd_full)

    rule = {}
    for name in bundled_scenarios():
        sc = load_scenario(name)
        if "smc_bl" in sc.controllers:
            st = _smc_bl_setup(name)
            rule[name] = {**st, "phi": phi_rule(chosen["rho"], st["k"], st["dt"], st["m_min"])}

    study = {
        "format": "fsmc_pin.tuning.smc_bl/1",
        "quick": quick,
        "arms": list(arms),
        "setup": setup,
        "criterion": {
            "nIAE": "mean over joints of IAE_j(smc_bl) / IAE_j(pd), pd = kp E + kd E', same gains",
            "admissible": (
                f"every joint of every arm: chattering index <= {TV_RATIO_MAX:g} x the pd's "
                f"and high-frequency share (> 10 Hz) <= {HF_SHARE_MAX:g}; not diverged"
            ),
            "choice": "min over admissible rho of max over arms of nIAE; ties: min tv_ratio",
        },
        "normalization": {"phi": "rho * K * dt / m_min [rad/s or m/s]"},
        "rhos": list(rhos),
        "duration": dur,
        "full_duration": full,
        "pd": {"study": pd, "full": pd_full},
        "points": _strip(pts),
        "previous": _strip(previous),
        "chosen": chosen,
        "chosen_phi": {a: phi_of(chosen["rho"], a) for a in arms},
        "per_arm_best": per_arm_best,
        "final": _strip(final),
        "rule": rule,
        "records": recs + rec_full,
        "wall_time_s": time.perf_counter() - t_start,
    }
    if out is not None:
        from ..io import write_atomic, write_json

        write_json(Path(out) / "smc_bl.json", study)
        write_atomic(Path(out) / "smc_bl.md", smc_bl_report(study))
    return study


def _fmt_phi(x) -> str:
    return _vals(x) if isinstance(x, list) else f"{x:.3g}"


def smc_bl_report(study: dict) -> str:
    """The smc_bl study's tables as Markdown (what ``smc_bl.md`` holds)."""
    arms = study["arms"]
    crit = study["criterion"]
    lines = [
        "# smc_bl boundary-layer study (generated by `python -m fsmc_pin.tuning --stage smc_bl`)",
        "",
        f"Arms: {', '.join(arms)}; grid at {study['duration']:g} s. phi = "
        f"{study['normalization']['phi']}. Admissible: {crit['admissible']}. "
        f"Choice: {crit['choice']}. nIAE: {crit['nIAE']}.",
        "",
        "| arm | K | dt [s] | m_min = min eig M along the run | K dt / m_min [rad/s] |",
        "|---|---|---|---|---|",
    ]
    for arm in arms:
        st = study["setup"][arm]
        lines.append(
            f"| {arm} | {_fmt_phi(st['k'])} | {st['dt']:g} | {st['m_min']:.4g} | "
            f"{_fmt_phi(phi_rule(1.0, st['k'], st['dt'], st['m_min']))} |"
        )
    lines += ["", *_pd_table(study, arms)]
    head = ["rho"]
    for arm in arms:
        s = _short(arm)
        head += [f"{s} phi", f"{s} IAE", f"{s} nIAE", f"{s} TV/TV_PD", f"{s} HF"]
    head += ["worst nIAE", "ok"]
    lines += ["", "## Grid", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def row(label, p):
        cells = [label]
        for arm in arms:
            e = p["per_arm"][arm]
            rec = [r for r in study["records"] if r["arm"] == arm and r["point"] == p["point"]]
            iae = "diverged" if rec[0]["diverged"] else _vals(rec[0]["iae"])
            cells += [
                _fmt_phi(e["params"]["phi"]),
                iae,
                f"{e['nIAE']:.3f}",
                f"{e['tv_ratio']:.3g}",
                f"{e['hf_max']:.2f}",
            ]
        cells += [f"{p['worst_nIAE']:.3f}", "yes" if p["admissible"] else "no"]
        return "| " + " | ".join(cells) + " |"

    for p in study["points"]:
        lines.append(row(f"{p['point']['rho']:g}", p))
    for p in study["previous"]:
        lines.append(row(f"(previous: phi = {p['point']['phi']:g} on both)", p))
    lines += [
        "",
        f"**Chosen:** rho = {study['chosen']['rho']:g}; phi = "
        + "; ".join(f"{a}: {_fmt_phi(v)}" for a, v in study["chosen_phi"].items())
        + ". Best rho of each arm alone: "
        + ", ".join(
            f"{a}: {'none' if v is None else f'{v:g}'}" for a, v in study["per_arm_best"].items()
        )
        + ".",
        "",
        "## The choice at full duration",
        "",
        "| arm | duration [s] | phi | IAE per joint | chattering index [N m/s] | HF share | "
        "max abs tau | nIAE | TV ratio | ok |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in study["final"]:
        for arm in arms:
            r = [x for x in study["records"] if x["stage"] == "smc_bl_full" and x["arm"] == arm][0]
            e = p["per_arm"][arm]
            if r["diverged"]:
                lines.append(f"| {arm} | diverged: {r['reason']} |")
                continue
            lines.append(
                f"| {arm} | {r['duration']:g} | {_fmt_phi(r['params']['phi'])} | "
                f"{_vals(r['iae'])} | "
                f"{_vals(r['chattering_index'])} | {_vals(r['hf_power_share'], '{:.2f}')} | "
                f"{_vals(r['max_abs_tau'])} | {e['nIAE']:.3f} | {e['tv_ratio']:.3g} | "
                f"{'yes' if e['admissible'] else 'no'} |"
            )
    lines += [
        "",
        f"## phi by the rule (rho = {study['chosen']['rho']:g}) for every bundled scenario",
        "",
        "| scenario | K | dt [s] | m_min | phi |",
        "|---|---|---|---|---|",
    ]
    for name, r in study["rule"].items():
        lines.append(
            f"| {name} | {_fmt_phi(r['k'])} | {r['dt']:g} | {r['m_min']:.4g} | "
            f"{_fmt_phi(r['phi'])} |"
        )
    lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Command line: ``python -m fsmc_pin.tuning [--stage S] [--out DIR] [--quick] [--jobs N]``."""
    ap = argparse.ArgumentParser(
        prog="python -m fsmc_pin.tuning", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--out", default="results/tuning", metavar="DIR", help="output folder")
    ap.add_argument("--quick", action="store_true", help="tiny grid at 2 s (smoke run)")
    ap.add_argument("--jobs", type=int, default=1, metavar="N", help="worker processes")
    ap.add_argument("--figure", default=None, metavar="PNG", help="figure path (default in DIR)")
    ap.add_argument(
        "--stage",
        choices=("fsmc", "smc_bl"),
        default="fsmc",
        help="fsmc: the FSMC's normalization and s' filter (default); smc_bl: the "
        "boundary-layer width of the smc_bl baseline",
    )
    args = ap.parse_args(argv)
    from ..errors import FsmcError

    try:
        if args.stage == "smc_bl":
            study = run_smc_bl_study(args.out, quick=args.quick, jobs=args.jobs)
        else:
            study = run_study(args.out, quick=args.quick, jobs=args.jobs, figure=args.figure)
    except FsmcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.stage == "smc_bl":
        print(smc_bl_report(study))
        print(f"chosen: {json.dumps(study['chosen'])}; wall {study['wall_time_s']:.0f} s")
        return 0
    print(markdown_report(study))
    print(f"chosen: {json.dumps(study['chosen'])}; wall {study['wall_time_s']:.0f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
