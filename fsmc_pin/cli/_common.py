"""Helpers shared by the subcommands: robot options, tables."""

from __future__ import annotations

from ..errors import InputError

# Re-exported for the subcommands; the library imports them from fsmc_pin.io.
from ..io import write_atomic, write_json
from ..model.robot import load_robot

__all__ = ["add_robot_arguments", "robot_from_args", "write_atomic", "write_json", "format_table"]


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
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            out[name] = float(value) if sep else None
        except ValueError:
            raise InputError(f"--lock {item}: '{value}' is not a number") from None
    return out


def robot_from_args(args):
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
