"""The viewer layer: meshcat scenes of a robot and of a Result, live or as static HTML."""

from .meshcat_viewer import *  # noqa: F403
from .meshcat_viewer import __all__  # noqa: F401
