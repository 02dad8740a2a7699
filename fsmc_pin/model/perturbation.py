"""Model error: the per-body factors and inertia edits behind :meth:`Robot.perturbed`.

These work on a Pinocchio model and return a modified copy; the
:class:`~fsmc_pin.model.robot.Robot` methods wrap them (this module does not
import the Robot class, so that robot.py may import it without a cycle).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from .. import limits
from ..errors import InputError

__all__ = [
    "add_point_mass",
    "add_payload",
    "frame_on_body",
    "joint_factors",
    "link_to_joint",
    "scaled_bodies",
]


def link_to_joint(model: pin.Model) -> dict[str, str]:
    """``{link name: name of the moving joint whose body it belongs to}``."""
    out = {}
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY and frame.parentJoint > 0:
            out[frame.name] = model.names[frame.parentJoint]
    return out


def _short(p: np.ndarray) -> str:
    """The fractions ``p`` for a message, 4 significant digits each (``1e+308``)."""
    return "[" + ", ".join(f"{x:.4g}" for x in p) + "]"


def joint_factors(
    spec, what: str, rng, names: list[str], model: pin.Model, robot_name: str
) -> np.ndarray:
    """Per-joint factors 1 + p (rng None) or U(1-|p|, 1+|p|) (seeded).

    Parameters
    ----------
    spec : None, float, sequence or mapping
        Relative changes p (dimensionless): one for all, one per joint, or
        ``{joint_or_link_name: p}`` (others 0).
    what : str
        What is scaled, for error messages.
    rng : numpy.random.Generator or None
        Draws the factors when given.
    names : list of str
        The moving joints, in body order.
    model : pinocchio.Model
        Where link names are looked up.
    robot_name : str
        For error messages.
    """
    n = len(names)
    if spec is None:
        return np.ones(n)
    if isinstance(spec, Mapping):
        p = np.zeros(n)
        links = link_to_joint(model)
        for key, val in spec.items():
            jname = key if key in names else links.get(key)
            if jname is None:
                raise InputError(
                    f"{what}: '{key}' is neither a joint nor a link of '{robot_name}' "
                    f"(joints: {', '.join(names)})"
                )
            if isinstance(val, bool) or not isinstance(val, (int, float, np.floating)):
                raise InputError(f"{what}: '{key}': {val!r} is not a number")
            p[names.index(jname)] = float(val)
    else:
        p = _fractions(spec, what, n, robot_name)
    if not np.all(np.isfinite(p)) or np.any(p <= -1):
        raise InputError(f"{what}: fractions must be finite and > -1, got {_short(p)}")
    if np.any(np.abs(p) > limits.MAX_PERTURBATION):
        raise InputError(
            f"{what}: fractions must be at most {limits.MAX_PERTURBATION:g} in magnitude "
            f"(limits.MAX_PERTURBATION), got {_short(p)}"
        )
    if rng is None:
        return 1.0 + p
    if np.any(np.abs(p) >= 1):
        raise InputError(
            f"{what}: with a seed, fractions must lie in (-1, 1) so that every drawn "
            f"factor 1 + U(-|p|, |p|) stays > 0, got {_short(p)}"
        )
    return 1.0 + rng.uniform(-np.abs(p), np.abs(p))


def _fractions(spec, what: str, n: int, robot_name: str) -> np.ndarray:
    """``spec`` (one number or one per joint) as n fractions; refuses booleans and strings."""
    items = spec if isinstance(spec, (list, tuple, np.ndarray)) else [spec]
    if any(isinstance(x, (bool, np.bool_, str)) for x in items):
        raise InputError(f"{what}: {spec!r} is not a number or a list of numbers")
    try:
        arr = np.asarray(spec, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what}: {spec!r} is not a number or a list of numbers") from None
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(
            f"{what}: expected 1 or {n} values for robot '{robot_name}', got shape {arr.shape}"
        )
    return arr.copy()


def scaled_bodies(model: pin.Model, mass_factors, inertia_factors) -> pin.Model:
    """A copy with each body's mass [kg] and rotational inertia [kg m^2] scaled.

    The centre of mass stays where it is; factor k applies to the body of
    moving joint k.
    """
    model = model.copy()
    for k, jid in enumerate(range(1, model.njoints)):
        Y = model.inertias[jid]
        model.inertias[jid] = pin.Inertia(
            Y.mass * mass_factors[k], Y.lever.copy(), Y.inertia * inertia_factors[k]
        )
    return model


def add_point_mass(model: pin.Model, jname: str, mass: float, position) -> pin.Model:
    """A copy with a point mass [kg] at ``position`` [m] (frame of ``jname``) added.

    A negative mass removes one. The change is made on the body's dynamic
    parameters, which are linear in the masses.

    Raises
    ------
    InputError
        On non-finite data, or if the body's mass would not stay > 0.
    """
    mass = float(mass)
    pos = np.asarray(position, dtype=float)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)) or not math.isfinite(mass):
        raise InputError(f"point mass: mass {mass} at {position} is not finite 3-D data")
    jid = model.getJointId(jname)
    model = model.copy()
    point = pin.Inertia(abs(mass), pos, np.zeros((3, 3))).toDynamicParameters()
    phi = model.inertias[jid].toDynamicParameters() + math.copysign(1.0, mass) * point
    if phi[0] <= 0:
        raise InputError(
            f"point mass: body of '{jname}' would have mass {phi[0]:.4g} kg (must stay > 0)"
        )
    model.inertias[jid] = pin.Inertia.FromDynamicParameters(phi)
    return model


def frame_on_body(model: pin.Model, frame: str, what: str, owner: str) -> int:
    """The id of ``frame`` in ``model``, a frame that moves with a body.

    Raises
    ------
    InputError
        ``WHAT: no frame 'F' in OWNER (frames: ...)``, or the frame is fixed to the world.
    """
    if not model.existFrame(frame):
        names = ", ".join(f.name for f in list(model.frames)[1:9])
        raise InputError(f"{what}: no frame '{frame}' in {owner} (frames: {names}, ...)")
    fid = model.getFrameId(frame)
    f = model.frames[fid]
    if f.parentJoint == 0:
        raise InputError(f"{what}: frame '{frame}' is fixed to the world, not to a body")
    return fid


def add_payload(model: pin.Model, frame: str, mass: float, com=(0.0, 0.0, 0.0), inertia=None):
    """A copy with a rigid payload fixed at ``frame`` (added to its body; negative: removed).

    Parameters
    ----------
    model : pin.Model
    frame : str
        Any frame of the model (a link, a joint, an operational frame such as
        ``tool0``); the payload is added to the body of the frame's parent joint.
    mass : float
        [kg]; negative removes a payload of that mass (a drop).
    com : array_like, shape (3,)
        The payload's centre of mass in the frame [m].
    inertia : array_like, shape (3,) or (3, 3), optional
        Its rotational inertia about its centre of mass, in the frame's axes
        [kg m^2] (principal moments, or the matrix); None: a point mass.

    Raises
    ------
    InputError
        An unknown frame (listing some), non-finite data, or a body whose
        mass or inertia would not stay physical.
    """
    mass, com = float(mass), np.asarray(com, dtype=float)
    rot = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
    rot = np.diag(rot) if rot.shape == (3,) else rot
    if com.shape != (3,) or rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
        raise InputError(f"payload at '{frame}': com (3) and inertia (3 or 3x3) must be finite")
    if not (math.isfinite(mass) and np.all(np.isfinite(com))):
        raise InputError(f"payload at '{frame}': mass {mass} and com {com.tolist()} must be finite")
    f = model.frames[frame_on_body(model, frame, "payload", "the model")]
    jid = f.parentJoint
    model = model.copy()
    body = pin.Inertia(abs(mass), com, rot)
    phi = model.inertias[jid].toDynamicParameters()
    phi = phi + math.copysign(1.0, mass) * f.placement.act(body).toDynamicParameters()
    if phi[0] <= 1e-12:  # before the Inertia: it divides by the mass
        raise InputError(
            f"payload at '{frame}': the body of joint '{model.names[jid]}' would have mass "
            f"{phi[0]:.4g} kg (must stay > 0)"
        )
    new = pin.Inertia.FromDynamicParameters(phi)
    if np.linalg.eigvalsh(new.inertia).min() < -1e-12:
        raise InputError(
            f"payload at '{frame}': the body of joint '{model.names[jid]}' would have mass "
            f"{phi[0]:.4g} kg and inertia eigenvalues "
            f"{np.linalg.eigvalsh(new.inertia).round(6).tolist()} (must stay physical)"
        )
    model.inertias[jid] = new
    return model
