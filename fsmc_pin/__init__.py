"""fsmc_pin: model-free adaptive fuzzy sliding-mode control for robot arms, on Pinocchio."""

from .errors import (
    FsmcError,
    GainError,
    InputError,
    RobotModelError,
    ScenarioError,
    SimulationDiverged,
)
from .robot import Robot, example_robot_data_dir, known_robot_names, load_robot
from .simulate import simulate  # eager: the function, not the submodule of the same name

__version__ = "0.1.0"

# The rest of the public API is imported on first use, so that `import fsmc_pin`
# (and `fsmc-pin info`) stays quick.
_LAZY = {
    "Result": ("result", "Result"),
    "load_result": ("result", "load_result"),
    "load_scenario": ("scenarios", "load_scenario"),
    "bundled_scenarios": ("scenarios", "bundled_scenarios"),
    "make_controller": ("controllers", "make_controller"),
    "metrics": ("metrics", None),
    "trajectories": ("trajectories", None),
}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'fsmc_pin' has no attribute {name!r}")
    import importlib

    module, attr = _LAZY[name]
    mod = importlib.import_module(f".{module}", __name__)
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
