"""``fsmc-pin scenarios [NAME]``: the bundled scenarios, or one of them as its TOML file.

Without NAME, one line per bundled scenario: its name and its description
(its robot and controllers if the description is empty). With NAME, the
scenario's TOML file exactly as shipped (every key commented), on stdout:
``fsmc-pin scenarios paper_two_link > my.toml`` gives a file to edit and run
with ``fsmc-pin run my.toml``. The files are the package's data
(:func:`fsmc_pin.studies.scenarios.bundled_scenario_text`), found from an
installed wheel as from the repository.
"""

from __future__ import annotations

import json
import sys

from ..errors import InputError
from ..studies.scenarios import bundled_scenario_text, bundled_scenarios, load_scenario
from ._common import json_ready

__all__ = ["NAME", "HELP", "ORDER", "add_arguments", "run", "scenario_rows"]

NAME = "scenarios"
HELP = "list the bundled scenarios, or print one as a TOML file to edit and run"
ORDER = 28


def add_arguments(parser) -> None:
    parser.add_argument(
        "name",
        nargs="?",
        metavar="NAME",
        help="print this bundled scenario's TOML file verbatim (e.g. "
        "'fsmc-pin scenarios paper_two_link > my.toml', then 'fsmc-pin run my.toml')",
    )
    parser.add_argument("--json", action="store_true", help="print the list as JSON")


def _summary(sc) -> str:
    """The scenario's description, else its robot and controllers."""
    text = " ".join(sc.description.split())
    return text or f"robot {sc.robot['spec']}, controllers {', '.join(sc.controllers)}"


def scenario_rows() -> list[dict]:
    """One dict per bundled scenario: name, description, robot, duration [s], controllers."""
    rows = []
    for name in bundled_scenarios():
        sc = load_scenario(name)
        rows.append(
            {
                "name": name,
                "description": _summary(sc),
                "robot": sc.robot["spec"],
                "duration": sc.duration,
                "controllers": list(sc.controllers),
            }
        )
    return rows


def run(args) -> int:
    if args.name is not None:
        if args.json:
            raise InputError("--json lists the scenarios: give it without NAME")
        sys.stdout.write(bundled_scenario_text(args.name))
        return 0
    rows = scenario_rows()
    if args.json:
        print(json.dumps(json_ready(rows), indent=2, allow_nan=False))
        return 0
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        print(f"{r['name']:<{width}}  {r['description']}")
    return 0
