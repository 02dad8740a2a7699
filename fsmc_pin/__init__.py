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

__version__ = "0.1.0"

__all__ = [
    "FsmcError",
    "GainError",
    "InputError",
    "RobotModelError",
    "ScenarioError",
    "SimulationDiverged",
    "Robot",
    "example_robot_data_dir",
    "known_robot_names",
    "load_robot",
    "__version__",
]
