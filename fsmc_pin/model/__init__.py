"""The model layer: URDF or example-robot-data name -> :class:`Robot` (Pinocchio, friction)."""

from .robot import Robot, example_robot_data_dir, known_robot_names, load_robot

__all__ = ["Robot", "example_robot_data_dir", "known_robot_names", "load_robot"]
