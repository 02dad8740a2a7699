"""Controllers: the paper's adaptive FSMC and the baselines it is judged against.

Use :func:`make_controller` to build one by its registry name.
"""

from __future__ import annotations

from .base import Controller, as_gain
from .classic import PD

__all__ = ["Controller", "as_gain", "PD", "CONTROLLERS", "make_controller"]

#: Registry name -> class. Model-based classes take ``nominal=`` (a Robot).
CONTROLLERS: dict[str, type[Controller]] = {
    "pd": PD,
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
