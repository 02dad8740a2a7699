"""``fsmc-pin info ROBOT``: joints, limits, friction, masses, M at neutral.

With ``--json`` the same is printed as one JSON object; a value that is not
finite (an unlimited velocity or effort) is written as ``null``, since JSON
has no Infinity.
"""

from __future__ import annotations

import json

import numpy as np

from ._common import add_robot_arguments, format_table, json_ready, robot_from_args

__all__ = ["HELP", "NAME", "ORDER", "add_arguments", "run"]

NAME = "info"
HELP = "describe a robot: joints, limits, friction, masses, M(q) at the neutral pose"
ORDER = 10


def add_arguments(parser) -> None:
    add_robot_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print JSON instead of tables")


def _num(x) -> str:
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:.4g}"


def run(args) -> int:
    """Print the description of the robot of ``args``; 0, or a RobotModelError."""
    robot = robot_from_args(args)
    desc = robot.describe()
    if args.json:
        print(json.dumps(json_ready(desc), indent=2, allow_nan=False))
        return 0
    print(f"robot {desc['name']}  ({desc['urdf']})")
    print(f"nq = {desc['nq']}, nv = {desc['nv']}, total moving mass = {desc['total_mass']:.4g} kg")
    if desc["locked_joints"]:
        print("locked joints: " + ", ".join(desc["locked_joints"]))
    if desc["repairs"]:  # what each changed is on stderr (one warning per repair)
        print("repairs: " + ", ".join(desc["repairs"]))
    print(f"gravity = {desc['gravity']} m/s^2")
    print()
    rows = [
        [
            j["name"],
            j["type"],
            _num(j["lower"]),
            _num(j["upper"]),
            _num(j["velocity_limit"]),
            _num(j["effort_limit"]),
            _num(j["viscous"]),
            _num(j["coulomb"]),
            _num(j["body_mass"]),
        ]
        for j in desc["joints"]
    ]
    headers = [
        "joint",
        "type",
        "lower",
        "upper",
        "vel.lim",
        "effort",
        "viscous",
        "coulomb",
        "body kg",
    ]
    print(format_table(headers, rows))
    print()
    outside = desc["neutral_outside_limits"]
    with np.printoptions(precision=4, suppress=True, linewidth=120):
        if not outside:
            print("M(q) at the neutral pose [kg m^2 / kg]:")
            print(np.array(desc["mass_matrix_neutral"]))
            return 0
        print(
            "the neutral pose (every joint coordinate 0) is outside the joint limits of "
            + ", ".join(outside)
            + ": a simulation needs q0 inside them"
        )
        print(f"M(q) at a pose inside the limits, q = {np.array(desc['pose_inside_limits'])}:")
        print(np.array(desc["mass_matrix_inside"]))
    return 0
