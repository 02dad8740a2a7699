"""``fsmc-pin run SCENARIO``: simulate a scenario's controllers, print metrics, save results."""

from __future__ import annotations

import json
import time
from pathlib import Path

from ..errors import InputError
from ..studies.scenarios import load_scenario
from ._common import format_table, write_json

NAME = "run"
HELP = "simulate the controllers of a scenario, print a metrics table, save the results"
ORDER = 30


def add_arguments(parser) -> None:
    parser.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="a bundled scenario name (paper_two_link, paper_scara) or a scenario .toml file",
    )
    parser.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="NAME",
        help="a controller label of the scenario, or any controller spec ('name', "
        "'module:Class', 'file.py:Class') run with its default parameters "
        "(repeatable; default: all of the scenario's)",
    )
    parser.add_argument(
        "--out",
        default="results",
        metavar="DIR",
        help="folder for <scenario>_<controller>.npz and summary.json (default: results)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print a machine-readable summary instead of a table"
    )
    parser.add_argument(
        "--duration", type=float, default=None, metavar="T", help="simulated time [s] (override)"
    )


def _fmt(values) -> str:
    return " ".join(f"{x:.4g}" for x in values)


def run(args) -> int:

    scenario = load_scenario(args.scenario)
    labels = [
        c if c in scenario.controllers else scenario.add_controller(c) for c in args.controller
    ] or list(scenario.controllers)
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration {args.duration}: must be > 0 [s]")
    out = Path(args.out)
    summary = {
        "scenario": scenario.name,
        "source": scenario.source,
        "duration": scenario.duration if args.duration is None else args.duration,
        "controllers": {},
    }
    for label in labels:
        t0 = time.perf_counter()
        result = scenario.run(label, duration=args.duration)
        wall = time.perf_counter() - t0
        m = result.metrics()
        path = result.save(out / f"{scenario.name}_{label}.npz")
        sat = result.metadata["saturation"]
        summary["controllers"][label] = {
            "controller": result.metadata["controller"]["name"],
            "engine": result.metadata["simulate"]["engine"],
            "engine_fallback": result.metadata["simulate"]["engine_fallback"],
            **m,
            "saturated": sat["hit"],
            "saturation_fraction": sat["fraction"],
            "wall_time_s": result.metadata["wall_time_s"],
            "total_time_s": wall,
            "result_file": str(path),
        }
    write_json(out / f"{scenario.name}_summary.json", summary)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    joints = result.joint_names
    print(f"scenario {scenario.name}: {scenario.description}")
    print(f"duration {summary['duration']:g} s, joints: {', '.join(joints)}")
    print()
    rows = []
    for label, s in summary["controllers"].items():
        rows.append(
            [
                label,
                _fmt(s["iae"]),
                _fmt(s["max_abs_error"]),
                _fmt(s["effort"]),
                _fmt(s["chattering_index"]),
                _fmt(s["hf_power_share"]),
                "yes" if s["saturated"] else "no",
                s["engine"],
                f"{s['wall_time_s']:.2f}",
            ]
        )
    headers = [
        "controller",
        "IAE [per joint]",
        "max|e|",
        "effort int tau^2",
        "TV(tau)/s",
        f"share>{m['cutoff_hz']:g}Hz",
        "saturated",
        "engine",
        "wall s",
    ]
    print(format_table(headers, rows))
    print()
    print(f"results written to {out}/")
    return 0
