"""From a resolved URDF file to the parts of a Robot: checks, repairs, locks, the model.

:func:`~fsmc_pin.model.robot.load_robot` calls :func:`read_model` and then
:func:`plausibility_warnings`; this module holds the steps so that the
Robot class stays about the robot.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from .repairs import apply_repairs, parse_repairs
from .urdf import (
    build_model,
    check_locks,
    check_urdf_friction,
    joint_friction,
    locked_joint_map,
    reduced_model,
    urdf_joint_dynamics,
)
from .urdf_checks import read_urdf, urdf_text, validate_urdf

__all__ = [
    "ModelParts",
    "RobotModelWarning",
    "plausibility_warnings",
    "read_model",
]


class RobotModelWarning(UserWarning):
    """A robot file was repaired or tolerated, or some of its numbers look implausible."""


@dataclass
class ModelParts:
    """What :func:`read_model` gives :class:`~fsmc_pin.model.robot.Robot`."""

    model: pin.Model
    viscous: np.ndarray
    coulomb: np.ndarray
    locked: dict
    repairs: list[str]
    repair_report: list[str]
    urdf_xml: str | None


def read_model(
    path: Path,
    package_dirs: Sequence[str],
    locked_joints: Sequence[str] | Mapping[str, float],
    repairs: Sequence[str],
) -> ModelParts:
    """Check, repair (as asked), lock and build the model of the URDF at ``path``.

    Every repair that changed something and every tolerated oddity is one
    :class:`RobotModelWarning`.

    Raises
    ------
    RobotModelError
        One line naming the file and all its faults, each with the repair
        that fixes it where there is one.
    """
    chosen = parse_repairs(repairs)
    try:
        locked = locked_joint_map(locked_joints)
    except RobotModelError as exc:
        raise RobotModelError(f"{path}: {exc}") from None
    root, notes = read_urdf(path)
    report, trouble = apply_repairs(root, chosen, path, package_dirs)
    for line in notes + report:
        warnings.warn(line, RobotModelWarning, stacklevel=3)
    try:
        info = validate_urdf(path, root, locked=locked)
    except RobotModelError as exc:
        # A repair that could not do its work says why in the refusal (its one line).
        if not trouble:
            raise
        raise RobotModelError(f"{exc}; repair {'; '.join(trouble)}") from None
    xml = urdf_text(root) if report else None
    dynamics = urdf_joint_dynamics(info)
    locked = check_locks(info, locked)  # with <mimic> followers at their leader's value
    model = reduced_model(build_model(path, xml=xml), locked, path)
    check_urdf_friction(dynamics, path)
    viscous, coulomb = joint_friction(model, dynamics)
    return ModelParts(model, viscous, coulomb, locked, [r.spec for r in chosen], report, xml)


def plausibility_warnings(robot) -> list[str]:
    """Warn (:class:`RobotModelWarning`) about numbers of ``robot`` that look like unit slips.

    A body whose radius of gyration sqrt(I_max / m) is larger than the whole
    arm (the farthest joint or centre of mass from the base at the neutral
    pose, at least 0.1 m), or whose centre of mass lies farther from its
    joint than that, most often has its inertia in g mm^2 or its origin in
    millimetres. Returns the messages.
    """
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, robot.neutral())
    reach = max(
        [np.linalg.norm(data.oMi[j].translation) for j in range(1, model.njoints)]
        + [
            np.linalg.norm(data.oMi[j].act(model.inertias[j].lever))
            for j in range(1, model.njoints)
        ]
        + [0.1]
    )
    out = []
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if inertia.mass <= 0:
            continue
        moments = np.linalg.eigvalsh(inertia.inertia)
        gyration = float(np.sqrt(max(moments[-1], 0.0) / inertia.mass))
        offset = float(np.linalg.norm(inertia.lever))
        for what, value in (("radius of gyration", gyration), ("centre of mass offset", offset)):
            if value > reach:
                out.append(
                    f"{robot.urdf_path}: joint '{model.names[j]}': its body's {what} "
                    f"{value:.3g} m is larger than the whole arm ({reach:.3g} m): check the "
                    "units of its <inertial>"
                )
    for line in out:
        warnings.warn(line, RobotModelWarning, stacklevel=3)
    return out
