"""The FSMC study: the normalization of ``s``, ``s'`` and the estimate of ``s'``.

Stage 1 runs the normalized grid :data:`GRID` on both arms, stage 2 varies
``ds_init`` and ``s_sup_scale`` around its choice, a transfer check runs one
SI set (:data:`SI_GRID`) on both arms, and the choices are rerun at the
scenarios' full duration; :func:`~fsmc_pin.studies.tuning.common.choose`
decides each stage. See :mod:`fsmc_pin.studies.tuning` for the criterion.
"""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np

from ...errors import InputError
from ...files import write_atomic, write_json
from ...sim.plotting import save_figure
from ..scenarios import load_scenario
from .common import (
    ARMS,
    HF_SHARE_MAX,
    QUICK_DURATION,
    STUDY_DURATION,
    TV_RATIO_MAX,
    check_jobs,
    criterion_statement,
    evaluated_points,
    map_tasks,
    pd_runs,
    pick_point,
    point_key,
    points_json,
    round3,
    stderr_log,
)
from .figures import DPI, tuning_figure
from .report import markdown_report

__all__ = [
    "GRID",
    "SI_GRID",
    "QUICK_GRID",
    "QUICK_SI_GRID",
    "SUP_RATIOS",
    "gains",
    "si_params",
    "run_study",
    "write_study",
]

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


def gains(arm: str) -> dict:
    """The scalar ``kp, kd, k`` of a bundled scenario's ``[controllers.fsmc]``."""
    p = load_scenario(arm).controllers["fsmc"]["params"]
    out = {}
    for name in ("kp", "kd", "k"):
        v = np.atleast_1d(np.asarray(p[name], dtype=float))
        if np.ptp(v) != 0:
            raise InputError(f"tuning: {arm} controllers.fsmc.{name} is not one value per arm")
        out[name] = float(v[0])
    return out


def si_params(point: dict, g: dict) -> dict:
    """SI controller parameters of a point for gains ``g`` (3 significant digits).

    A normalized point (``sigma``, ``delta``, ``sup_ratio``) maps to
    ``s_scale = sigma k / kd`` [rad/s], ``ds_scale = delta k kp / kd^2``
    [rad/s^2], ``s_sup_scale = sup_ratio s_scale``; an SI point (``s_scale``,
    ``ds_scale``) is taken as it is.
    """
    if "sigma" in point:
        s = round3(point["sigma"] * g["k"] / g["kd"])
        out = {"s_scale": s, "ds_scale": round3(point["delta"] * g["k"] * g["kp"] / g["kd"] ** 2)}
        if point.get("sup_ratio", 1.0) != 1.0:
            out["s_sup_scale"] = round3(point["sup_ratio"] * s)
    else:
        out = {"s_scale": point["s_scale"], "ds_scale": point["ds_scale"]}
    out["ds_cutoff_hz"] = point["ds_cutoff_hz"]
    out["ds_init"] = point["ds_init"]
    return out


def _norm_grid(grid: dict) -> list[dict]:
    """The stage-1 points: every ``sigma x delta x ds_cutoff_hz`` of ``grid``."""
    keys = ("sigma", "delta", "ds_cutoff_hz")
    return [
        {**dict(zip(keys, vals)), "ds_init": "zero", "sup_ratio": 1.0}
        for vals in itertools.product(*(grid[k] for k in keys))
    ]


def _stage(points, arms, g, duration, stage, jobs, log):
    """FSMC runs of ``points`` on every arm at ``duration`` [s], logged as stage ``stage``."""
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
    recs = map_tasks(tasks, jobs)
    log(f"stage {stage}: {len(tasks)} runs in {time.perf_counter() - t0:.0f} s")
    return recs


def _variants(base: dict) -> list[dict]:
    """Stage 2's points: every ``ds_init`` and ``s_sup_scale / s_scale`` around ``base``, but it."""
    variants = []
    for init, ratio in itertools.product(("zero", "difference"), SUP_RATIOS):
        variants.append({**base, "ds_init": init, "sup_ratio": ratio})
    return [p for p in variants if point_key(p) != point_key(base)]


def _si_points(si_grid: dict, chosen: dict) -> list[dict]:
    """The SI grid's points, with the s' filter of the chosen normalized point."""
    return [
        {"s_scale": s, "ds_scale": ds, "ds_cutoff_hz": chosen["ds_cutoff_hz"], "ds_init": "zero"}
        for s, ds in itertools.product(si_grid["s_scale"], si_grid["ds_scale"])
    ]


def _full_duration(points, arms, g: dict, full: dict, jobs: int):
    """The PD and ``points`` at each scenario's full duration ``full[arm]`` [s].

    Returns ``(pd_full, records, evaluated points)``.
    """
    pd_full = pd_runs(arms, full, jobs)
    tasks = [
        {
            "arm": a,
            "label": "fsmc",
            "point": p,
            "params": si_params(p, g[a]),
            "duration": full[a],
            "stage": "full",
        }
        for p in points
        for a in arms
    ]
    rec_full = map_tasks(tasks, jobs)
    return pd_full, rec_full, evaluated_points(rec_full, pd_full)


def _study_head(quick, arms, g, grid, si_grid, dur, full) -> dict:
    """The study's fixed part: format, what ran, the criterion, the normalization, the grids."""
    return {
        "format": "fsmc_pin.tuning/1",
        "quick": quick,
        "arms": list(arms),
        "gains": g,
        "criterion": {
            **criterion_statement("fsmc", "points"),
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
    }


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
    log = log or stderr_log
    check_jobs(jobs)
    grid = QUICK_GRID if quick else GRID
    si_grid = QUICK_SI_GRID if quick else SI_GRID
    dur = QUICK_DURATION if quick else STUDY_DURATION
    full = {a: load_scenario(a).duration for a in arms}
    g = {a: gains(a) for a in arms}
    t_start = time.perf_counter()

    pd = pd_runs(arms, {a: dur for a in arms}, jobs)

    def stage(points, name, extra=()):
        recs = _stage(points, arms, g, dur, name, jobs, log)
        return recs, evaluated_points(recs + list(extra), pd)

    rec1, pts1 = stage(_norm_grid(grid), 1)
    best1 = pick_point(pts1, quick)
    base = best1["point"]
    # Stage 2 re-evaluates the stage-1 choice with the new points, without rerunning it.
    rec2, pts2 = stage(_variants(base), 2, [best1["per_arm"][a]["record"] for a in arms])
    chosen = pick_point(pts2, quick)["point"]
    # Does one SI set transfer? Same criterion on an SI grid (filter as chosen).
    rec_si, pts_si = stage(_si_points(si_grid, chosen), "si")
    chosen_si = pick_point(pts_si, quick)["point"]
    pd_full, rec_full, final = _full_duration((chosen, chosen_si), arms, g, full, jobs)

    study = {
        **_study_head(quick, arms, g, grid, si_grid, dur, full),
        "pd": {"study": pd, "full": pd_full},
        "stage1": points_json(pts1),
        "stage1_choice": base,
        "stage2": points_json(pts2),
        "chosen": chosen,
        "chosen_params": {a: si_params(chosen, g[a]) for a in arms},
        "stage_si": points_json(pts_si),
        "chosen_si": chosen_si,
        "final": points_json(final),
        "records": rec1 + rec2 + rec_si + rec_full,
        "wall_time_s": time.perf_counter() - t_start,
    }
    if out is not None:
        write_study(study, out, figure=figure)
    return study


def write_study(study: dict, out, *, figure=None) -> None:
    """Write ``tuning.json``, ``tuning.md`` and the figure, each atomically."""
    out = Path(out)
    write_json(out / "tuning.json", study)
    write_atomic(out / "tuning.md", markdown_report(study))
    fig = Path(figure) if figure is not None else out / "tuning_iae_vs_chattering.png"
    save_figure(tuning_figure(study), fig, dpi=DPI)
