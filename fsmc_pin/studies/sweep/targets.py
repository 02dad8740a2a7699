"""The files a scenario's runs read: checked against a command's outputs before any work.

A command that writes files (``run``, ``sweep``, ``compare``) registers
these as its inputs in a :class:`fsmc_pin.targets.Targets`, so that no
output can be written over the scenario, the robot's URDF or meshes, or the
code of a controller it runs.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from pathlib import Path

from ...control.registry import resolve_controller
from ...targets import Targets
from ..scenarios import bundled_scenarios, load_scenario
from .inputs import mesh_files
from .params import apply_robot_options

__all__ = ["controller_classes", "scenario_inputs", "read_scenario_inputs", "sweep_targets"]


def controller_classes(sc, labels: Sequence[str]) -> dict[str, type]:
    """Label -> controller class, for ``labels`` of scenario ``sc``."""
    out = {}
    for label in labels:
        entry = sc.controllers[label]
        base = entry.get("base_dir", sc.base_dir)
        out[label] = resolve_controller(entry["controller"], base_dir=base).cls
    return out


def scenario_inputs(sc, spec, classes: Mapping[str, type], nominal=None) -> list[tuple[str, Path]]:
    """``(what, path)`` of every file that runs of ``classes`` on scenario ``sc`` read.

    Parameters
    ----------
    sc : Scenario
        The loaded scenario (with any extra controllers added).
    spec : str or path
        How the scenario was named (a bundled name reads no user file).
    classes : mapping
        Label -> class of the controllers that run (:func:`controller_classes`).
    nominal : Robot, optional
        The scenario's nominal robot, if already built.
    """
    out = []
    if str(spec) not in bundled_scenarios():
        out.append((f"scenario file of '{sc.name}'", Path(str(spec))))
    nominal = nominal if nominal is not None else sc.nominal_robot()
    out.append((f"URDF of '{sc.name}'", Path(nominal.urdf_path)))
    for _, path in mesh_files(Path(nominal.urdf_path), nominal.package_dirs):
        if path is not None:
            out.append((f"mesh of '{sc.name}'", path))
    for label, cls in classes.items():
        try:
            src = inspect.getsourcefile(cls)
        except TypeError:  # a class defined in no file (built in a session)
            src = None
        if src:
            out.append((f"code of controller '{label}'", Path(src)))
    return out


def read_scenario_inputs(targets: Targets, sc, spec, labels, nominal=None) -> Targets:
    """Register the inputs of runs of ``labels`` on ``sc`` in ``targets``; returns it."""
    for what, path in scenario_inputs(sc, spec, controller_classes(sc, labels), nominal):
        targets.read(what, path)
    return targets


def sweep_targets(params, out) -> Targets:
    """What a sweep of ``params`` into folder ``out`` reads and writes, for one check.

    The scenario is rebuilt as a sample's worker rebuilds it (its robot
    options applied, the controllers that are not labels of the scenario
    added under their labels).
    """
    from .report import REPORT_FILES
    from .store import LOCK, MANIFEST, SAMPLES

    sc = load_scenario(params["scenario"])
    apply_robot_options(sc, params)  # --lock, --repair, --package-dir, as the workers do
    for label, spec in params.get("extra_controllers", {}).items():
        sc.add_controller(spec, label=label)
    targets = read_scenario_inputs(Targets(), sc, params["scenario"], params["controllers"])
    out = Path(out)
    targets.own("--out", out)
    for name in (MANIFEST, SAMPLES, LOCK, *REPORT_FILES):
        targets.write("--out", out / name)
    return targets
