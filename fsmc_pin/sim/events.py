"""Events of a run that are not a torque tau_d(t): a payload change and an external wrench.

* :class:`PayloadChange`: at ``time`` a rigid payload (mass, centre of mass,
  inertia) is fixed to a frame of the plant, or removed with a negative mass
  (pick or drop). ``simulate`` runs the samples before it on the plant as it
  was and those from the first sample at or after ``time`` on the changed
  plant (:func:`fsmc_pin.model.perturbation.add_payload`); the state, the
  controller and the sensing and actuation carry on unchanged. The
  controllers' nominal models do not change: it is model error.
* :class:`ExternalWrench`: a force and a torque applied at a frame's origin,
  in world axes, constant, from a time on (step) or sinusoidal; the plant
  feels ``tau = J(q)^T F`` (J the frame's Jacobian, Pinocchio's
  LOCAL_WORLD_ALIGNED: the power of F on the frame's velocity), evaluated at
  every RK4 stage, in both engines.

Torque disturbances (sine, step, random) are in :mod:`~fsmc_pin.sim.disturbances`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.perturbation import add_payload, frame_on_body

__all__ = ["PayloadChange", "ExternalWrench", "WRENCH_PROFILES", "split_events", "wrench_frame"]

#: How an external wrench varies in time.
WRENCH_PROFILES = ("constant", "step", "sine")


def _vec3(value, what: str) -> tuple:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{what}={np.asarray(value).tolist()}: must be 3 finite numbers")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class PayloadChange:
    """A payload fixed to (mass > 0) or removed from (mass < 0) ``frame`` at ``time``.

    Parameters
    ----------
    time : float
        [s]; applied from the first sample at or after it.
    frame : str
        A frame of the plant (link, joint or operational frame, e.g. ``tool0``).
    mass : float
        [kg]; negative: a drop.
    com : 3 floats
        Centre of mass in the frame [m].
    inertia : 3 floats or None
        Principal moments about the centre of mass in the frame's axes
        [kg m^2]; None: a point mass.
    """

    time: float
    frame: str
    mass: float
    com: tuple = (0.0, 0.0, 0.0)
    inertia: tuple | None = None

    def __post_init__(self):
        if not (math.isfinite(self.time) and self.time >= 0):
            raise InputError(f"payload event: time={self.time} must be >= 0 [s]")
        if not (math.isfinite(self.mass) and self.mass != 0):
            raise InputError(f"payload event: mass={self.mass} must be a non-zero number [kg]")
        object.__setattr__(self, "com", _vec3(self.com, "payload event: com"))
        if self.inertia is not None:
            object.__setattr__(self, "inertia", _vec3(self.inertia, "payload event: inertia"))

    def apply(self, plant):
        """The plant with this payload (a new Robot; one-line InputError if impossible)."""
        model = add_payload(plant.model, self.frame, self.mass, self.com, self.inertia)
        return plant.derived(model)

    def describe(self) -> dict:
        return {"kind": "payload", "time": self.time, "frame": self.frame, "mass": self.mass,
                "com": list(self.com), "inertia": None if self.inertia is None
                else list(self.inertia)}  # fmt: skip


@dataclass(frozen=True)
class ExternalWrench:
    """A force [N] and torque [N m] at ``frame``'s origin, in world axes.

    ``profile``: ``"constant"``; ``"step"`` (zero before ``time`` [s]);
    ``"sine"`` (times ``sin(omega t + phase)``, omega [rad/s], phase [rad]).
    """

    frame: str
    force: tuple = (0.0, 0.0, 0.0)
    torque: tuple = (0.0, 0.0, 0.0)
    profile: str = "constant"
    time: float = 0.0
    omega: float = 0.0
    phase: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "force", _vec3(self.force, "wrench event: force"))
        object.__setattr__(self, "torque", _vec3(self.torque, "wrench event: torque"))
        if self.profile not in WRENCH_PROFILES:
            raise InputError(
                f"wrench event: profile={self.profile!r} must be one of "
                + ", ".join(WRENCH_PROFILES)
            )
        for key in ("time", "omega", "phase"):
            if not math.isfinite(getattr(self, key)):
                raise InputError(f"wrench event: {key}={getattr(self, key)} must be finite")

    def sample(self, t) -> np.ndarray:
        """The wrench (force, torque) at the times t [s], shape (len(t), 6)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = np.array(self.force + self.torque)
        if self.profile == "constant":
            scale = np.ones(t.size)
        elif self.profile == "step":
            scale = (t >= self.time).astype(float)
        else:
            scale = np.sin(self.omega * t + self.phase)
        return scale[:, None] * w[None, :]

    def describe(self) -> dict:
        return {"kind": "wrench", "frame": self.frame, "force": list(self.force),
                "torque": list(self.torque), "profile": self.profile, "time": self.time,
                "omega": self.omega, "phase": self.phase}  # fmt: skip


def split_events(events) -> tuple[list, list]:
    """(payload changes sorted by time, wrenches) of a list of events; others are refused."""
    payloads, wrenches = [], []
    for e in events or ():
        if isinstance(e, PayloadChange):
            payloads.append(e)
        elif isinstance(e, ExternalWrench):
            wrenches.append(e)
        else:
            raise InputError(
                f"events: {e!r} is neither a PayloadChange nor an ExternalWrench (torque "
                "disturbances go to disturbance=)"
            )
    if len({w.frame for w in wrenches}) > 1:
        raise InputError(
            "events: external wrenches at "
            + ", ".join(sorted({w.frame for w in wrenches}))
            + ": one frame per run (sum the wrenches at one frame)"
        )
    return sorted(payloads, key=lambda e: e.time), wrenches


def wrench_frame(plant, frame: str) -> dict:
    """Where a wrench acts on ``plant``: the frame id, its joint (0-based) and offset.

    ``joint``: the index in q of the frame's parent joint; ``offset``: the
    frame's origin in that joint's frame [m]; ``chain``: 1.0 on the joints
    whose motion moves the frame (the parent joint and its ancestors).
    """
    model = plant.model
    fid = frame_on_body(model, frame, "wrench event", f"'{plant.name}'")
    f = model.frames[fid]
    jid = f.parentJoint
    chain = np.zeros(plant.nv)
    j = jid
    while j > 0:
        chain[model.joints[j].idx_v] = 1.0
        j = model.parents[j]
    offset = np.array(f.placement.translation)
    return {"fid": fid, "joint": model.joints[jid].idx_v, "offset": offset, "chain": chain,
            "ref": pin.LOCAL_WORLD_ALIGNED}  # fmt: skip
