"""Helpers shared by the subcommands: robot options, tables."""

from __future__ import annotations

import math

from ..errors import InputError

# Re-exported for the subcommands; the library imports them from fsmc_pin.io.
from ..io import json_ready, write_atomic, write_json
from ..model.robot import load_robot

__all__ = [
    "add_robot_arguments",
    "format_table",
    "json_ready",
    "parse_locks",
    "robot_from_args",
    "write_atomic",
    "write_json",
]


def add_robot_arguments(parser) -> None:
    """ROBOT positional plus --lock JOINT (repeatable) and --package-dir DIR."""
    parser.add_argument(
        "robot", metavar="ROBOT", help="bundled name, example-robot-data name, or .urdf path"
    )
    parser.add_argument(
        "--lock",
        action="append",
        default=[],
        metavar="JOINT[=VALUE]",
        help="lock a joint (at 0, or at VALUE rad/m); repeatable, e.g. panda's fingers",
    )
    parser.add_argument(
        "--package-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="where package:// URIs resolve",
    )


def parse_locks(items) -> dict:
    """``{joint: position [rad or m] or None}`` from ``--lock JOINT[=VALUE]`` items.

    Raises
    ------
    InputError
        On an empty joint name, a joint given twice, or a VALUE that is not a
        finite number. (Whether the joint exists, moves and has VALUE inside
        its limits is checked by :func:`~fsmc_pin.model.robot.load_robot`.)
    """
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not name:
            raise InputError(f"--lock {item}: no joint name (JOINT or JOINT=VALUE)")
        if name in out:
            raise InputError(f"--lock {item}: joint '{name}' is locked twice")
        try:
            out[name] = float(value) if sep else None
        except ValueError:
            raise InputError(f"--lock {item}: '{value}' is not a number") from None
        if out[name] is not None and not math.isfinite(out[name]):
            raise InputError(f"--lock {item}: '{value}' is not a finite number [rad or m]")
    return out


def robot_from_args(args):
    """The Robot of the ROBOT, --lock and --package-dir options."""
    return load_robot(
        args.robot, locked_joints=parse_locks(args.lock), package_dirs=args.package_dir or None
    )


def format_table(headers, rows) -> str:
    """A plain-text table with columns padded to their widest cell."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
