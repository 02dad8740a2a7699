"""The start of a run: the initial state checked against the plant, and its position bounds."""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["check_start_in_limits", "initial_state", "position_bounds", "state_vector"]


def initial_state(plant, q0, v0):
    """(theta, v): joint coordinates (nv; from an nq configuration too) and velocity."""
    nv, nq = plant.nv, plant.nq
    if q0 is None:
        theta = np.zeros(nv)
    else:
        arr = np.asarray(q0, dtype=float)
        if arr.shape == (nq,) and nq != nv:
            theta = plant.joint_coordinates(state_vector(arr, nq, "q0", plant))
        else:
            theta = state_vector(arr, nv, "q0", plant)
    v = np.zeros(nv) if v0 is None else state_vector(v0, nv, "v0", plant)
    check_start_in_limits(plant, theta, given=q0 is not None)
    return theta, v


def position_bounds(plant) -> tuple[np.ndarray, np.ndarray]:
    """The plant's position limits [rad or m] as the metrics use them: +-inf where none.

    A URDF without ``<limit lower upper>`` gives lower == upper (Pinocchio reads
    0, 0): that joint has no limit, and is never "beyond" it.
    """
    lo, hi = plant.position_limits
    limited = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    return np.where(limited, lo, -np.inf), np.where(limited, hi, np.inf)


def check_start_in_limits(plant, theta, *, given: bool) -> None:
    """Refuse a start outside the joint limits (the run would be reported as divergence)."""
    lo, hi = plant.position_limits
    limited = np.isfinite(position_bounds(plant)[0])
    slack = 1e-9 * np.maximum(1.0, np.abs(hi - lo))
    outside = limited & ((theta < lo - slack) | (theta > hi + slack))
    if outside.any():
        j = int(np.flatnonzero(outside)[0])
        unit = "m" if plant.joint_types[j] == "prismatic" else "rad"
        where = "q0" if given else "the neutral pose (q0 not given)"
        raise InputError(
            f"initial state outside the joint limits: joint '{plant.joint_names[j]}' starts at "
            f"{theta[j]:.4g} {unit} ({where}), its limits are [{lo[j]:.4g}, {hi[j]:.4g}] {unit}: "
            "give q0 inside them"
        )


def state_vector(x, n, what, robot):
    """``x`` as a copied float array of shape (n,), or one line naming ``what`` and the robot."""
    arr = np.asarray(x, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{what}: expected {n} finite values for robot '{robot.name}', got {x!r}")
    return arr.copy()
