"""Every controller on every scenario over N perturbed plants: the leaderboard.

:func:`compare` is a set of sweeps (:mod:`fsmc_pin.studies.sweep`), one per
scenario, in the folders ``DIR/<scenario>/``: the same durable, resumable
store, local pool or Dask, and the same kill handling; a killed compare run
again with the same arguments recomputes only the samples that were not
finished. The gains come from each scenario's ``[controllers.*]`` tables
(``gains="scenario"``) or from the blind gain rule
(:func:`fsmc_pin.analysis.gains.suggest_gains`, ``gains="auto"``), which
then replaces a scenario's table whole; in scenario mode a controller the
scenario has no table for takes the rule's gains if its class has a rule,
else its constructor's defaults.

``DIR/leaderboard.json`` holds one row per (scenario, controller)
(:func:`.report.leaderboard_rows`), ``DIR/leaderboard.md`` the same
as a Markdown table, and the figures ``DIR/iae_vs_chattering.png`` and
``DIR/iae_boxplots.png``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from ...analysis.gains import DEFAULT_BANDWIDTH_HZ, has_gain_rule, suggest_gains
from ...control.registry import available_controllers, resolve_controller
from ...errors import ControllerError, FsmcError, InputError, ScenarioError
from ...files import check_output_dir, check_output_file, safe_name
from ...sim.conditions import load_conditions
from ...targets import Targets
from ..runner import FolderLock
from ..scenarios import load_scenario
from ..sweep import (
    LOCK,
    MANIFEST,
    SAMPLES,
    apply_robot_options,
    canonical_locks,
    canonical_robot_options,
    check_scheduler,
    check_store,
    resolve_params,
    run_sweep,
    scenario_inputs,
)
from ..sweep import REPORT_FILES as SWEEP_REPORTS
from ..tuning.time_constants import scenario_scales
from .report import FIGURES, LADDER_FIGURES, write_leaderboard

__all__ = [
    "GAINS",
    "REPORT_FILES",
    "COMPARE_LOCK",
    "compare",
    "compare_plan",
    "bandwidth_ladder",
    "condition_list",
]

#: Where the gains come from: the scenario's tables, or the blind gain rule.
GAINS = ("scenario", "auto")

#: The files a compare writes at the top of its folder, beside the scenario folders.
REPORT_FILES = ("leaderboard.json", "leaderboard.md", "compare.json", *FIGURES, *LADDER_FIGURES)

#: The lock a compare holds on its folder while it runs: a second compare is refused.
COMPARE_LOCK = ".compare.lock"


def _folder_name(name: str) -> str:
    """The scenario's sub-folder: its safe name, never one of the compare's own files.

    A scenario named ``leaderboard.json`` gets ``leaderboard.json_scenario``:
    its sweep folder would otherwise take the leaderboard's place.
    """
    folder = safe_name(name, "scenario name")
    reserved = {n.lower() for n in (*REPORT_FILES, "img")}
    return f"{folder}_scenario" if folder.lower() in reserved else folder


def _controller_names(sc, controllers, gains: str) -> list[str]:
    """The controllers to run on ``sc``: those given; else every controller with a gain rule,
    after the scenario's own labels (with ``gains="scenario"``; a registered controller
    the scenario has no table for then runs on the rule's gains)."""
    if controllers:
        return list(dict.fromkeys(controllers))
    ruled = [info.name for info in available_controllers() if has_gain_rule(info.cls)]
    if gains == "scenario":
        return list(dict.fromkeys([*sc.controllers, *ruled]))
    return ruled


def _gains_for(sc, names, gains: str, bandwidth: float) -> tuple[dict, dict, dict]:
    """name -> (parameters replacing the scenario's, where the gains come from, (spec, class))."""
    nominal = sc.nominal_robot()
    scales = None
    params, source, classes = {}, {}, {}
    for name in names:
        entry = sc.controllers.get(name)
        spec = entry["controller"] if entry else name
        base = entry.get("base_dir", sc.base_dir) if entry else None
        try:
            cls = resolve_controller(spec, base_dir=base).cls
        except ControllerError:
            if entry is None and ":" not in name:
                raise ScenarioError(
                    f"{sc.source}: no controller '{name}' (has: {', '.join(sc.controllers)}) "
                    "and no such controller in the registry (or give 'module:Class' or "
                    "'file.py:Class')"
                ) from None
            raise
        classes[name] = (spec, cls)
        if gains == "scenario" and (entry is not None or not has_gain_rule(cls)):
            source[name] = "scenario" if entry is not None else "defaults"
            continue
        if scales is None:  # one sampling of the arm for every controller
            scales = scenario_scales(sc, bandwidth)
        params[name] = suggest_gains(nominal, cls, scales=scales)
        source[name] = "auto"
    return params, source, classes


def compare_plan(
    scenarios: Sequence[str],
    *,
    controllers: Sequence[str] | None = None,
    samples: int = 20,
    perturb: Mapping | None = None,
    duration: float | None = None,
    gains: str = "scenario",
    bandwidth=DEFAULT_BANDWIDTH_HZ,
    seed: int = 0,
    lock=None,
    repair=None,
    package_dirs=None,
    conditions=None,
) -> list[dict]:
    """Check everything and build each scenario's sweep; nothing is written.

    The parameters are :func:`compare`'s.

    Returns
    -------
    list of dict
        Per scenario: ``scenario`` (its name), ``spec`` (as given),
        ``folder`` (its sub-folder name), ``params`` (the sweep's
        :func:`~.sweep.resolve_params`), and per label ``gains``
        ("scenario", "auto" or "defaults"), ``specs`` and ``model_based``.
    """
    return _plan(
        scenarios,
        controllers=controllers,
        samples=samples,
        perturb=perturb,
        duration=duration,
        gains=gains,
        bandwidth=bandwidth,
        seed=seed,
        lock=lock,
        repair=repair,
        package_dirs=package_dirs,
        conditions=conditions,
    )[0]


def bandwidth_ladder(bandwidth) -> list[float]:
    """The bandwidths [Hz] of ``bandwidth``: a number, a sequence, or ``"1,2,4,8"``."""
    if isinstance(bandwidth, str):
        items = [b for b in bandwidth.split(",") if b.strip()]
    elif isinstance(bandwidth, (int, float)):
        items = [bandwidth]
    else:
        items = list(bandwidth)
    out = []
    for b in items:
        try:
            value = float(b)
        except (TypeError, ValueError):
            raise InputError(f"--bandwidth {b!r}: not a number [Hz]") from None
        if not math.isfinite(value):
            raise InputError(f"--bandwidth {str(b).strip()}: must be a finite number")
        if value <= 0:
            raise InputError(f"--bandwidth {b}: must be a positive bandwidth [Hz]")
        out.append(value)
    if not out or len(set(out)) != len(out):
        raise InputError(f"--bandwidth {bandwidth!r}: give distinct bandwidths [Hz]")
    return out


def condition_list(conditions) -> list:
    """The conditions of a compare: [None] (each scenario's own) or names / files, checked."""
    if conditions is None:
        return [None]
    items = conditions.split(",") if isinstance(conditions, str) else list(conditions)
    items = [str(c).strip() for c in items if str(c).strip()]
    if not items or len(set(items)) != len(items):
        raise InputError(f"--conditions {conditions!r}: give distinct conditions")
    for c in items:
        try:
            load_conditions(c, Path.cwd())
        except FsmcError as exc:
            raise InputError(f"--conditions: {exc}") from None
    return items


def _item_folder(name: str, condition: str | None, bw, ladder: bool) -> str:
    """``<scenario>``, plus ``-<condition>`` (its name, with --conditions) and ``-<bw>hz``."""
    folder = _folder_name(name)
    if condition is not None:
        folder += "-" + safe_name(condition, "conditions name")
    if ladder:
        folder += f"-{bw:g}hz"
    return folder


def _plan(
    scenarios, *, controllers, samples, perturb, duration, gains, bandwidth, seed, lock,
    conditions=None, **robot,
):  # fmt: skip
    """(:func:`compare_plan`'s plan, the files each scenario's sweep reads)."""
    if isinstance(scenarios, str) or not scenarios:
        raise InputError("compare: give at least one scenario")
    if gains not in GAINS:
        raise InputError(f"--gains {gains!r}: must be one of {', '.join(GAINS)}")
    ladder = bandwidth_ladder(bandwidth)
    if len(ladder) > 1 and gains != "auto":
        raise InputError(
            "--bandwidth: a ladder of bandwidths needs --gains auto (the scenarios' own "
            "gains have no bandwidth to vary)"
        )
    conds = condition_list(conditions)
    # --conditions files are the working folder's (a scenario's own, its folder's)
    named = {c: load_conditions(c, Path.cwd()).name for c in conds if c is not None}
    locks = canonical_locks(lock)
    options = canonical_robot_options(robot.get("repair"), robot.get("package_dirs"))
    plan, folders, inputs = [], {}, []
    for spec in scenarios:
        sc = load_scenario(spec)
        # every scenario's robot: a joint it lacks is refused, named
        apply_robot_options(sc, {"lock": locks, **options})
        names = _controller_names(sc, controllers, gains)
        for bw in ladder:
            overrides, source, classes = _gains_for(sc, names, gains, bw)
            for cond in conds:
                params = resolve_params(
                    spec, samples=samples, perturb=perturb, controllers=names, seed=seed,
                    duration=duration, controller_params=overrides, lock=locks,
                    conditions=cond, **options,
                )  # fmt: skip
                folder = _item_folder(sc.name, named.get(cond), bw, len(ladder) > 1)
                if folder in folders:
                    raise InputError(
                        f"compare: scenarios '{folders[folder]}' and '{sc.name}' would share "
                        f"the folder {folder}/ (rename one)"
                    )
                folders[folder] = sc.name
                item = _plan_item(sc, spec, folder, params, names, source, classes)
                item["condition"] = named[cond] if cond else sc.load_conditions().name
                item["bandwidth_hz"] = bw if gains == "auto" else None
                item["title"] = _title(sc.name, item, conditions is not None, len(ladder) > 1)
                plan.append(item)
        # the files the scenario's sweeps read: the same for each of its blocks
        inputs.append(scenario_inputs(sc, spec, {n: c for n, (_, c) in classes.items()}))
    return plan, inputs


def _plan_item(sc, spec, folder, params, names, source, classes) -> dict:
    labels = dict(zip(names, params["controllers"]))
    return {
        "scenario": sc.name,
        "spec": str(spec),
        "folder": folder,
        "params": params,
        "gains": {labels[n]: source[n] for n in names},
        "specs": {labels[n]: classes[n][0] for n in names},
        "model_based": {
            labels[n]: bool(getattr(classes[n][1], "model_based", False)) for n in names
        },
    }


def _title(name: str, item: Mapping, by_condition: bool, ladder: bool) -> str:
    """The block's name in tables and figures: the scenario, its condition, its bandwidth."""
    parts = [name]
    if by_condition:
        parts.append(item["condition"])
    if ladder:
        parts.append(f"{item['bandwidth_hz']:g} Hz")
    return " / ".join(parts)


def _meta(samples, seed, gains, ladder, conditions, lock) -> dict:
    """What the leaderboard's files say of the whole compare."""
    meta = {
        "samples": int(samples),
        "seed": int(seed),
        "gains": gains,
        # one bandwidth: the number (as before the ladder existed); a ladder: the list
        "bandwidth_hz": ladder[0] if len(ladder) == 1 else ladder,
    }
    if conditions is not None:  # only then: the files of a compare without it are unchanged
        meta["conditions"] = condition_list(conditions)
    locks = canonical_locks(lock)
    if locks:  # only then: the files of a compare without --lock are unchanged
        meta["lock"] = locks
    return meta


def _targets(out: Path, plan, inputs, doc) -> Targets:
    """Everything the compare reads and writes, for one check before any work."""
    targets = Targets()
    for files in inputs:
        for what, path in files:
            targets.read(what, path)
    for name in (*REPORT_FILES, COMPARE_LOCK):
        targets.write(name, out / name)
    for item in plan:
        folder = check_output_dir(out / item["folder"], f"the folder of '{item['scenario']}'")
        targets.own(f"the sweep folder of '{item['scenario']}'", folder)
        for name in (MANIFEST, SAMPLES, LOCK, *SWEEP_REPORTS):
            targets.write(f"{item['folder']}/{name}", folder / name)
    if doc is not None:
        targets.write("--doc", doc)
        for name in (*FIGURES, *LADDER_FIGURES):
            targets.write("--doc's figure", Path(doc).parent / "img" / f"{Path(doc).stem}_{name}")
    return targets


def compare(
    scenarios: Sequence[str],
    out,
    *,
    controllers: Sequence[str] | None = None,
    samples: int = 20,
    perturb: Mapping | None = None,
    duration: float | None = None,
    gains: str = "scenario",
    bandwidth=DEFAULT_BANDWIDTH_HZ,
    seed: int = 0,
    workers: int | None = None,
    scheduler=None,
    progress: bool | None = None,
    figures: bool = True,
    doc=None,
    lock=None,
    repair=None,
    package_dirs=None,
    conditions=None,
) -> dict:
    """Run every controller on every scenario over ``samples`` perturbed plants.

    Parameters
    ----------
    scenarios : sequence of str
        Bundled scenario names or scenario TOML files.
    out : path
        The comparison folder; ``out/<scenario>/`` is each scenario's sweep.
    controllers : sequence of str, optional
        Scenario labels or controller specs (default: each scenario's labels,
        then every registered controller that has a gain rule, on the rule's
        gains; with ``gains="auto"`` every controller that has a gain rule).
    samples : int
        Perturbed plants N per scenario.
    perturb : mapping, optional
        Fractions per quantity (default: each scenario's ``[perturbation]``).
    duration : float, optional
        Simulated time per run [s] (default: each scenario's).
    gains : {"scenario", "auto"}
        The scenario's tables, or :func:`~fsmc_pin.analysis.gains.suggest_gains`.
    bandwidth : float or sequence of float
        The rule's closed-loop bandwidth [Hz] (``gains="auto"``); several (a
        ladder, e.g. ``[1, 2, 4, 8]`` or ``"1,2,4,8"``) run every controller
        at each, all families matched by one omega (docs/tuning.md), in
        folders ``<scenario>-<bw>hz``; the leaderboard then ranks within
        each bandwidth and draws the Pareto figures.
    conditions : sequence of str, optional
        Run every scenario under each of these sensing and actuation
        conditions (presets or conditions files, ``"ideal,lab,field"``), in
        folders ``<scenario>-<condition>``; default: each scenario's own.
    seed : int
        Master seed of the plants (sample ``i`` of every scenario: ``(seed, i)``).
    workers, scheduler
        Local pool size, or a Dask scheduler address (not both).
    progress : bool, optional
        Progress of each sweep (default: on a terminal only).
    figures : bool
        Write the PNG figures (the leaderboard's and each sweep folder's).
    doc : path, optional
        Also write the leaderboard as this Markdown report, its figures
        copied beside it as ``img/<doc stem>_*.png``.
    lock : sequence of str or mapping, optional
        Joints to lock on every scenario's robot, on top of its
        ``robot.locked_joints`` (``"JOINT"`` or ``"JOINT=VALUE"`` items, or
        joint -> position [rad or m] or None;
        :func:`~fsmc_pin.studies.sweep.params.canonical_locks`). Part of each
        scenario's sweep parameters; a joint a scenario's robot lacks is
        refused, naming the scenario and the joint.
    repair, package_dirs : sequence of str, optional
        Repairs (``--repair``) and package folders (``--package-dir``) added
        to every scenario's ``[robot]``; part of each sweep's parameters
        (:func:`~fsmc_pin.studies.sweep.params.canonical_robot_options`).

    Returns
    -------
    dict
        ``{"rows": [...], "scenarios": [...], "samples": N, ...}``, what
        ``leaderboard.json`` holds under ``rows``.

    Raises
    ------
    FsmcError
        On any bad input, before any folder is written.
    """
    if scheduler is not None and workers is not None:
        raise InputError("give either --workers or --scheduler, not both")
    ladder = bandwidth_ladder(bandwidth)
    if scheduler is not None and isinstance(scheduler, str):
        check_scheduler(scheduler)
    out = check_output_dir(out)
    if doc is not None:
        doc = check_output_file(doc, "--doc")
        check_output_dir(Path(doc).parent / "img", "--doc")
    plan, inputs = _plan(
        scenarios,
        controllers=controllers,
        samples=samples,
        perturb=perturb,
        duration=duration,
        gains=gains,
        bandwidth=bandwidth,
        seed=seed,
        lock=lock,
        repair=repair,
        package_dirs=package_dirs,
        conditions=conditions,
    )
    # Every output against every input and every other output, then every
    # scenario's folder against its sweep: all refusals come before the first sample.
    _targets(out, plan, inputs, doc).check()
    for item in plan:
        check_store(out / item["folder"], item["params"])
    folder_lock = FolderLock(
        out, COMPARE_LOCK, f"--out {out}: another compare is writing to this folder"
    )
    started = False
    try:
        for item in plan:  # again under the lock: a compare may have finished meanwhile
            check_store(out / item["folder"], item["params"])
        started = True
        # the conditions are read now, with the plan, not after hours of sweeps
        meta = _meta(samples, seed, gains, ladder, conditions, lock)
        for item in plan:
            run_sweep(
                item["params"],
                out / item["folder"],
                workers=workers,
                scheduler=scheduler,
                progress=progress,
                figures=figures,
            )
        return write_leaderboard(out, plan, meta, figures=figures, doc=doc)
    finally:
        folder_lock.release(undo=not started)
