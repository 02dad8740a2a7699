"""The Markdown tables of the reproduction, from its summary (:func:`~.summary.summarize`).

Each ``render_*`` returns one table with its legend, as written to
``<name>.md`` and included in ``report.md``. Every dimensional cell carries
its unit, per joint (:func:`~fsmc_pin.sim.plotting.joint_unit`): rad and N m
for a revolute joint, m and N for a prismatic one (the SCARA's joint 3).
"""

from __future__ import annotations

from ...sim.plotting import joint_unit
from ..markdown import md_table
from .experiment import (
    CLAIMS,
    CONTEXT_CONTROLLERS,
    FAST_DT,
    LABELS,
    MAIN_CONTROLLERS,
    ROBOTS,
    short_title,
)

__all__ = [
    "fmt_joints",
    "yes_no",
    "render_table3",
    "render_context",
    "render_claims",
    "render_vs_boundary_layer",
    "render_sensitivity",
]


def fmt_joints(values, fmt="{:.4g}", units=None) -> str:
    """Per-joint values joined by " / " (None: "never"; no values: "-").

    ``units``: one unit per joint written after each value (``0.1 rad s / 0.02 m s``).
    """
    if values is None:
        return "-"
    units = list(units or ())
    if len(units) != len(values):
        units = [""] * len(values)
    return " / ".join(
        "never" if v is None else (fmt.format(v) + (f" {u}" if u else ""))
        for v, u in zip(values, units)
    )


def _units(rob, quantity: str) -> list[str]:
    """The unit of ``quantity`` on each joint of a robot of the summary."""
    names = rob["joint_names"] or []
    types = rob["joint_types"] or [None] * len(names)
    return [joint_unit(quantity, t) for t in types]


def yes_no(h) -> str:
    """A claim's outcome as a table cell: yes, no, n/a (None)."""
    return "n/a" if h is None else ("yes" if h else "no")


def render_table3(summary) -> str:
    """Table 3 rebuilt: IAE, chattering index, effort per joint of FSMC and SMC, with units."""
    head = [
        "robot",
        "joint",
        "IAE FSMC",
        "IAE SMC",
        "FSMC / SMC",
        "chattering index FSMC",
        "chattering index SMC",
        "effort FSMC",
        "effort SMC",
    ]
    rows = []
    for key, rob in summary["robots"].items():
        f, s = rob["controllers"]["fsmc"], rob["controllers"]["smc"]
        names = rob["joint_names"] or []
        iae_u, ci_u, eff_u = (_units(rob, q) for q in ("iae", "chattering_index", "effort"))
        for j, name in enumerate(names):
            if "iae" not in f or "iae" not in s:
                rows.append([key, name, "diverged"])
                continue
            rows.append(
                [
                    short_title(key),
                    name,
                    f"{f['iae'][j]:.4g} {iae_u[j]}",
                    f"{s['iae'][j]:.4g} {iae_u[j]}",
                    f"{f['iae'][j] / s['iae'][j]:.3g}",
                    f"{f['chattering_index'][j]:.3g} {ci_u[j]}",
                    f"{s['chattering_index'][j]:.3g} {ci_u[j]}",
                    f"{f['effort'][j]:.4g} {eff_u[j]}",
                    f"{s['effort'][j]:.4g} {eff_u[j]}",
                ]
            )
    lines = [md_table(head, rows), ""]
    lines.append(
        "IAE = int |qd - q| dt (eq. 32) [rad s; m s for a prismatic joint]; chattering "
        "index = total variation of the applied torque per second [N m/s; N/s]; effort = "
        "int tau^2 dt [N^2 m^2 s; N^2 s]."
    )
    return "\n".join(lines) + "\n"


def render_context(summary) -> str:
    """Every controller's IAE, chattering index, high-frequency share, effort, settling time."""
    head = [
        "robot",
        "controller",
        "IAE per joint",
        "chattering index per joint",
        "share > 10 Hz",
        "effort per joint",
        "settling [s]",
    ]
    rows = []
    for key, rob in summary["robots"].items():
        for label in MAIN_CONTROLLERS + CONTEXT_CONTROLLERS:
            c = rob["controllers"][label]
            name = short_title(key)
            if "iae" not in c:
                rows.append([name, LABELS.get(label, label), "diverged"])
                continue
            rows.append(
                [
                    name,
                    LABELS.get(label, label),
                    fmt_joints(c["iae"], units=_units(rob, "iae")),
                    fmt_joints(c["chattering_index"], "{:.3g}", _units(rob, "chattering_index")),
                    fmt_joints(c["hf_power_share"], "{:.2f}"),
                    fmt_joints(c["effort"], units=_units(rob, "effort")),
                    fmt_joints(c["settling_time"], "{:.2f}"),
                ]
            )
    lines = [md_table(head, rows), ""]
    lines.append(
        "Per-joint values separated by ' / ' (N, not N m, for a prismatic joint); share "
        "> 10 Hz is a fraction of the torque's power. Settling: |e| < "
        f"{summary['thresholds']['band']:g} "
        "rad (m) from then on; never = still outside the band at the end."
    )
    return "\n".join(lines) + "\n"


def render_claims(summary) -> str:
    """Per claim: our number and whether it holds on each robot, and its verdict."""
    head = ["claim", "two-link: our number", "holds", "SCARA: our number", "holds", "verdict"]
    rows = []
    for c in summary["claims"].values():
        pr = c["per_robot"]
        cells = [c["claim"]]
        for key in ROBOTS:
            p = pr.get(key, {"value": "-", "holds": None})
            cells += [p["value"], yes_no(p["holds"])]
        rows.append([*cells, f"**{c['verdict']}**"])
    lines = [md_table(head, rows), ""]
    for c in summary["claims"].values():
        if c["changes_under"]:
            lines.append(
                f"* {c['claim']}: the verdict changes under " + ", ".join(c["changes_under"])
            )
        elif c["per_robot_changes"]:
            lines.append(
                f"* {c['claim']}: the verdict stands, though one robot's outcome changes under "
                + ", ".join(c["per_robot_changes"])
            )
    return "\n".join(lines) + "\n"


def render_vs_boundary_layer(summary) -> str:
    """The FSMC against the boundary-layer SMC (tuned phi), one row per robot."""
    th = summary["thresholds"]
    head = [
        "robot",
        "IAE ratio FSMC : SMC-BL per joint",
        "share > 10 Hz after the start: FSMC; SMC-BL",
        "TV(tau)/s after the start: FSMC; SMC-BL",
        "effort FSMC / SMC-BL after the start",
        "FSMC tracks better",
        "both chattering-free",
    ]
    rows = []
    for key, c in summary["vs_boundary_layer"].items():
        name = short_title(key)
        rob = summary.get("robots", {}).get(key)
        ci_u = _units(rob, "chattering_index") if rob else None
        if c is None:
            rows.append([name, "diverged"])
            continue
        rows.append(
            [
                name,
                fmt_joints(c["iae_ratio"], "{:.2f}"),
                f"{fmt_joints(c['hf_fsmc'], '{:.2f}')}; {fmt_joints(c['hf_bl'], '{:.2f}')}",
                f"{fmt_joints(c['ci_fsmc'], '{:.3g}', ci_u)}; "
                f"{fmt_joints(c['ci_bl'], '{:.3g}', ci_u)}",
                fmt_joints(c["effort_ratio_late"], "{:.2f}"),
                yes_no(c["fsmc_better_iae"]),
                yes_no(c["fsmc_chattering_free"] and c["bl_chattering_free"]),
            ]
        )
    phi = summary.get("smc_bl_phi", {})
    lines = [md_table(head, rows), ""]
    lines.append(
        "Not a claim of the paper: is the FSMC's freedom from chattering better than the "
        "textbook fix, SMC with sgn(s) replaced by sat(s / phi)? phi = "
        + ", ".join(f"{v} ({short_title(k)})" for k, v in phi.items())
        + " rad/s, chosen by its own study blind to the FSMC (docs/tuning.md). "
        f"'After the start': over [{th['t_start']:g} s, T]; chattering-free: share "
        f"< {th['hf_max']:g}."
    )
    return "\n".join(lines) + "\n"


def _iae_units(summary, key: str):
    rob = summary.get("robots", {}).get(key)
    return _units(rob, "iae") if rob else None


def render_sensitivity(summary) -> str:
    """Per variant and robot: the IAE of FSMC and SMC and whether each claim holds."""
    keys = list(CLAIMS)
    rows = [
        [
            row["variant"],
            short_title(row["robot"]),
            fmt_joints(row["iae_fsmc"], "{:.3g}", _iae_units(summary, row["robot"])),
            fmt_joints(row["iae_smc"], "{:.3g}", _iae_units(summary, row["robot"])),
            *(yes_no(row["claims"][k]["holds"]) for k in keys),
        ]
        for row in summary["sensitivity"]
    ]
    lines = [md_table(["variant", "robot", "IAE FSMC", "IAE SMC", *keys], rows), ""]
    lines.append(
        "Columns iae .. robust: does the claim hold for that robot under that variant "
        "(definitions above). Variants: mp = payload mass [kg]; Fc = SCARA Coulomb "
        "coefficient; <param>x<f> = the FSMC parameter at f times the value in use; "
        f"dt={FAST_DT * 1e3:g}ms = controller sample time {FAST_DT * 1e3:g} ms (10 kHz) "
        "instead of 1 ms, with "
        + ", ".join(
            f"{n} RK4 step(s) per sample ({short_title(k)})"
            for k, n in summary.get("fast_substeps", {}).items()
        )
        + ", so that the integration step is no coarser than at 1 kHz; FSMC and SMC only. "
        "Normalization variants rerun only the FSMC (SMC does not use them)."
    )
    return "\n".join(lines) + "\n"
