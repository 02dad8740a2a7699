"""What a sweep reads, checked and fingerprinted before its folder is touched.

:func:`check_buildable` builds every piece a sample needs (the nominal
robot, each controller, the reference, the simulation options, one
perturbed plant) once, so that a bad gain, a bad reference or a bad
perturbation is refused before the manifest is written.
:func:`input_fingerprints` hashes every input a sample depends on besides
the command line: the URDF file, the mesh files it references, the resolved
robot model, and the files of controllers loaded by path. The sweep's
parameters carry them (``params["inputs"]``), so an edited input is refused
on resume like a changed command, naming what changed.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..control.registry import resolve_controller
from ..errors import FsmcError, ScenarioError
from ..sim.recording import check_run_memory
from ..sim.trajectories import check_limits

__all__ = ["check_buildable", "input_fingerprints", "mesh_files", "robot_fingerprint"]


def check_buildable(sc, labels: Sequence[str], duration: float | None, perturb: Mapping, seed: int):
    """Build once everything a sample of the sweep builds; returns the nominal robot.

    Parameters
    ----------
    sc : Scenario
        The loaded scenario (with any extra controllers added).
    labels : sequence of str
        The controllers the sweep runs.
    duration : float or None
        Simulated time per run [s] (None: the scenario's).
    perturb : mapping
        Fractions of :meth:`~fsmc_pin.model.robot.Robot.perturbed`.
    seed : int
        A plant seed to draw one perturbed plant with.

    Raises
    ------
    ScenarioError or InputError
        Naming the scenario and the controller or key at fault.
    """
    nominal = sc.nominal_robot()
    try:
        options = sc.simulate_options(nominal.nv)
        n_steps = round((duration or sc.duration) / float(sc.simulation["dt"]))
        for label in labels:
            controller = sc.make_controller(label, nominal)  # a bad gain fails here, named
            # A run that cannot fit is refused now, before the (long) limit check.
            check_run_memory(controller, n_steps, options["record_every"], nominal.nv)
        reference = sc.make_reference()
        check_limits(reference, nominal, duration or sc.duration, dt=float(sc.simulation["dt"]))
        nominal.perturbed(**dict(perturb), seed=int(seed))
    except ScenarioError:
        raise
    except FsmcError as exc:
        raise ScenarioError(f"{sc.source}: {exc}") from None
    return nominal


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _resolve_mesh(uri: str, urdf: Path, package_dirs: Sequence[str]) -> Path | None:
    """The file a mesh ``filename`` of ``urdf`` names (None: not found)."""
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for base in package_dirs:
            cand = Path(base) / rest
            if cand.is_file():
                return cand
        pkg, _, sub = rest.partition("/")
        for base in package_dirs:  # a package folder given itself
            cand = Path(base) / sub
            if Path(base).name == pkg and cand.is_file():
                return cand
        return None
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    cand = Path(uri) if os.path.isabs(uri) else urdf.parent / uri
    return cand if cand.is_file() else None


def mesh_files(urdf: Path, package_dirs: Sequence[str]) -> list[tuple[str, Path | None]]:
    """The mesh URIs ``urdf`` references, each with the file it resolves to (or None)."""
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError):
        return []  # the robot loaded, so this does not happen; nothing to add
    uris = sorted({m.get("filename") for m in root.iter("mesh") if m.get("filename")})
    return [(uri, _resolve_mesh(uri, Path(urdf), package_dirs)) for uri in uris]


def _round(values) -> list:
    """Floats to 12 significant digits, so that the last bits of a parse do not count."""
    return [float(f"{x:.12g}") for x in np.asarray(values, dtype=float).ravel()]


def robot_fingerprint(robot) -> str:
    """SHA-256 of what the simulation uses of ``robot``: every body, joint, limit, friction."""
    model = robot.model
    parts = {
        "joints": [
            [name, j.shortname(), _round(model.jointPlacements[k].homogeneous)]
            for k, (name, j) in enumerate(zip(model.names, model.joints))
        ],
        "inertias": [
            [_round([I.mass]), _round(I.lever), _round(I.inertia)] for I in model.inertias
        ],
        "limits": [
            _round(model.lowerPositionLimit),
            _round(model.upperPositionLimit),
            _round(model.velocityLimit),
            _round(model.effortLimit),
        ],
        "friction": [
            _round(robot.viscous),
            _round(robot.coulomb),
            _round([robot.coulomb_velocity_scale]),
        ],
        "gravity": _round(model.gravity.linear),
        "locked": {k: None if v is None else float(v) for k, v in robot.locked_joints.items()},
    }
    return _sha(repr(parts).encode())


def input_fingerprints(sc, labels: Sequence[str], nominal) -> dict:
    """The fingerprints of the files and the model a sweep's samples depend on (JSON-ready).

    Keys: ``urdf`` (file name and SHA-256), ``meshes`` (count and one SHA-256
    over every referenced mesh's URI and content; a missing mesh counts as
    missing), ``robot`` (:func:`robot_fingerprint`) and ``controller_files``
    (label -> file name and SHA-256, for controllers loaded by path).
    """
    urdf = Path(nominal.urdf_path)
    meshes = hashlib.sha256()
    found = mesh_files(urdf, nominal.package_dirs)
    for uri, path in found:
        meshes.update(uri.encode() + b"\0")
        meshes.update(_sha(path.read_bytes()).encode() if path is not None else b"missing")
    files = {}
    for label in labels:
        entry = sc.controllers[label]
        info = resolve_controller(entry["controller"], base_dir=entry.get("base_dir", sc.base_dir))
        if info.origin == "path":
            src = Path(info.source)
            files[label] = {"file": src.name, "sha256": _sha(src.read_bytes())}
    return {
        "urdf": {"file": urdf.name, "sha256": _sha(urdf.read_bytes())},
        "meshes": {"files": len(found), "sha256": meshes.hexdigest()},
        "robot": {"name": nominal.name, "sha256": robot_fingerprint(nominal)},
        "controller_files": files,
    }
