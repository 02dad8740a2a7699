"""``fsmc-pin init ROBOT``: a complete, commented scenario for any arm, ready to run.

Thin over :func:`fsmc_pin.studies.scenarios.template.scenario_template`: the
working pose, the reference, the disturbance, the substeps, the locks of
``<mimic>`` joints and every controller's gains (the blind gain rule checked
at the sample time, :func:`fsmc_pin.analysis.gains.checked_gains`) are
chosen from the arm's model, each with a comment; the rules
are in docs/arms.md ("A scenario for any arm: fsmc-pin init"). The text goes
to stdout, or with ``--out FILE`` to FILE (written atomically, never over an
existing file without ``--force``); relative paths in it (the URDF,
``--package-dir``, a ``file.py`` controller) are then written relative to
FILE's folder, as a scenario reads them.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from ..errors import InputError
from ..files import check_output_file
from ..studies.scenarios.template import scenario_template
from ..studies.scenarios.template_arm import SPEED_FACTOR
from ..targets import Targets
from ._common import (
    add_gain_rule_options,
    add_robot_arguments,
    lock_items,
    parse_number_list,
    velocity_limit_named,
    write_atomic,
)

__all__ = ["HELP", "NAME", "ORDER", "add_arguments", "run"]

NAME = "init"
HELP = "write a complete, commented scenario TOML for any arm (fsmc-pin run runs it as is)"
ORDER = 15


def add_arguments(parser) -> None:
    add_robot_arguments(parser)
    add_gain_rule_options(
        parser,
        velocity_help="the velocity box [rad/s or m/s] of the gain rule's Coriolis and friction "
        "bounds: V (one value or one per joint, comma separated), or 'urdf' for the URDF's "
        f"limits (default: {SPEED_FACTOR:g} x the reference's peak speed, at most the URDF's "
        "limits)",
    )
    parser.add_argument(
        "--duration", type=float, default=10.0, metavar="S", help="simulated time [s] (default 10)"
    )
    parser.add_argument(
        "--name", default=None, help="the scenario's name (default: the robot's name)"
    )
    parser.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="write the scenario to FILE (atomically) instead of stdout; relative paths in "
        "it are then relative to FILE's folder",
    )
    parser.add_argument("--force", action="store_true", help="let --out replace an existing file")


def _command(args) -> str:
    """The command line quoted in the scenario's first comment (--out and --force aside)."""
    argv = [NAME, args.robot]
    for option, values in (
        ("--lock", args.lock),
        ("--package-dir", args.package_dir),
        ("--repair", args.repair),
        ("--controller", args.controller or ()),
        ("--velocity-limit", [args.velocity_limit] if args.velocity_limit else ()),
    ):
        for value in values:
            argv += [option, value]
    for option, value, default in (
        ("--bandwidth", args.bandwidth, None),
        ("--dt", args.dt, 1e-3),
        ("--duration", args.duration, 10.0),
    ):
        if value != default:
            argv += [option, f"{value:g}"]
    if args.name is not None:
        argv += ["--name", args.name]
    return "fsmc-pin " + shlex.join(argv)


def _check_out(args) -> Path:
    """``--out``, checked before any work: writable, not an existing file (without
    ``--force``), and never a file the command reads (the URDF, a controller file)."""
    out = check_output_file(args.out, "--out")
    if out.exists() and not args.force:
        raise InputError(f"--out {out}: the file exists; give --force to replace it")
    targets = Targets()
    if Path(args.robot).expanduser().is_file():
        targets.read("ROBOT", args.robot)
    for spec in args.controller or ():
        where = spec.rpartition(":")[0]
        if where.endswith(".py"):
            targets.read("--controller", where)
    targets.write("--out", out)
    targets.check()
    return out


def _template(args, out) -> str:
    """The scenario text of ``args`` (``out``: the checked ``--out`` file, or None)."""
    return scenario_template(
        args.robot,
        locked_joints=lock_items(args.lock),
        package_dirs=args.package_dir,
        repairs=args.repair,
        controllers=args.controller,
        bandwidth_hz=args.bandwidth,
        dt=args.dt,
        duration=args.duration,
        out_dir=None if out is None else out.parent,
        name=args.name,
        command=_command(args),
        velocity_limits=_velocity_limits(args.velocity_limit),
    )


def _velocity_limits(text):
    """``--velocity-limit``: None, ``"urdf"`` or the numbers [rad/s or m/s]."""
    if text is not None and text.strip().lower() == "urdf":
        return "urdf"
    return parse_number_list(text, "--velocity-limit")


def run(args) -> int:
    out = None if args.out is None else _check_out(args)
    with velocity_limit_named(args):
        text = _template(args, out)
    if out is None:
        sys.stdout.write(text)
        return 0
    write_atomic(out, text)
    print(f"wrote {out}; run it with: fsmc-pin run {shlex.quote(str(out))}")
    return 0
