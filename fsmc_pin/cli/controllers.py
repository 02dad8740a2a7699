"""``fsmc-pin controllers``: every available controller (built-in, registered, entry points)."""

from __future__ import annotations

import json

from ..control.registry import available_controllers, resolve_controller
from ._common import format_table, json_ready

NAME = "controllers"
HELP = "list the available controllers: built-ins, plugins (entry points), or one spec"
ORDER = 25


def add_arguments(parser) -> None:
    parser.add_argument(
        "spec",
        nargs="*",
        metavar="SPEC",
        help="also describe these: a name, 'package.module:Class' or 'path/file.py:Class'",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")


def _param_text(p: dict) -> str:
    unit = f" [{p['unit']}]" if p["unit"] else ""
    return p["name"] + unit if p["required"] else f"{p['name']}={p['default']}{unit}"


def run(args) -> int:
    infos = available_controllers()
    seen = {i.name for i in infos}
    infos += [resolve_controller(s) for s in args.spec if s not in seen]
    rows = [info.describe() for info in infos]
    if args.json:
        print(json.dumps(json_ready(rows), indent=2, allow_nan=False))
        return 0
    table = [
        [
            r["name"],
            r["origin"],
            "yes" if r["model_based"] else "no",
            "yes" if r["compiled"] else "no",
            r["doc"],
        ]
        for r in rows
    ]
    print(format_table(["name", "origin", "model-based", "compiled", "what it is"], table))
    print()
    for r in rows:
        print(f"{r['name']}: " + ", ".join(_param_text(p) for p in r["parameters"]))
    return 0
