"""``fsmc-pin check-controller SPEC [--robot ROBOT]``: the controller contract, checked.

Runs :func:`fsmc_pin.testing.check_controller` on each SPEC (a built-in's
name, ``module:Class``, ``file.py:Class``, an entry point; ``--builtins``
adds every built-in) and prints one line per rule: ``pass``, ``fail`` (with
why) or ``skip`` (with why). Exit status 0 if every rule of every
controller passed or was skipped, 1 if one failed, 2 if a SPEC, the robot or
an option cannot be used.
"""

from __future__ import annotations

import json

from ..control.registry import CONTROLLERS
from ..errors import InputError
from ..testing import RULES, check_controller
from ._common import add_robot_options, json_ready, robot_from_args

__all__ = ["NAME", "HELP", "ORDER", "add_arguments", "run"]

NAME = "check-controller"
HELP = "check a controller (yours or a built-in) against the controller contract"
ORDER = 26


def add_arguments(parser) -> None:
    parser.add_argument(
        "specs",
        nargs="*",
        metavar="SPEC",
        help="controller: registry name, module:Class, file.py:Class or entry point",
    )
    parser.add_argument("--builtins", action="store_true", help="also check every built-in")
    parser.add_argument(
        "--robot",
        default="two_link_payload",
        help="arm to check on: bundled name, example-robot-data name or .urdf path "
        "(default: two_link_payload)",
    )
    add_robot_options(parser)
    parser.add_argument(
        "--params",
        metavar="JSON",
        help="constructor parameters as a JSON object, e.g. '{\"kp\": 50}' "
        "(default: its defaults, else its gain rule)",
    )
    parser.add_argument(
        "--rule",
        action="append",
        choices=list(RULES),
        metavar="RULE",
        help="run only this rule (repeatable): " + ", ".join(RULES),
    )
    parser.add_argument("--json", action="store_true", help="print the reports as JSON")


def _params(text):
    if text is None:
        return None
    try:
        params = json.loads(text)
    except ValueError as exc:
        raise InputError(f"--params {text!r}: not JSON ({exc})") from None
    if not isinstance(params, dict):
        raise InputError(f"--params {text!r}: must be a JSON object of parameters")
    return params


def run(args) -> int:
    specs = list(args.specs) + (sorted(CONTROLLERS) if args.builtins else [])
    if not specs:
        raise InputError("give a controller SPEC (or --builtins)")
    params = _params(args.params)
    robot = robot_from_args(args)
    reports = [
        check_controller(s, robot, params=params, rules=args.rule, raise_on_failure=False)
        for s in specs
    ]
    if args.json:
        print(json.dumps(json_ready([r.to_dict() for r in reports]), indent=2, allow_nan=False))
    else:
        for r in reports:
            print(r)
        failed = [r.controller for r in reports if not r.ok]
        print(
            f"{len(reports) - len(failed)} of {len(reports)} controllers keep the contract"
            + (f"; broken: {', '.join(failed)}" if failed else "")
        )
    return 0 if all(r.ok for r in reports) else 1
