"""Beyond the paper: is a model-free, chattering-free controller better than the model-based SMC?

The question, asked of every controller of the bundled paper scenarios on
the same runs as Table 3 (perturbed plant, the paper's disturbance, 1 kHz):
is it model-free, is it chattering-free (share of torque power above 10 Hz
below ``hf_max`` over [t_start, T] on every joint), and is its IAE below the
model-based SMC's on every joint of both arms? The gains are the scenarios':
the paper's where a controller uses them with the same meaning, the blind
gain rule (docs/tuning.md) for the rest; none was searched for a winner.
"""

from __future__ import annotations

import numpy as np

from ...control.registry import resolve_controller
from ..markdown import md_table
from ..scenarios import load_scenario
from .experiment import ROBOTS, short_title

__all__ = ["beyond_rows", "render_beyond", "beyond_answer"]


def _model_based(robot_key: str, label: str) -> bool:
    sc = load_scenario(ROBOTS[robot_key][0])
    info = resolve_controller(sc.controllers[label]["controller"], base_dir=sc.base_dir)
    return bool(getattr(info.cls, "model_based", False))


def beyond_rows(summary) -> list[dict]:
    """One dict per controller (but SMC) run on both arms: the three tests and their numbers."""
    rob = summary["robots"]
    hf_max = summary["thresholds"]["hf_max"]
    labels = [lab for lab in rob[next(iter(ROBOTS))]["controllers"] if lab != "smc"]
    rows = []
    for label in labels:
        per = {}
        for key in ROBOTS:
            c, s = rob[key]["controllers"].get(label), rob[key]["controllers"].get("smc")
            if not c or not s or c.get("iae") is None or s.get("iae") is None:
                break
            ratio = np.asarray(c["iae"]) / np.asarray(s["iae"])
            per[key] = {"ratio": ratio.tolist(), "hf": c.get("hf_power_share_late")}
        if len(per) < len(ROBOTS) or any(p["hf"] is None for p in per.values()):
            continue  # diverged or too short for the after-start window
        hf_worst = max(max(p["hf"]) for p in per.values())
        rows.append(
            {
                "controller": label,
                "model_based": _model_based(next(iter(ROBOTS)), label),
                "hf_max_after_start": hf_worst,
                "chattering_free": hf_worst < hf_max,
                "iae_ratio": {k: p["ratio"] for k, p in per.items()},
                "beats_smc_everywhere": all(max(p["ratio"]) < 1.0 for p in per.values()),
            }
        )
    return rows


def beyond_answer(rows) -> list[str]:
    """The controllers that pass all three tests (model-free, chattering-free, better IAE)."""
    return [
        r["controller"]
        for r in rows
        if not r["model_based"] and r["chattering_free"] and r["beats_smc_everywhere"]
    ]


def _yes(x: bool) -> str:
    return "yes" if x else "no"


def render_beyond(summary) -> str:
    """The table and the answer, as Markdown."""
    rows = beyond_rows(summary)
    hf_max = summary["thresholds"]["hf_max"]
    t0 = summary["thresholds"]["t_start"]
    head = [
        "controller",
        "model-based",
        f"max share > 10 Hz after {t0:g} s [-]",
        *(f"IAE / SMC's, {short_title(k)} [-]" for k in ROBOTS),
        "below SMC on every joint",
    ]
    body = [
        [
            r["controller"],
            _yes(r["model_based"]),
            f"{r['hf_max_after_start']:.3g}" + ("" if r["chattering_free"] else " (chatters)"),
            *(" / ".join(f"{x:.2f}" for x in r["iae_ratio"][k]) for k in ROBOTS),
            _yes(r["beats_smc_everywhere"]),
        ]
        for r in rows
    ]
    winners = beyond_answer(rows)
    if winners:
        verdict = (
            f"**Yes**: {', '.join(f'`{w}`' for w in winners)} "
            f"{'is' if len(winners) == 1 else 'are'} model-free, chattering-free (share "
            f"< {hf_max:g} on every joint after {t0:g} s) and "
            f"{'tracks' if len(winners) == 1 else 'track'} better than the "
            "model-based SMC on every joint of both arms."
        )
    else:
        verdict = (
            "**No**: no model-free controller here is both chattering-free and better "
            "than the model-based SMC on every joint of both arms."
        )
    near = [
        r["controller"]
        for r in rows
        if not r["model_based"] and r["chattering_free"] and not r["beats_smc_everywhere"]
    ]
    if near:
        verdict += (
            " Model-free and chattering-free but not better everywhere: "
            + ", ".join(f"`{n}`" for n in near)
            + "."
        )
    intro = (
        "Every other controller of the paper scenarios on the same runs as Table 3, "
        "against the model-based SMC: IAE ratio per joint (below 1: better than SMC). "
        "Gains: the paper's where a controller uses them with the same meaning, the blind "
        "gain rule (docs/tuning.md) for the rest; none was searched for a winner.\n\n"
    )
    return intro + md_table(head, body) + "\n\n" + verdict + "\n"
