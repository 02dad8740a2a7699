"""From a URDF file to a Pinocchio model: joint friction, locked joints, quiet parsing.

The file is first checked by :func:`~fsmc_pin.model.urdf_checks.validate_urdf`
(every numeric attribute, the tree), so that a fault gives one line naming
the file, the link or joint and the attribute. Pinocchio ignores
``<dynamics damping=... friction=...>`` in its dynamics algorithms;
:func:`urdf_joint_dynamics` reads those tags and :func:`joint_friction` lays
them out in velocity order. urdfdom, Pinocchio's URDF parser, prints its own
diagnostics on the C-level stderr; :func:`native_output_captured` catches
them so that they are folded into the one error line, never printed.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import numbers
import os
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from .. import limits
from ..errors import InputError, RobotModelError
from ..files import check_regular_file
from .urdf_checks import UrdfInfo, validate_urdf

__all__ = [
    "FRICTION_UNITS",
    "build_model",
    "build_reduced",
    "check_friction",
    "check_urdf_friction",
    "check_locks",
    "check_mass_matrix",
    "joint_friction",
    "lock_configuration",
    "locked_joint_map",
    "mimic_locks",
    "native_output_captured",
    "reduced_model",
    "urdf_joint_dynamics",
    "validate_urdf",
]


# ---------------------------------------------------------------------------
# urdfdom's own output (C-level stdout and stderr)
# ---------------------------------------------------------------------------


def _flush_c_streams() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no C library to flush
        pass


@contextlib.contextmanager
def native_output_captured() -> Iterator[list[str]]:
    """Redirect file descriptors 1 and 2 to an anonymous temporary file.

    Yields a list that, on exit, holds the non-empty lines written to either
    descriptor meanwhile (by C or C++ code such as urdfdom). Nothing of it
    reaches the terminal; Python's own ``sys.stdout`` / ``sys.stderr``
    buffers are flushed first so that their text is not captured.
    """
    lines: list[str] = []
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with tempfile.TemporaryFile(mode="w+b") as sink:
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield lines
        finally:
            _flush_c_streams()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            text = sink.read().decode("utf-8", "replace")
            lines += [ln.strip() for ln in text.splitlines() if ln.strip()]


def _native_summary(lines: Sequence[str]) -> str:
    """urdfdom's diagnostics in one clause: its error lines, joined."""
    errors = [ln for ln in lines if ln.lower().startswith("error")] or list(lines)
    text = "; ".join(" ".join(ln.split()) for ln in errors[:3])
    return text[:300]


# ---------------------------------------------------------------------------
# Joint friction (<dynamics damping friction>)
# ---------------------------------------------------------------------------


def urdf_joint_dynamics(info: UrdfInfo | Path) -> dict[str, tuple[float, float]]:
    """(damping, friction) of every joint [N m s/rad or N s/m, N m or N].

    Parameters
    ----------
    info : UrdfInfo or Path
        A validated file, or a path to validate.
    """
    if not isinstance(info, UrdfInfo):
        info = validate_urdf(check_regular_file(info, "URDF file", error=RobotModelError))
    return {name: (j.damping, j.friction) for name, j in info.joints.items()}


#: The units of the two friction coefficients, for messages.
FRICTION_UNITS = {"viscous": "N m s/rad or N s/m", "coulomb": "N m or N"}


def check_friction(values: np.ndarray, what: str, unit: str) -> None:
    """Refuse a friction coefficient above :data:`fsmc_pin.limits.MAX_FRICTION`."""
    if np.any(values > limits.MAX_FRICTION):
        worst = float(np.max(values))
        raise InputError(
            f"{what}: {worst:.4g} must be at most {limits.MAX_FRICTION:g} [{unit}] "
            "(limits.MAX_FRICTION)"
        )


def check_urdf_friction(dynamics: Mapping[str, tuple[float, float]], path) -> None:
    """Refuse a ``<dynamics damping friction>`` above :data:`fsmc_pin.limits.MAX_FRICTION`."""
    for jname, (damping, friction) in dynamics.items():
        for attr, value in (("damping", damping), ("friction", friction)):
            if value > limits.MAX_FRICTION:
                raise RobotModelError(
                    f"{path}: joint '{jname}': <dynamics {attr}=\"{value:.4g}\">: must be at most "
                    f"{limits.MAX_FRICTION:g} (limits.MAX_FRICTION)"
                )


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


def build_model(path: Path, xml: str | None = None) -> pin.Model:
    """The full Pinocchio model of a (validated) URDF; urdfdom's output is folded in.

    ``xml``, when given, is the (repaired) text of the file at ``path``,
    which then only names it in messages.

    Raises
    ------
    RobotModelError
        If Pinocchio cannot build the model: one line with its message and
        urdfdom's, which are never printed.
    """
    if xml is None:
        # The file may have been replaced since it was validated (a reload): never open a FIFO.
        check_regular_file(path, "URDF file", error=RobotModelError)
    error = None
    with native_output_captured() as noise:
        try:
            model = pin.buildModelFromUrdf(str(path)) if xml is None else pin.buildModelFromXML(xml)
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError/std::exception
            error = " ".join(str(exc).split())
    if error is not None:
        extra = _native_summary(noise)
        raise RobotModelError(
            f"{path}: Pinocchio cannot build a model ({error}"
            + (f"; urdfdom: {extra}" if extra else "")
            + ")"
        )
    return model


def _lock_item(text: str) -> tuple[str, float | None]:
    """``(name, position or None)`` of ``"name"`` or ``"name=position"`` [rad or m]."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not name:
        raise RobotModelError(f"locked joint {text!r}: no joint name (NAME or NAME=POSITION)")
    if not sep:
        return name, None
    try:
        return name, float(value)
    except ValueError:
        raise RobotModelError(
            f"locked joint {text!r}: position '{value.strip()}' is not a number [rad or m]"
        ) from None


def mimic_locks(info: UrdfInfo, locked: Mapping[str, float | None]) -> dict[str, float | None]:
    """``locked`` with every ``<mimic>`` follower of a locked joint at its leader's value.

    A follower's position is ``multiplier * leader + offset``: it is locked
    there when its leader is (a leader locked without a position is at 0).

    Raises
    ------
    RobotModelError
        If a follower is locked at another position than the one its leader
        gives it, naming both joints and both positions.
    """
    out = dict(locked)
    for name, j in info.joints.items():
        if j.mimic is None or j.type == "fixed" or j.mimic not in locked:
            continue
        lead = locked[j.mimic] or 0.0
        value = j.mimic_multiplier * lead + j.mimic_offset
        given = locked.get(name)
        if given is not None and abs(given - value) > 1e-9 * max(1.0, abs(value)):
            raise RobotModelError(
                f"{info.path}: joint '{name}' mimics '{j.mimic}' ({name} = "
                f"{j.mimic_multiplier:g} {j.mimic} + {j.mimic_offset:g}, <mimic>): locked at "
                f"{given:g}, but '{j.mimic}' at {lead:g} puts it at {value:g}; lock only "
                f"'{j.mimic}' and it follows"
            )
        out[name] = value
    return out


def locked_joint_map(
    locked_joints: str | Sequence[str] | Mapping[str, float | None],
) -> dict[str, float | None]:
    """``{joint: position [rad or m] or None (neutral)}`` from a name, names or a mapping.

    A name may carry its position: ``"panda_finger_joint1=0.02"``.

    Raises
    ------
    RobotModelError
        If a joint is named twice, or a position is not a finite number.
    """
    if isinstance(locked_joints, Mapping):
        items = list(locked_joints.items())
    else:
        if isinstance(locked_joints, str):
            locked_joints = [locked_joints]
        items = [_lock_item(str(item)) for item in locked_joints]
    out: dict[str, float | None] = {}
    for name, value in items:
        name = str(name)
        if name in out:
            raise RobotModelError(f"locked joint '{name}' is locked twice")
        if value is not None:
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise RobotModelError(
                    f"locked joint '{name}': position {value!r} is not a number [rad or m]"
                )
            if not math.isfinite(value):
                raise RobotModelError(
                    f"locked joint '{name}': position {value} is not finite [rad or m]"
                )
            value = float(value)
        out[name] = value
    return out


def check_locks(info: UrdfInfo, locked: Mapping[str, float | None]) -> dict:
    """The locks with the ``<mimic>`` followers added (:func:`mimic_locks`), checked.

    Refuses locks the model cannot honour, and ``<mimic>`` joints left free.

    Parameters
    ----------
    info : UrdfInfo
        The validated file.
    locked : mapping
        From :func:`locked_joint_map`.

    Raises
    ------
    RobotModelError
        If a locked joint does not exist or is fixed, its position lies
        outside its ``<limit>`` [rad or m], or a mimic joint (or the joint it
        mimics) is not locked: fsmc_pin cannot simulate the coupling.
    """
    path, joints = info.path, info.joints
    moving = [n for n, j in joints.items() if j.type != "fixed"]
    given = dict(locked)
    locked = mimic_locks(info, locked)

    def follows(name):  # checked last: a leader out of its limits is named as given
        return name in joints and joints[name].mimic in given

    for name in sorted(locked, key=follows):
        value = locked[name]
        j = joints.get(name)
        if j is None:
            raise RobotModelError(
                f"{path}: locked joint '{name}' does not exist (moving joints: "
                + ", ".join(moving)
                + ")"
            )
        if j.type == "fixed":
            raise RobotModelError(
                f"{path}: locked joint '{name}' is a fixed joint: only moving joints "
                f"can be locked ({', '.join(moving)})"
            )
        pos = 0.0 if value is None else value
        if j.lower is not None and not (j.lower <= pos <= j.upper):
            led = f" (it mimics '{j.mimic}')" if j.mimic in given else ""
            raise RobotModelError(
                f"{path}: locked joint '{name}' at {pos:g}{led} is outside its limits "
                f"[{j.lower:g}, {j.upper:g}] (<limit lower upper>)"
            )
    for name, j in joints.items():
        if j.mimic is None or j.type == "fixed":
            continue
        if name not in locked or j.mimic not in locked:
            raise RobotModelError(
                f"{path}: joint '{name}' mimics joint '{j.mimic}' (<mimic>), a coupling "
                f"fsmc_pin cannot simulate: lock '{j.mimic}' (--lock {j.mimic}[=POSITION]); "
                f"'{name}' follows it"
            )
    return locked


def lock_configuration(full: pin.Model, locked: Mapping[str, float | None]) -> np.ndarray:
    """Neutral configuration of ``full`` with the locked joints at their given positions.

    A continuous joint (cos, sin in q) is set at the given angle [rad].
    """
    q = pin.neutral(full)
    for name, value in locked.items():
        jm = full.joints[full.getJointId(name)]
        if value is None:
            continue
        if jm.nq == 1:
            q[jm.idx_q] = float(value)
        elif jm.nq == 2 and jm.nv == 1:
            q[jm.idx_q : jm.idx_q + 2] = (math.cos(value), math.sin(value))
    return q


def build_reduced(full: pin.Model, locked: Mapping[str, float | None], geometry_models=None):
    """``pin.buildReducedModel`` of ``full`` without the ``locked`` joints (at their positions).

    Pinocchio refuses to reduce a model in which a joint and a link share a
    name ("Several frames match the filter", Pinocchio issue #2313), which
    URDFs do (a joint ``gripper`` moving a link ``gripper``). Such links'
    frames are renamed for the reduction and named back after it, so the
    reduced model has the same names as the file. With ``geometry_models``
    (a list), returns ``(model, geometry models)`` as Pinocchio does.
    """
    joints = set(full.names)
    clashes = [
        i for i, f in enumerate(full.frames) if f.type != pin.FrameType.JOINT and f.name in joints
    ]
    saved = {}
    if clashes:
        full = full.copy()
        for i in clashes:
            saved[f"{full.frames[i].name}\x00link"] = full.frames[i].name
            full.frames[i].name = f"{full.frames[i].name}\x00link"
    ids = [full.getJointId(n) for n in locked]
    q = lock_configuration(full, locked)
    if geometry_models is None:
        out = model = pin.buildReducedModel(full, ids, q)
    else:
        out = pin.buildReducedModel(full, list(geometry_models), ids, q)
        model = out[0]
    for frame in model.frames:
        if frame.name in saved:
            frame.name = saved[frame.name]
    return out


def reduced_model(full: pin.Model, locked: Mapping[str, float | None], path: Path) -> pin.Model:
    """``full`` without the locked joints (``full`` itself when none is locked).

    Raises
    ------
    RobotModelError
        If a locked joint is not a joint of ``full`` or no movable joint is left.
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
        model = build_reduced(full, locked)
    if model.nv == 0:
        raise RobotModelError(f"{path}: no movable joint")
    return model


def check_mass_matrix(robot, path: Path) -> None:
    """Raise if some joint of ``robot`` (a Robot) moves nothing massive (M(q) singular).

    M(q) [kg m^2 or kg] is evaluated at the neutral pose and 3 seeded random poses.
    """
    rng = np.random.default_rng(0)
    configs = [robot.neutral()] + [robot.random_configuration(rng) for _ in range(3)]
    for q in configs:
        M = robot.mass_matrix(q)
        scale = max(1.0, float(np.max(np.abs(np.diag(M)))))
        diag = np.diag(M)
        k = int(np.argmin(diag))
        if diag[k] <= 1e-12 * scale:
            model = robot.model
            jid = model.getJointId(robot.joint_names[k])
            carried = sum(model.inertias[j].mass for j in model.subtrees[jid])
            why = (
                f"the {carried:.3g} kg it carries lie on its axis with no inertia (point "
                "masses); repair bound_inertia=KG_M2 gives them one"
                if carried > 0
                else "give its links a mass, or repair inertia_from_geometry (from their "
                "geometry) or bound_mass=KG with bound_inertia=KG_M2"
            )
            raise RobotModelError(
                f"{path}: joint '{robot.joint_names[k]}' moves nothing massive "
                f"(M[{k},{k}] = {diag[k]:.3g}): M(q) is singular; {why}"
            )
        eig = np.linalg.eigvalsh(M)
        if eig[0] <= 1e-12 * scale:
            raise RobotModelError(
                f"{path}: M(q) is singular (smallest eigenvalue {eig[0]:.3g}); "
                f"joint '{robot.joint_names[k]}' has the smallest inertia; repair "
                "bound_inertia=KG_M2 or inertia_from_geometry may make it regular"
            )
