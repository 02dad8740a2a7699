"""Controllers: the paper's adaptive FSMC and the baselines it is judged against.

Use :func:`make_controller` to build one by its registry name. Every
controller is built as ``cls(robot, **params)``: model-free ones (``fsmc``,
``fuzzy_smc``, ``pd``) read only the joint count and names from ``robot``;
model-based ones (``smc``, ``smc_bl``, ``pd_gravity``, ``ctc``) keep it as
their *nominal* model, which must not be the plant's object.
"""

from __future__ import annotations

from .base import Controller, as_gain
from .classic import PD, ComputedTorque, PDGravity
from .fsmc import AdaptiveFSMC, FuzzySMC
from .smc import BoundaryLayerSMC, SlidingModeController

__all__ = [
    "Controller",
    "as_gain",
    "AdaptiveFSMC",
    "FuzzySMC",
    "SlidingModeController",
    "BoundaryLayerSMC",
    "PD",
    "PDGravity",
    "ComputedTorque",
    "CONTROLLERS",
    "make_controller",
]

#: Registry name -> class; the robot passed to a model-based class is its nominal model.
CONTROLLERS: dict[str, type[Controller]] = {
    "fsmc": AdaptiveFSMC,
    "fuzzy_smc": FuzzySMC,
    "smc": SlidingModeController,
    "smc_bl": BoundaryLayerSMC,
    "pd": PD,
    "pd_gravity": PDGravity,
    "ctc": ComputedTorque,
}


def make_controller(name: str, robot, **params) -> Controller:
    """Build the controller registered as ``name`` for ``robot``.

    Raises
    ------
    GainError
        If ``name`` is unknown (the message lists the known names) or a
        parameter is rejected by the controller.
    """
    from ..errors import GainError

    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise GainError(
            f"unknown controller '{name}': known are " + ", ".join(sorted(CONTROLLERS))
        ) from None
    try:
        return cls(robot, **params)
    except TypeError as exc:
        raise GainError(f"controller '{name}': {exc}") from None
