"""The control layer: the controller protocol, the registry, the fuzzy engine, the controllers."""

from .registry import *  # noqa: F403
from .registry import __all__  # noqa: F401
