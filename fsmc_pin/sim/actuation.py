"""The actuator model between the controller and the plant: what torque the plant feels.

The controller's command ``u_k`` at ``t_k`` goes through :class:`Actuation`,
per joint, in this order:

1. **compute delay** (``delay = 1``): the command reaches the drive one
   sample later (the first sample's drive gets 0);
2. **resolution**: rounded to the nearest multiple of ``resolution`` [N m or N];
3. **effort limit** (``saturate``): clipped to ``effort_limit`` (default: the
   URDF's; 0 or infinite: none);
4. **rate limit**: the drive's setpoint ``r_k`` moves at most
   ``rate_limit dt`` from ``r_k-1`` (starting from 0);
5. **lag** (``lag = T`` > 0 [s], the current loop's time constant; its
   bandwidth is ``1 / (2 pi T)`` Hz): the applied torque follows the
   first-order response to the held setpoint, in closed form within the
   sample, ``tau(t_k + s) = r_k + (tau(t_k) - r_k) exp(-s / T)``, evaluated
   at every RK4 stage time; without lag ``tau = r_k`` over the sample
   (today's zero-order hold).

A result records ``tau_cmd`` (u), ``tau`` (the setpoint r, held over the
sample) and ``tau_applied`` (tau at ``t_k``, what the plant felt). The
controller's ``tau_applied`` attribute, and a law's ``tau_prev``, hold the
mean torque the plant felt over the previous sample (equal to r without lag):
what a time-delay estimate must use. :func:`actuate_into` is steps 1 to 4
and :func:`lag_into` step 5, each written once for both engines.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError
from ..limits import quote
from .sensing import json_value, model_from, nonnegative_values

__all__ = ["Actuation", "as_actuation", "actuate_into", "lag_into", "ACTUATE_ROWS"]

#: Rows of the run's device state the actuator uses: the delayed command, the
#: rate limiter's last setpoint, the lag's torque at the sample instant.
ACTUATE_ROWS = 3


@dataclass(frozen=True)
class Actuation:
    """How the controller's command becomes the plant's torque (module docstring: the order).

    Every number is one value for all joints or one per joint.

    Parameters
    ----------
    saturate : bool
        Clip to the effort limit.
    effort_limit : float, list of float or None
        [N m or N]; None: the plant's URDF limits.
    rate_limit : float or list of float
        Largest torque rate [N m/s or N/s]; 0 for none.
    lag : float or list of float
        Time constant of the current loop [s]; 0 for none.
    resolution : float or list of float
        Torque command resolution [N m or N]; 0 for none.
    delay : int
        0, or 1: the command is applied at the next sample.
    rate_limit_per_effort : float or list of float
        Largest torque rate as a multiple of the joint's effort limit [1/s]
        (Franka's 1000 N m/s on its 87 N m joints is 11.5 /s): a figure that
        carries over to arms of another size; 0 for none. Not with
        ``rate_limit`` on the same joint.
    resolution_per_effort : float or list of float
        Torque resolution as a fraction of the effort limit (a 12-bit
        command over +-limit: 1 / 2048); 0 for none. Not with ``resolution``.
    """

    saturate: bool = True
    effort_limit: float | list | None = None
    rate_limit: float | list = 0.0
    lag: float | list = 0.0
    resolution: float | list = 0.0
    delay: int = 0
    rate_limit_per_effort: float | list = 0.0
    resolution_per_effort: float | list = 0.0

    def __post_init__(self):
        if not isinstance(self.saturate, (bool, np.bool_)):
            raise InputError(f"actuation.saturate={self.saturate!r}: must be true or false")
        if isinstance(self.delay, bool) or self.delay not in (0, 1):
            raise InputError(f"actuation.delay={quote(self.delay)}: must be 0 or 1 (samples)")
        for key in ("effort_limit", "rate_limit", "lag", "resolution", "rate_limit_per_effort",
                    "resolution_per_effort"):  # fmt: skip
            if getattr(self, key) is not None:
                nonnegative_values(getattr(self, key), None, f"actuation.{key}")
        for a, b in (
            ("rate_limit", "rate_limit_per_effort"),
            ("resolution", "resolution_per_effort"),
        ):
            if np.any(np.asarray(getattr(self, a)) != 0) and np.any(
                np.asarray(getattr(self, b)) != 0
            ):
                raise InputError(f"actuation.{a} and actuation.{b}: give one of the two")

    def per_joint(self, key: str, nv: int) -> np.ndarray:
        """The value of ``key`` for each of ``nv`` joints (a one-line error on a wrong count)."""
        return nonnegative_values(getattr(self, key), nv, f"actuation.{key}")

    @property
    def ideal(self) -> bool:
        """True without delay, resolution, rate limit or lag (the limit may still clip)."""
        keys = ("rate_limit", "lag", "resolution", "rate_limit_per_effort", "resolution_per_effort")
        return self.delay == 0 and not any(np.any(np.asarray(getattr(self, k)) != 0) for k in keys)

    def limits(self, plant) -> tuple[np.ndarray, bool]:
        """(effort limit per joint, inf for none; whether clipping is on)."""
        if self.effort_limit is None:
            limit = np.asarray(plant.effort_limits, dtype=float)
        else:
            limit = self.per_joint("effort_limit", plant.nv)
        limit = np.where(np.isfinite(limit) & (limit > 0), limit, np.inf)
        return limit, bool(self.saturate) and bool(np.isfinite(limit).any())

    def rates(self, limit) -> tuple[np.ndarray, np.ndarray]:
        """(rate limit [N m/s or N/s], resolution [N m or N]) per joint, 0 for none.

        The relative keys scale with ``limit`` (the effort limits, inf: none,
        which gives none).
        """
        nv = np.size(limit)
        finite = np.where(np.isfinite(limit), limit, 0.0)
        rate = (
            self.per_joint("rate_limit", nv) + self.per_joint("rate_limit_per_effort", nv) * finite
        )
        res = (
            self.per_joint("resolution", nv) + self.per_joint("resolution_per_effort", nv) * finite
        )
        return rate, res

    def arrays(self, nv: int, dt: float, substeps: int, limit=None):
        """(AP, E): the loop's parameters (``limit``: the effort limits, for the relative keys).

        AP (4, nv) rows: resolution, the largest setpoint step ``rate dt`` (inf:
        none), the lag's mean factor over a sample ``T / dt (1 - exp(-dt / T))``
        and its end factor ``exp(-dt / T)`` (0 and 0 without lag). E (2
        substeps + 1, nv): ``exp(-s / T)`` at the RK4 stage times ``s = i h / 2``
        (0 without lag).
        """
        rate, res = self.rates(np.full(nv, np.inf) if limit is None else np.asarray(limit))
        lag = self.per_joint("lag", nv)
        AP = np.zeros((4, nv))
        AP[0] = res
        AP[1] = np.where(rate > 0, rate * dt, np.inf)
        E = np.zeros((2 * substeps + 1, nv))
        s = np.arange(2 * substeps + 1) * (dt / substeps / 2)
        for j in range(nv):
            if lag[j] > 0:
                E[:, j] = np.exp(-s / lag[j])
                AP[2, j] = lag[j] / dt * -math.expm1(-dt / lag[j])
                AP[3, j] = math.exp(-dt / lag[j])
        return AP, E

    def describe(self) -> dict:
        """JSON-ready: every field."""
        return {k: json_value(v) for k, v in asdict(self).items()}


def as_actuation(obj) -> Actuation:
    """An :class:`Actuation` from None (ideal), an Actuation, or a dict of its fields."""
    return model_from(Actuation, obj, "actuation", "an")


def actuate_into(u, limit, sat_on, AP, delay, ST, row, r):
    """The drive's setpoint ``r`` for the command ``u`` (steps 1 to 4; both engines).

    ``ST[row]`` holds the delayed command, ``ST[row + 1]`` the last setpoint;
    both updated in place.
    """
    for i in range(u.size):
        x = u[i]
        if delay != 0:
            held = ST[row, i]
            ST[row, i] = x
            x = held
        res = AP[0, i]
        if res > 0:
            x = res * np.floor(x / res + 0.5)
        if sat_on:
            # np.minimum(np.maximum(x, -lim), lim), NaN passing through
            if x < -limit[i]:
                x = -limit[i]
            elif x > limit[i]:
                x = limit[i]
        step = AP[1, i]
        last = ST[row + 1, i]
        if x < last - step:
            x = last - step
        elif x > last + step:
            x = last + step
        ST[row + 1, i] = x
        r[i] = x


def lag_into(r, AP, E0, ST, row, gap, felt, mean):
    """Step 5, the lag, for the setpoint ``r`` (both engines; with a lag only).

    ``ST[row + 2]`` holds the torque at the sample instant, ``tau(t_k)``,
    and becomes ``tau(t_k+1)``. Out: ``gap = tau(t_k) - r`` (the stage
    torques are ``r + gap E``), ``felt = tau(t_k)`` (``E0 = E[0]``, the
    factor at the sample instant) and ``mean``, the mean torque over the
    sample (``AP[2]``; ``AP[3]`` is the factor at its end).
    """
    for i in range(r.size):
        x = r[i]
        g = ST[row + 2, i] - x
        gap[i] = g
        felt[i] = x + g * E0[i]
        mean[i] = x + g * AP[2, i]
        ST[row + 2, i] = x + g * AP[3, i]
