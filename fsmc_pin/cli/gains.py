"""``fsmc-pin gains ROBOT``: every controller's gains by the blind gain rule.

Thin over :func:`fsmc_pin.analysis.gains.suggest_gains`: the arm's scales are
sampled once (as ``fsmc-pin check`` samples), then each controller class's
``suggest_params`` turns them into its constructor's parameters. ``--toml``
prints ``[controllers.NAME]`` tables ready to paste into a scenario, NAME the
controller's registry name (``Controller.name``: ``fsmc``, ``terminal_smc``),
the label a scenario's ``fsmc-pin run --controller NAME`` selects; the rule
is documented in docs/tuning.md ("The blind gain rule"). Each gain set is
checked at the sample time and against the effort limits
(:func:`fsmc_pin.analysis.gains.checked_gains`, docs/tuning.md "Checks at the
sample time"): a controller's default bandwidth is lowered where a check
demands it (said on stdout), and each risk left is a warning on stderr.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from ..analysis.gains import checked_gains, has_gain_rule
from ..control.registry import available_controllers, controller_parameters, resolve_controller
from ..errors import InputError
from ..files import escape_undecodable, toml_key, toml_string
from ..studies.scenarios import controller_label
from ._common import (
    add_gain_rule_options,
    add_robot_arguments,
    format_table,
    json_ready,
    option_named,
    parse_number_list,
    robot_from_args,
    velocity_limit_named,
)

__all__ = ["HELP", "NAME", "ORDER", "add_arguments", "run", "table_label", "toml_tables"]

NAME = "gains"
HELP = "suggest every controller's gains for an arm by the blind gain rule (docs/tuning.md)"
ORDER = 25


def add_arguments(parser) -> None:
    add_robot_arguments(parser)
    add_gain_rule_options(parser)
    parser.add_argument(
        "--disturbance-bound",
        metavar="D",
        help="a bound on the external disturbance [N m or N] that the switching gains must "
        "also cover (one value or one per joint, comma separated; default none)",
    )
    out = parser.add_mutually_exclusive_group()
    out.add_argument(
        "--toml", action="store_true", help="print [controllers.NAME] tables for a scenario"
    )
    out.add_argument(
        "--json", action="store_true", help="print JSON: scales, gains, bandwidths and checks"
    )


def table_label(spec: str) -> str:
    """The ``[controllers.LABEL]`` of a spec: its class's registry name (``Controller.name``).

    The label :meth:`~fsmc_pin.studies.scenarios.Scenario.add_controller`
    gives the spec (:func:`~fsmc_pin.studies.scenarios.controller_label`):
    ``fsmc`` for ``fsmc`` and for ``fsmc_pin.control:AdaptiveFSMC``,
    ``terminal_smc`` for ``examples/own_controller/terminal_smc.py:TerminalSMC``.

    Raises
    ------
    ControllerError
        If the spec cannot be resolved.
    """
    return controller_label(resolve_controller(spec).cls)


def _relative_file(spec: str) -> bool:
    """Whether ``spec`` is ``file.py:Class`` with a relative path (a scenario reads it so)."""
    where = spec.rpartition(":")[0]
    return where.endswith(".py") and not Path(where).expanduser().is_absolute()


def _num(x: float) -> str:
    """A float in TOML: 6 significant digits, always a float literal."""
    text = f"{x:.6g}"
    return text if any(c in text for c in ".en") else text + ".0"


def _toml_value(value, what: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return toml_string(value, what)
    if isinstance(value, list):
        return "[" + ", ".join(_num(v) for v in value) + "]"
    return _num(value)


def _comment(text: str) -> str:
    """``text`` as TOML comment lines: control characters and undecodable bytes shown escaped.

    A comment may hold any character but a control character (tab aside);
    a file name that is not UTF-8 is shown as its bytes (``\\xff``).
    """
    lines = escape_undecodable(text).split("\n")
    return "\n".join(
        "# " + re.sub(r"[\x00-\x08\x0a-\x1f\x7f]", lambda m: f"\\x{ord(m.group()):02x}", ln)
        for ln in lines
    )


def _table_labels(specs) -> dict[str, str]:
    """Table name -> spec; two specs with one table name are refused (TOML allows one table)."""
    labels: dict[str, str] = {}
    for spec in specs:
        toml_string(spec, "--controller")  # a spec TOML cannot hold is refused first
        label = table_label(spec)
        if label in labels:
            raise InputError(
                f"--controller {labels[label]} and --controller {spec} both make the table "
                f"[controllers.{label}]: give only one of them"
            )
        labels[label] = spec
    return labels


def toml_tables(gains: dict, header: str = "", comments: dict | None = None) -> str:
    """``{controller spec: params}`` as ``[controllers.NAME]`` tables (TOML text).

    NAME is the controller's registry name (:func:`table_label`), each table
    holds ``controller = SPEC`` and the parameters: the tables a scenario's
    ``[controllers]`` holds (:mod:`fsmc_pin.studies.scenarios`). A relative
    ``file.py`` path is kept as given, with a comment: a scenario resolves it
    against its own folder. Every string is a TOML basic string
    (:func:`fsmc_pin.files.toml_string`), every key bare or quoted
    (:func:`fsmc_pin.files.toml_key`), so that the text always parses.
    ``comments`` (spec -> text) puts a comment line above a spec's table.

    Raises
    ------
    InputError
        If two specs have the same registry name (``a.py:PD`` and
        ``b.py:PD``, or ``fsmc`` and ``fsmc_pin.control:AdaptiveFSMC``), or
        a spec is not valid UTF-8 (a file name in another encoding), naming them.
    ControllerError
        If a spec cannot be resolved.
    """
    lines = [_comment(header)] if header else []
    for label, spec in _table_labels(gains).items():
        lines.append("")
        if comments and comments.get(spec):
            lines.append(_comment(comments[spec]))
        lines.append(f"[controllers.{toml_key(label, 'controller name')}]")
        line = f"controller = {toml_string(spec, '--controller')}"
        if _relative_file(spec):
            line += "  # relative to the scenario file's folder"
        lines.append(line)
        for key, value in gains[spec].items():
            what = f"controller '{spec}': parameter"
            lines.append(f"{toml_key(key, what)} = {_toml_value(value, f'{what} {key!r}')}")
    return "\n".join(lines).lstrip("\n") + "\n"


def _cell(value) -> str:
    if isinstance(value, list):
        return " ".join(f"{v:.4g}" for v in value)
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _specs(args) -> list[str]:
    if args.controller:
        return list(dict.fromkeys(args.controller))
    return [info.name for info in available_controllers() if has_gain_rule(info.cls)]


def _velocity_line(rule) -> str:
    """The velocity box of the |H| and |N q'| bounds (the Coriolis bound grows as its square)."""
    v = rule.scales.velocity_limit
    return (
        f"velocity box of the |H| and |N q'| bounds: +-{_cell(v.tolist())} rad/s or m/s "
        f"({rule.velocity_source})"
    )


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _checks_lines(rule) -> list[str]:
    checks = rule.checks
    failed = sum(not c.passed for c in checks)
    lines = [f'checks at dt = {rule.dt:g} s (docs/tuning.md, "Checks at the sample time"):']
    lines += [f"  {note}" for note in rule.notes]
    lines.append(
        f"  {len(checks) - failed} of {len(checks)} checks pass"
        + (f"; {_count(len(rule.risks), 'risk')} left, warned of on stderr" if failed else "")
    )
    return lines


def run(args) -> int:
    specs = _specs(args)
    if args.toml:
        _table_labels(specs)  # a clash is refused before the arm is sampled
    robot = robot_from_args(args)
    vlim = parse_number_list(args.velocity_limit, "--velocity-limit")
    dist = parse_number_list(args.disturbance_bound, "--disturbance-bound")
    named = option_named("--disturbance-bound", args.disturbance_bound, "disturbance bound")
    with velocity_limit_named(args), named:
        rule = checked_gains(
            robot,
            specs,
            bandwidth=args.bandwidth,
            dt=args.dt,
            velocity_limits=vlim,
            disturbance_bound=dist,
        )
    scales, gains = rule.scales, rule.gains
    asked = "given" if rule.bandwidth_explicit else "the default"
    header = (
        f"fsmc-pin gains {args.robot}: blind gain rule (docs/tuning.md), "
        f"bandwidth {rule.bandwidth_hz:g} Hz ({asked}; omega = {scales.bandwidth_rad_s:.4g} "
        f"rad/s), dt {args.dt:g} s"
        + ("" if vlim is None else f", velocity limit {args.velocity_limit} rad/s or m/s")
        + ("" if dist is None else f", disturbance bound {args.disturbance_bound} N m or N")
    )
    if args.toml:
        notes = f"\n{_velocity_line(rule)}" + "".join(f"\n{n}" for n in rule.notes)
        comments = {
            spec: f"bandwidth {e.bandwidth_hz:g} Hz (lowered from {e.lowered_from_hz:g} Hz)"
            for spec, e in rule.controllers.items()
            if e.lowered_from_hz is not None
        }
        print(toml_tables(gains, header + notes, comments), end="")
        return 0
    if args.json:
        doc = {
            "robot": robot.name,
            "joints": robot.joint_names,
            "bandwidth_hz": rule.bandwidth_hz,
            "omega": scales.bandwidth_rad_s,
            "dt": args.dt,
            "scales": {k: v for k, v in vars(scales).items() if k not in ("bandwidth_rad_s", "dt")},
            "controllers": gains,
            **rule.as_dict(),
        }
        print(json.dumps(json_ready(doc), indent=2, allow_nan=False))
        return 0
    print(header)
    print(f"joints: {', '.join(robot.joint_names)}")
    print()
    rows = []
    for spec, params in gains.items():
        units = {p["name"]: p["unit"] for p in controller_parameters(resolve_controller(spec).cls)}
        bw = f"{rule.controllers[spec].bandwidth_hz:g}"
        for key, value in params.items():
            rows.append([spec, bw, key, units.get(key) or "-", _cell(value)])
    headers = ["controller", "bandwidth [Hz]", "parameter", "unit", "value (per joint)"]
    print(format_table(headers, rows))
    print()
    print("\n".join(_checks_lines(rule)))
    print(_velocity_line(rule))
    print(
        "scales: inertia max "
        + _cell(scales.inertia_max.tolist())
        + f", |G| max {_cell(scales.gravity_max.tolist())}"
        + f", |H| max {_cell(scales.friction_max.tolist())}"
        + f", |N q'| max {_cell(scales.coriolis_max.tolist())}"
        + f", min eig M {scales.eig_min:.4g}"
    )
    return 0
