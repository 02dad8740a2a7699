"""Where the fixed-base arms of example-robot-data are installed, and which ones load.

example-robot-data ships URDFs of many robots; :data:`ROBOTS` names the
fixed-base ones (spelled as that project's loader table spells them) and
:func:`example_robot_data_dir` finds the ``robots/`` folder they live in.
"""

from __future__ import annotations

import importlib.metadata
import os
import sys
from pathlib import Path

from ..errors import RobotModelError

__all__ = ["ROBOTS", "example_robot_data_dir", "example_robot_data_names"]

#: Fixed-base robots of example-robot-data, keyed by the names of that
#: project's own loader table (python/example_robot_data/robots_loader.py),
#: with the URDF path relative to its robots/ folder. Floating-base robots
#: (quadrupeds, humanoids, drones) are left out: the controllers assume a
#: fixed base.
ROBOTS = {
    "asr_twodof": "asr_twodof_description/urdf/TwoDofs.urdf",
    "baxter": "baxter_description/urdf/baxter.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "double_pendulum_continuous": (
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf"
    ),
    "double_pendulum_simple": "double_pendulum_description/urdf/double_pendulum_simple.urdf",
    "finger_edu": "finger_edu_description/robots/finger_edu.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "panda_collision": "panda_description/urdf/panda_collision.urdf",
    "allegro_right_hand": "allegro_hand_description/urdf/allegro_right_hand.urdf",
    "allegro_left_hand": "allegro_hand_description/urdf/allegro_left_hand.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "talos_arm": "talos_data/robots/talos_left_arm.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur3_gripper": "ur_description/urdf/ur3_gripper.urdf",
    "ur3_limited": "ur_description/urdf/ur3_joint_limited_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur5_gripper": "ur_description/urdf/ur5_gripper.urdf",
    "ur5_limited": "ur_description/urdf/ur5_joint_limited_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "ur10_limited": "ur_description/urdf/ur10_joint_limited_robot.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
}

_ERD_ENV = "EXAMPLE_ROBOT_DATA_MODEL_DIR"
_ERD_SUFFIX = ("share", "example-robot-data", "robots")


def example_robot_data_names() -> list[str]:
    """Names of the fixed-base robots of example-robot-data that load here."""
    return sorted(ROBOTS)


def example_robot_data_dir() -> Path:
    """Locate the ``robots/`` folder of the installed example-robot-data.

    The PyPI wheel of example-robot-data holds data only (no Python module):
    its files sit under ``<site-packages>/cmeel.prefix/share/example-robot-
    data/robots``. The folder is found, in order, from the environment
    variable ``EXAMPLE_ROBOT_DATA_MODEL_DIR``, from the installed
    distribution's file list, and from the usual prefixes (every
    ``sys.path`` entry's ``cmeel.prefix``, ``sys.prefix``, /opt/openrobots,
    /usr).

    Raises
    ------
    RobotModelError
        If no such folder exists.
    """
    env = os.environ.get(_ERD_ENV)
    if env:
        path = Path(env)
        if path.is_dir():
            return path
        raise RobotModelError(f"{_ERD_ENV}={env}: no such folder")
    candidates = _distribution_candidates()
    for entry in sys.path:
        if entry:
            candidates.append(Path(entry, "cmeel.prefix", *_ERD_SUFFIX))
    for prefix in (sys.prefix, "/opt/openrobots", "/usr/local", "/usr"):
        candidates.append(Path(prefix, *_ERD_SUFFIX))
    for c in candidates:
        if c.is_dir():
            return c
    raise RobotModelError(
        "example-robot-data: its robots/ folder was not found "
        f"(pip install example-robot-data, or set {_ERD_ENV})"
    )


def _distribution_candidates() -> list[Path]:
    """The robots/ folder named by the installed distribution's file list (0 or 1 entry)."""
    candidates: list[Path] = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
        for f in dist.files or ():
            parts = Path(str(f)).parts
            for i in range(len(parts) - 2):
                if parts[i : i + 3] == _ERD_SUFFIX:
                    candidates.append(Path(str(dist.locate_file(Path(*parts[: i + 3])))))
                    break
            if candidates:
                break
    except importlib.metadata.PackageNotFoundError:
        pass
    return candidates
