"""fsmc_pin: model-free adaptive fuzzy sliding-mode control for robot arms, on Pinocchio.

The package is layered (docs/architecture.md): ``model`` (URDF -> Robot),
``control`` (controllers, registry, kernels), ``sim`` (simulate, Result,
references, metrics), ``analysis`` (properties), ``viz`` (meshcat),
``studies`` (scenarios, sweeps, reproduction) and ``cli``. This module is the
public front door.
"""

import importlib as _importlib

from ._version import __version__
from .errors import (
    FsmcError,
    GainError,
    InputError,
    RobotModelError,
    ScenarioError,
    SimulationDiverged,
)
from .model.robot import Robot, example_robot_data_dir, known_robot_names, load_robot
from .sim.simulate import simulate

# The rest of the public API is imported on first use, so that `import fsmc_pin`
# (and `fsmc-pin info`) stays quick.
_LAZY = {
    "Result": ("sim.result", "Result"),
    "load_result": ("sim.result", "load_result"),
    "load_scenario": ("studies.scenarios", "load_scenario"),
    "bundled_scenarios": ("studies.scenarios", "bundled_scenarios"),
    "make_controller": ("control", "make_controller"),
    "suggest_gains": ("analysis.gains", "suggest_gains"),
    "checked_gains": ("analysis.gains", "checked_gains"),
    "scenario_template": ("studies.scenarios", "scenario_template"),
    "RobotModelWarning": ("model.loading", "RobotModelWarning"),
    "metrics": ("sim.metrics", None),
    "plots": ("plots", None),
    "trajectories": ("sim.trajectories", None),
}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'fsmc_pin' has no attribute {name!r}")
    module, attr = _LAZY[name]
    mod = _importlib.import_module(f".{module}", __name__)
    return mod if attr is None else getattr(mod, attr)


__all__ = [
    "FsmcError",
    "GainError",
    "InputError",
    "RobotModelError",
    "ScenarioError",
    "SimulationDiverged",
    "Robot",
    "simulate",
    "example_robot_data_dir",
    "known_robot_names",
    "load_robot",
    "__version__",
    *_LAZY,
]
