"""Helpers shared by the subcommands: robot options, tables."""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import sys

from .. import limits
from ..analysis.gains import DEFAULT_BANDWIDTH_HZ
from ..errors import InputError

# Re-exported for the subcommands; the library imports them from fsmc_pin.files.
from ..files import json_ready, write_atomic, write_json
from ..log import PROGRESS, progress_wanted
from ..model.robot import load_robot

__all__ = [
    "OptionRefused",
    "Terminated",
    "add_gain_rule_options",
    "option_named",
    "velocity_limit_named",
    "add_robot_arguments",
    "bound_numeric_options",
    "configure_logging",
    "format_table",
    "json_ready",
    "parse_locks",
    "robot_from_args",
    "write_atomic",
    "write_json",
]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that it unwinds like Ctrl-C (pools shut down)."""


class OptionRefused(Exception):
    """A numeric option refused while parsing: ``fsmc-pin COMMAND: error: MESSAGE``, status 2.

    Not a ``ValueError``, so that argparse lets it through instead of writing
    its own message (which quotes the whole value, however long).
    """

    def __init__(self, command: str, message: str):
        super().__init__(message)
        self.command = command


# Bounds of the numeric options by name, for every command that has the option:
# (bound, unit). An option not listed here gets MAX_FLOAT_OPTION or MAX_INT_OPTION
# (--bandwidth too: the gain rule bounds it by the Nyquist rate of --dt).
# Only non-numbers, nan/inf and absurdly large values are refused at parsing; the
# command's own checks (> 0, a whole number of samples, the memory) come after,
# with their own messages.
_OPTION_BOUNDS = {
    "--duration": (limits.MAX_DURATION_S, "s"),
    "--dt": (limits.MAX_DT_S, "s"),
    "--samples": (limits.MAX_SAMPLES, ""),
    "--slotine-li-samples": (limits.MAX_SAMPLES, ""),
    "--seed": (limits.MAX_SEED, ""),
    "--dpi": (limits.MAX_DPI, "dots per inch"),
}
# Options whose non-finite values the library refuses itself, with a message the
# catalogue of hostile inputs already names; parsing lets nan/inf through for them.
_FINITE_CHECKED_LATER = {"--default-velocity"}


def _number_type(kind, command: str, option: str, bound, unit: str, finite: bool):
    """The argparse ``type`` of a numeric option: a number, finite, ``|x| <= bound``."""
    name = "int" if kind is int else "float"

    def parse(text: str):
        try:
            value = kind(text)
        except (ValueError, OverflowError):
            raise OptionRefused(
                command, f"{option} '{limits.quote(text)}': invalid {name} value"
            ) from None
        if finite and kind is float and not math.isfinite(value):
            raise OptionRefused(command, f"{option} {limits.quote(text)}: must be a finite number")
        if kind is float and not math.isfinite(value):
            return value
        try:
            shown = "2**63 - 1" if bound == 2**63 - 1 else None
            limits.check_at_most(value, bound, option, unit, magnitude=True, shown=shown)
        except InputError as exc:
            raise OptionRefused(command, str(exc)) from None
        return value

    parse.__name__ = name  # argparse names the type in its messages
    return parse


def bound_numeric_options(parser: argparse.ArgumentParser, command: str) -> None:
    """Give every ``type=int`` / ``type=float`` option of ``parser`` a bounded type.

    Applied to every command's parser by :func:`fsmc_pin.cli.build_parser`, so
    that no command takes a 700-digit count, an infinite time or ``nan``
    where nothing checks it later: the refusal is one line naming the option
    and the bound (:mod:`fsmc_pin.limits`). A custom type function is left
    alone.
    """
    for action in parser._actions:
        if action.type not in (int, float) or not action.option_strings:
            continue
        option = max(action.option_strings, key=len)
        default = limits.MAX_INT_OPTION if action.type is int else limits.MAX_FLOAT_OPTION
        bound, unit = _OPTION_BOUNDS.get(option, (default, ""))
        action.type = _number_type(
            action.type, command, option, bound, unit, option not in _FINITE_CHECKED_LATER
        )


def add_lock_option(
    parser, help="lock a joint (at 0, or at VALUE rad/m); repeatable, e.g. panda's fingers"
) -> None:
    """--lock JOINT[=VALUE], repeatable (``args.lock``, a list; :func:`parse_locks`)."""
    parser.add_argument("--lock", action="append", default=[], metavar="JOINT[=VALUE]", help=help)


def add_robot_options(parser, lock: bool = True) -> None:
    """--lock JOINT[=VALUE], --package-dir DIR and --repair R (repeatable).

    For :func:`robot_from_args`; ``lock=False`` leaves out --lock (a command
    that adds its own).
    """
    if lock:
        add_lock_option(parser)
    parser.add_argument(
        "--package-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="where package:// URIs resolve (searched first); repeatable",
    )
    parser.add_argument(
        "--repair",
        action="append",
        default=[],
        metavar="R[=VALUE]",
        help="repair an impossible or incomplete URDF, reported: balance_inertia, "
        "massless_links, bound_mass=KG, bound_inertia=KG_M2, inertia_from_geometry"
        "[=density:KG_M3|mass:KG], missing_effort=N, missing_velocity=V; repeatable "
        "(docs/arms.md)",
    )


def add_gain_rule_options(parser, velocity_help: str | None = None) -> None:
    """--controller/-c, --bandwidth HZ, --dt S and --velocity-limit V: the gain rule's inputs.

    For the commands that derive gains from the arm (``gains``, ``init``);
    ``velocity_help`` replaces the help of ``--velocity-limit``.
    """
    parser.add_argument(
        "--controller",
        "-c",
        action="append",
        default=None,
        metavar="NAME",
        help="controller spec (repeatable; default: every controller with a gain rule)",
    )
    parser.add_argument(
        "--bandwidth",
        type=float,
        default=None,
        metavar="HZ",
        help=f"closed-loop bandwidth of the gain rule [Hz] (default {DEFAULT_BANDWIDTH_HZ:g}, "
        "lowered per controller where a check at the sample time demands it; a bandwidth "
        "given is kept and its risks warned of; docs/tuning.md)",
    )
    parser.add_argument(
        "--dt", type=float, default=1e-3, metavar="S", help="sample time [s] (default 0.001)"
    )
    parser.add_argument(
        "--velocity-limit",
        metavar="V",
        help=velocity_help
        or "sample velocities in +-V [rad/s or m/s] instead of the URDF limits, for the "
        "Coriolis and friction bounds (one value or one per joint, comma separated)",
    )


@contextlib.contextmanager
def option_named(option: str, value, prefix: str):
    """Name ``OPTION VALUE`` in a library refusal of that value (text starting ``prefix``)."""
    try:
        yield
    except InputError as exc:
        if value is None or not str(exc).startswith(prefix):
            raise
        raise InputError(f"{option} {value}: {exc}") from None


def velocity_limit_named(args):
    """Name ``--velocity-limit V`` in the gain rule's refusal of those velocities."""
    return option_named("--velocity-limit", args.velocity_limit, "velocity limit")


def add_robot_arguments(parser) -> None:
    """ROBOT positional plus --lock JOINT (repeatable) and --package-dir DIR."""
    parser.add_argument(
        "robot", metavar="ROBOT", help="bundled name, example-robot-data name, or .urdf path"
    )
    add_robot_options(parser)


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


def lock_items(items) -> list[str]:
    """``--lock`` items, checked by :func:`parse_locks`, as ``"name"`` / ``"name=value"``."""
    return [k if v is None else f"{k}={v!r}" for k, v in parse_locks(items).items()]


def robot_from_args(args):
    """The Robot of the ROBOT, --lock, --package-dir and --repair options."""
    return load_robot(
        args.robot,
        locked_joints=parse_locks(args.lock),
        package_dirs=args.package_dir or None,
        repairs=args.repair,
    )


def format_table(headers, rows) -> str:
    """A plain-text table with columns padded to their widest cell."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


class _StderrHandler(logging.Handler):
    """Log records to the *current* ``sys.stderr`` (tests and pipes may replace it)."""

    def __init__(self, command: str):
        super().__init__()
        self.command = command

    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage()
        if record.name == PROGRESS.name and record.levelno == logging.INFO:
            return text
        return f"fsmc-pin {self.command}: {record.levelname.lower()}: {text}"

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except Exception:  # noqa: BLE001 - logging must never take the command down
            self.handleError(record)


def configure_logging(command: str, *, verbose: int = 0, quiet: bool = False, progress=None):
    """Route the library's logging to stderr for one command; returns a function that undoes it.

    ``quiet``: errors only, no progress. Default: warnings, and progress
    (``fsmc_pin.progress``) when ``progress`` is true, or is None and stderr
    is a terminal or ``verbose`` is set. ``verbose`` 1: every INFO message
    too; 2: DEBUG.
    """
    root = logging.getLogger("fsmc_pin")
    if progress is None and verbose > 0:
        progress = True
    show_progress = not quiet and progress_wanted(progress, sys.stderr)
    handler = _StderrHandler(command)
    saved = (root.level, root.propagate, PROGRESS.level)
    if quiet:
        level = logging.ERROR
    else:
        level = {0: logging.WARNING, 1: logging.INFO}.get(verbose, logging.DEBUG)
    root.setLevel(level)
    PROGRESS.setLevel(logging.INFO if show_progress else max(level, logging.WARNING))
    root.addHandler(handler)
    root.propagate = False  # one line per message, even if the caller configured the root logger

    def undo() -> None:
        root.removeHandler(handler)
        root.setLevel(saved[0])
        root.propagate = saved[1]
        PROGRESS.setLevel(saved[2])

    return undo


def parse_number_list(text, option):
    """One number or a comma-separated list of them, each finite and ``|x| <= MAX_FLOAT_OPTION``.

    A velocity box of 1e100 rad/s overflows the dynamics (numpy warnings, a
    singular SVD): it is refused here with the option and the bound.
    """
    if text is None:
        return None
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise InputError(
            f"{option} {limits.quote(text)}: not a number or a comma-separated list"
        ) from None
    for x in vals:
        if not math.isfinite(x):
            raise InputError(f"{option} {limits.quote(text)}: {x} is not a finite number")
    limits.check_at_most(vals, limits.MAX_FLOAT_OPTION, option, magnitude=True)
    return vals[0] if len(vals) == 1 else vals
