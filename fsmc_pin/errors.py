"""Exceptions of fsmc_pin.

Every error a user can cause derives from :class:`FsmcError` and carries a
one-line message that names the file, joint, parameter or value at fault.
The command-line tool prints that line and exits non-zero; it never shows a
traceback for these.
"""

from __future__ import annotations

__all__ = [
    "FsmcError",
    "RobotModelError",
    "InputError",
    "GainError",
    "ScenarioError",
    "ControllerError",
    "KernelError",
    "SimulationDiverged",
]


class FsmcError(Exception):
    """Base class of every error fsmc_pin raises on bad input."""


class RobotModelError(FsmcError, ValueError):
    """A robot description (URDF file, robot name, locked joint) is unusable."""


class InputError(FsmcError, ValueError):
    """A numeric argument (state vector, option value) is malformed."""


class GainError(FsmcError, ValueError):
    """A controller gain has the wrong length, sign or is not finite."""


class ScenarioError(FsmcError, ValueError):
    """A scenario file has an unknown key, a missing value or a wrong type."""


class ControllerError(GainError):
    """A controller spec (a name, ``module:Class``, ``file.py:Class``) cannot be resolved."""


class KernelError(FsmcError, RuntimeError):
    """A controller's compiled kernel is malformed or does not compile (names the controller)."""


class SimulationDiverged(FsmcError, RuntimeError):
    """A closed-loop simulation left the region where its numbers mean anything.

    Attributes
    ----------
    time : float
        Simulated time [s] at which divergence was detected.
    joint : str
        Name of the first joint whose state is non-finite or out of range.
    """

    def __init__(self, message: str, *, time: float, joint: str):
        super().__init__(message)
        self.time = float(time)
        self.joint = joint
