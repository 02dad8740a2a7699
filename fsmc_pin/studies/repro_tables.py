"""The Markdown tables of the reproduction, from its summary (:func:`~.repro_summary.summarize`).

Each ``render_*`` returns one table with its legend, as written to
``<name>.md`` and included in ``report.md``.
"""

from __future__ import annotations

from .markdown import md_table
from .repro_experiment import (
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


def fmt_joints(values, fmt="{:.4g}") -> str:
    """Per-joint values joined by " / " (None: "never"; no values: "-")."""
    if values is None:
        return "-"
    return " / ".join("never" if v is None else fmt.format(v) for v in values)


def yes_no(h) -> str:
    """A claim's outcome as a table cell: yes, no, n/a (None)."""
    return "n/a" if h is None else ("yes" if h else "no")


def _unit(joint_type) -> str:
    """Unit of a joint's IAE."""
    return "m s" if joint_type and "prismatic" in str(joint_type).lower() else "rad s"


def render_table3(summary) -> str:
    """Table 3 rebuilt: IAE [rad s or m s] per joint of FSMC and SMC, chattering index, effort."""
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
        types = rob["joint_types"] or [None] * len(names)
        for j, name in enumerate(names):
            if "iae" not in f or "iae" not in s:
                rows.append([key, name, "diverged"])
                continue
            rows.append(
                [
                    short_title(key),
                    name,
                    f"{f['iae'][j]:.4g} {_unit(types[j])}",
                    f"{s['iae'][j]:.4g} {_unit(types[j])}",
                    f"{f['iae'][j] / s['iae'][j]:.3g}",
                    f"{f['chattering_index'][j]:.3g}",
                    f"{s['chattering_index'][j]:.3g}",
                    f"{f['effort'][j]:.4g}",
                    f"{s['effort'][j]:.4g}",
                ]
            )
    lines = [md_table(head, rows), ""]
    lines.append(
        "IAE = int |qd - q| dt (eq. 32); chattering index = total variation of the applied "
        "torque per second [N m/s]; effort = int tau^2 dt [N^2 m^2 s]."
    )
    return "\n".join(lines) + "\n"


def render_context(summary) -> str:
    """Every controller's IAE, chattering index, high-frequency share, effort, settling time."""
    head = [
        "robot",
        "controller",
        "IAE per joint",
        "chattering index [N m/s]",
        "share > 10 Hz",
        "effort per joint",
        "settling (s)",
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
                    fmt_joints(c["iae"]),
                    fmt_joints(c["chattering_index"], "{:.3g}"),
                    fmt_joints(c["hf_power_share"], "{:.2f}"),
                    fmt_joints(c["effort"]),
                    fmt_joints(c["settling_time"], "{:.2f}"),
                ]
            )
    lines = [md_table(head, rows), ""]
    lines.append(
        f"Per-joint values separated by ' / '. Settling: |e| < {summary['thresholds']['band']:g} "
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
        if c is None:
            rows.append([name, "diverged"])
            continue
        rows.append(
            [
                name,
                fmt_joints(c["iae_ratio"], "{:.2f}"),
                f"{fmt_joints(c['hf_fsmc'], '{:.2f}')}; {fmt_joints(c['hf_bl'], '{:.2f}')}",
                f"{fmt_joints(c['ci_fsmc'], '{:.3g}')}; {fmt_joints(c['ci_bl'], '{:.3g}')}",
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


def render_sensitivity(summary) -> str:
    """Per variant and robot: the IAE of FSMC and SMC and whether each claim holds."""
    keys = list(CLAIMS)
    rows = [
        [
            row["variant"],
            short_title(row["robot"]),
            fmt_joints(row["iae_fsmc"], "{:.3g}"),
            fmt_joints(row["iae_smc"], "{:.3g}"),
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
