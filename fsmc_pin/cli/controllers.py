"""``fsmc-pin controllers``: every available controller (built-in, registered, entry points).

The ``compiled`` column says ``yes`` only for a law that has compiled, as its
source files are now, on this machine (a record in the law cache folder);
``not yet`` for a law never compiled (``--compile`` compiles those of the
SPECs given, else every one, on the paper's two-link arm or ``--robot``);
``no`` for a controller without a law or whose law does not compile
(``--json``'s ``compiled_why_not`` says which).
"""

from __future__ import annotations

import json

from ..control.binding import law_status
from ..control.registry import available_controllers, resolve_controller
from ..model.robot import load_robot
from ._common import format_table, json_ready

NAME = "controllers"
HELP = "list the available controllers: built-ins, plugins (entry points), or one spec"
ORDER = 25
_COMPILED = {True: "yes", False: "no", None: "not yet"}


def add_arguments(parser) -> None:
    parser.add_argument(
        "spec",
        nargs="*",
        metavar="SPEC",
        help="also describe these: a name, 'package.module:Class' or 'path/file.py:Class'",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument(
        "--compile",
        action="store_true",
        help="compile each law not compiled yet: of the SPECs given, else of every listed "
        "controller (each built from its defaults or its gain rule)",
    )
    parser.add_argument(
        "--robot", default="two_link_payload", help="arm --compile builds on (default: %(default)s)"
    )


def _param_text(p: dict) -> str:
    unit = f" [{p['unit']}]" if p["unit"] else ""
    return p["name"] + unit if p["required"] else f"{p['name']}={p['default']}{unit}"


def _compile(infos, robot_spec) -> dict:
    """Compile the laws not compiled yet; name -> why it could not be built (if so)."""
    from ..testing import check_controller

    robot, why = load_robot(robot_spec), {}
    for info in infos:
        if law_status(info.cls)[0] is None:
            report = check_controller(
                info.cls, robot, rules=["law-compiles"], raise_on_failure=False
            )
            if report.results[0].status == "skip":
                why[info.name] = report.results[0].detail
    return why


def run(args) -> int:
    infos = available_controllers()
    seen = {i.name for i in infos}
    infos += [resolve_controller(s) for s in args.spec if s not in seen]
    asked = [resolve_controller(s) for s in args.spec]
    unbuilt = _compile(asked or infos, args.robot) if args.compile else {}
    rows = [info.describe() for info in infos]
    for r in rows:
        if r["name"] in unbuilt and r["compiled"] is None:
            r["compiled_why_not"] = f"--compile could not build it: {unbuilt[r['name']]}"
    if args.json:
        print(json.dumps(json_ready(rows), indent=2, allow_nan=False))
        return 0
    table = [
        [
            r["name"],
            r["origin"],
            "yes" if r["model_based"] else "no",
            _COMPILED[r["compiled"]],
            r["doc"],
        ]
        for r in rows
    ]
    print(format_table(["name", "origin", "model-based", "compiled", "what it is"], table))
    print()
    for r in rows:
        print(f"{r['name']}: " + ", ".join(_param_text(p) for p in r["parameters"]))
    return 0
