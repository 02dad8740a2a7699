"""From a URDF file to a Pinocchio model: validation, joint friction, locked joints.

The file is checked with the standard XML parser before Pinocchio sees it,
so that a fault gives a one-line message naming the file and the element.
Pinocchio ignores ``<dynamics damping=... friction=...>`` in its dynamics
algorithms; :func:`urdf_joint_dynamics` reads those tags and
:func:`joint_friction` lays them out in velocity order.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError

__all__ = [
    "build_model",
    "joint_friction",
    "lock_configuration",
    "locked_joint_map",
    "reduced_model",
    "urdf_joint_dynamics",
    "validate_urdf",
]


# ---------------------------------------------------------------------------
# Validation (before Pinocchio sees the file, for one-line messages)
# ---------------------------------------------------------------------------


def validate_urdf(path: Path) -> ET.Element:
    """Parse the URDF and reject what fsmc_pin cannot model; return the root element.

    Raises
    ------
    RobotModelError
        On malformed XML, a root other than ``<robot>``, a floating or planar
        joint, a negative or non-finite mass [kg], or an inertia [kg m^2]
        that is not finite and positive semi-definite.
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotModelError(f"{path}: malformed XML ({exc})") from None
    except OSError as exc:
        raise RobotModelError(f"{path}: cannot be read ({exc.strerror})") from None
    if root.tag != "robot":
        raise RobotModelError(f"{path}: the root element is <{root.tag}>, not <robot>")
    for joint in root.iter("joint"):
        if joint.get("type") in ("floating", "planar"):
            raise RobotModelError(
                f"{path}: joint '{joint.get('name')}' is {joint.get('type')}: "
                "fsmc_pin controls fixed-base arms only"
            )
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el = inertial.find("mass")
        if mass_el is not None:
            _check_mass(path, link.get("name"), mass_el)
        inertia_el = inertial.find("inertia")
        if inertia_el is not None:
            _check_inertia(path, link.get("name"), inertia_el)
    return root


def _check_mass(path: Path, name: str | None, mass_el: ET.Element) -> None:
    try:
        mass = float(mass_el.get("value", "nan"))
    except ValueError:
        mass = math.nan
    if not math.isfinite(mass) or mass < 0:
        raise RobotModelError(
            f"{path}: link '{name}' has mass {mass_el.get('value')}, "
            "which is not a finite number >= 0"
        )


def _check_inertia(path: Path, name: str | None, inertia_el: ET.Element) -> None:
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    try:
        v = {k: float(inertia_el.get(k, "0")) for k in keys}
    except ValueError:
        raise RobotModelError(f"{path}: link '{name}' has a non-numeric <inertia> entry") from None
    mat = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    if not np.all(np.isfinite(mat)):
        raise RobotModelError(f"{path}: link '{name}' has a non-finite inertia")
    eig = np.linalg.eigvalsh(mat)
    if eig[0] < -1e-9 * max(1.0, abs(eig[-1])):
        raise RobotModelError(
            f"{path}: link '{name}' has an inertia that is not positive "
            f"semi-definite (smallest eigenvalue {eig[0]:.3g} kg m^2)"
        )


# ---------------------------------------------------------------------------
# Joint friction (<dynamics damping friction>)
# ---------------------------------------------------------------------------


def urdf_joint_dynamics(path: Path) -> dict[str, tuple[float, float]]:
    """(damping, friction) of every joint, read with yourdfpy.

    Raises
    ------
    RobotModelError
        If yourdfpy cannot load the file, or a coefficient is negative or not
        finite.
    """
    # Deferred: yourdfpy pulls in trimesh and takes longer to import than the
    # rest of fsmc_pin, so `import fsmc_pin` stays quick until a URDF is loaded.
    import yourdfpy

    # yourdfpy logs a warning for every mesh it cannot find; meshes are
    # irrelevant here.
    logging.getLogger("yourdfpy").setLevel(logging.ERROR)
    try:
        urdf = yourdfpy.URDF.load(
            str(path),
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # yourdfpy raises many kinds; report one line
        raise RobotModelError(f"{path}: not a valid URDF ({exc})") from None
    out = {}
    for name, joint in urdf.joint_map.items():
        dyn = joint.dynamics
        damping = float(dyn.damping) if dyn is not None and dyn.damping is not None else 0.0
        friction = float(dyn.friction) if dyn is not None and dyn.friction is not None else 0.0
        if damping < 0 or friction < 0 or not (math.isfinite(damping) and math.isfinite(friction)):
            raise RobotModelError(
                f"{path}: joint '{name}' has <dynamics damping={damping} friction={friction}>: "
                "both must be finite and >= 0"
            )
        out[name] = (damping, friction)
    return out


def joint_friction(
    model: pin.Model, dynamics: Mapping[str, tuple[float, float]]
) -> tuple[np.ndarray, np.ndarray]:
    """(viscous F_v, Coulomb F_c) in velocity order, shape (nv,) each.

    Joints missing from ``dynamics`` get no friction; units are those of the
    URDF tags (N m s/rad or N s/m, and N m or N).
    """
    viscous = np.zeros(model.nv)
    coulomb = np.zeros(model.nv)
    for jid in range(1, model.njoints):
        jname = model.names[jid]
        jm = model.joints[jid]
        damping, friction = dynamics.get(jname, (0.0, 0.0))
        viscous[jm.idx_v : jm.idx_v + jm.nv] = damping
        coulomb[jm.idx_v : jm.idx_v + jm.nv] = friction
    return viscous, coulomb


# ---------------------------------------------------------------------------
# The Pinocchio model, with locked joints removed
# ---------------------------------------------------------------------------


def build_model(path: Path) -> pin.Model:
    """The full Pinocchio model of a (validated) URDF."""
    try:
        return pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError/std::exception
        raise RobotModelError(f"{path}: Pinocchio cannot build a model ({exc})") from None


def locked_joint_map(
    locked_joints: str | Sequence[str] | Mapping[str, float],
) -> dict[str, float | None]:
    """``{joint: position [rad or m] or None (neutral)}`` from a name, names or a mapping."""
    if isinstance(locked_joints, Mapping):
        return {str(k): (None if v is None else float(v)) for k, v in locked_joints.items()}
    if isinstance(locked_joints, str):
        locked_joints = [locked_joints]
    return {str(k): None for k in locked_joints}


def lock_configuration(full: pin.Model, locked: Mapping[str, float | None]) -> np.ndarray:
    """Neutral configuration of ``full`` with the locked joints at their given positions."""
    q = pin.neutral(full)
    for name, value in locked.items():
        jm = full.joints[full.getJointId(name)]
        if value is not None and jm.nq == 1:
            q[jm.idx_q] = float(value)
    return q


def reduced_model(full: pin.Model, locked: Mapping[str, float | None], path: Path) -> pin.Model:
    """``full`` without the locked joints (``full`` itself when none is locked).

    Raises
    ------
    RobotModelError
        If a locked joint does not exist or no movable joint is left.
    """
    moving = [full.names[j] for j in range(1, full.njoints)]
    for jname in locked:
        if jname not in moving:
            raise RobotModelError(
                f"{path}: locked joint '{jname}' does not exist (moving joints: "
                + ", ".join(moving)
                + ")"
            )
    model = full
    if locked:
        ids = [full.getJointId(n) for n in locked]
        model = pin.buildReducedModel(full, ids, lock_configuration(full, locked))
    if model.nv == 0:
        raise RobotModelError(f"{path}: no movable joint")
    return model
