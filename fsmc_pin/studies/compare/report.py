"""The leaderboard of :func:`fsmc_pin.studies.compare.compare`: rows, Markdown, figures.

Everything is computed from the sweep folders' records sorted by sample
index (:func:`~.sweep.load_records`), so it does not depend on the order
the samples finished in or on interruptions.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ...files import write_atomic, write_json
from ...sim.metrics import AFTER_START_S, DEFAULT_CUTOFF_HZ
from ...sim.plotting import save_figure
from ..markdown import md_number, md_table
from ..sweep import load_records, metric_series
from .figures import compare_boxplots, compare_figure_data, compare_pareto, compare_scatter

__all__ = [
    "LEADERBOARD_KEYS",
    "FIGURES",
    "LADDER_FIGURES",
    "leaderboard_rows",
    "leaderboard_markdown",
    "leaderboard_cells",
    "beyond_limits_cell",
    "versus_smc",
    "versus_smc_markdown",
    "answers_markdown",
    "write_leaderboard",
]

#: The keys every leaderboard row has.
LEADERBOARD_KEYS = (
    "scenario",
    "condition",
    "bandwidth",
    "title",
    "controller",
    "spec",
    "model_based",
    "gains",
    "rank",
    "samples",
    "iae_mean",
    "iae_p95",
    "hf_power_share_max",
    "chattering_index",
    "effort",
    "peak_torque",
    "limit_excursion_max",
    "beyond_limits",
    "diverged",
)
#: The figures (file name -> what it shows).
FIGURES = {
    "iae_vs_chattering.png": "IAE vs chattering index per sample, log axes, one panel per scenario",
    "iae_boxplots.png": "IAE over the samples per controller, one panel per scenario",
}
#: The figures of a bandwidth ladder (drawn only then), per scenario and condition.
LADDER_FIGURES = {
    "pareto_iae_hf.png": "IAE vs high-frequency share over the bandwidth ladder, Pareto front",
    "pareto_iae_peak_torque.png": "IAE vs peak torque over the bandwidth ladder, Pareto front",
}
_HF_KEY = "hf_power_share_after_start."
#: A run's largest excursion beyond the position limits over its joints [rad or m].
_EXCURSION_KEY = "limit_excursion.max"


def _hf_max(records, label: str):
    vals = [
        v
        for rec in records
        if (run := rec["runs"].get(label)) and not run["diverged"]
        for k, v in run["metrics"].items()
        if k.startswith(_HF_KEY) and v is not None
    ]
    return max(vals) if vals else None


def _mean(xs):
    return float(np.mean(xs)) if xs else None


def _title(item: Mapping) -> str:
    return item.get("title", item["scenario"])


def _row(item: Mapping, label: str, records) -> dict:
    params = item["params"]
    iae = metric_series(records, label, "iae.total")
    excursion = metric_series(records, label, _EXCURSION_KEY)  # none: a sweep of an older fsmc-pin
    peak = metric_series(records, label, "peak_torque.max")
    return {
        "scenario": item["scenario"],
        # the sensing and actuation, and the rule's bandwidth [Hz] (None: the scenario's gains)
        "condition": item.get("condition", "ideal"),
        "bandwidth": item.get("bandwidth_hz"),
        "title": _title(item),
        "controller": label,
        "spec": item["specs"][label],
        "model_based": item["model_based"][label],
        "gains": item["gains"].get(label),
        "samples": sum(1 for r in records if label in r["runs"]),
        "iae_mean": _mean(iae),
        "iae_p95": float(np.percentile(iae, 95)) if iae else None,
        "hf_power_share_max": _hf_max(records, label),
        "chattering_index": _mean(metric_series(records, label, "chattering_index.total")),
        "effort": _mean(metric_series(records, label, "effort.total")),
        "peak_torque": _mean(peak),
        "limit_excursion_max": max(excursion) if excursion else None,
        "beyond_limits": sum(1 for x in excursion if x > 0) if excursion else None,
        "diverged": sum(1 for r in records if r["runs"].get(label, {}).get("diverged")),
        "params": params.get("controller_params", {}).get(label),
    }


def leaderboard_rows(out, plan: Sequence[Mapping]) -> list[dict]:
    """One row per (scenario, controller), ranked per scenario by mean IAE.

    ``iae_mean``/``iae_p95``: mean and 95th percentile over the samples of
    the IAE summed over joints [rad s]; ``hf_power_share_max``: the largest
    after-start share of torque power above 10 Hz over joints and samples;
    ``chattering_index`` [N m/s] and ``effort`` [N^2 m^2 s]: summed over
    joints, mean over samples; ``peak_torque`` [N m]: the largest |tau| the
    plant felt over joints, mean over samples; ``condition`` and
    ``bandwidth`` [Hz]: the block's sensing and actuation and the gain rule's
    bandwidth (None: the scenario's gains), ``title`` the block's name (the
    ranking is within each block: one scenario, condition and bandwidth);
    ``limit_excursion_max``: the largest excursion beyond the position
    limits over joints and samples [rad or m] (0: every run stayed inside
    them), ``beyond_limits``: the count of runs that left them (both None
    for a sweep recorded without them); ``diverged``: the count of diverged
    runs (the statistics are over the others). A controller with every run
    diverged ranks last. The ranking does not look at the limits: the table
    flags the runs that left them.
    """
    rows = []
    for item in plan:
        _, records = load_records(Path(out) / item["folder"])
        block = [_row(item, label, records) for label in item["params"]["controllers"]]
        block.sort(key=lambda r: (r["iae_mean"] is None, r["diverged"], r["iae_mean"] or 0.0))
        for rank, r in enumerate(block, 1):
            r["rank"] = rank
        rows += block
    return rows


#: Chattering-free: the largest after-start share of torque power above 10 Hz below this.
HF_CHATTERING_FREE = 0.05


def _joint_iae_means(records, label: str) -> dict:
    """Per joint name, the mean over the samples of ``label``'s IAE [rad s or m s]."""
    keys = []
    for rec in records:
        run = rec["runs"].get(label)
        if run and not run["diverged"]:
            keys = [k for k in run["metrics"] if k.startswith("iae.") and k != "iae.total"]
            break
    return {k[4:]: _mean(metric_series(records, label, k)) for k in keys}


def versus_smc(out, plan: Sequence[Mapping], rows: Sequence[Mapping]) -> dict:
    """Which model-free, chattering-free controllers beat the model-based ``smc`` on every joint.

    Per scenario that runs ``smc``: for every other controller, whether it is
    model-based, its largest after-start high-frequency share (chattering-free
    below :data:`HF_CHATTERING_FREE`), and its mean IAE over the samples per
    joint divided by SMC's (below 1 on every joint: better everywhere).
    ``answers`` lists, per (condition, bandwidth), the controllers that pass
    all three tests on every scenario of it (the same-bandwidth SMC is the
    reference); ``everywhere`` is that list when the compare has one
    condition and one bandwidth (else None).
    """
    hf = {(r["title"], r["controller"]): r["hf_power_share_max"] for r in rows}
    per, groups = {}, {}
    for item in plan:
        labels = item["params"]["controllers"]
        if "smc" not in labels:
            continue
        _, records = load_records(Path(out) / item["folder"])
        ref = _joint_iae_means(records, "smc")
        entries = []
        for label in labels:
            mine = _joint_iae_means(records, label)
            if label == "smc" or not mine or any(v is None for v in mine.values()):
                continue
            ratio = {j: mine[j] / ref[j] for j in ref if ref[j]}
            share = hf[(_title(item), label)]
            smooth = share is not None and share < HF_CHATTERING_FREE
            mb = bool(item["model_based"][label])
            better = bool(ratio) and max(ratio.values()) < 1.0
            entries.append(
                {
                    "controller": label,
                    "model_based": mb,
                    "hf_power_share_max": share,
                    "chattering_free": smooth,
                    "iae_ratio_to_smc": ratio,
                    "better_on_every_joint": better,
                    "passes": (not mb) and smooth and better,
                }
            )
        per[_title(item)] = entries
        ok = {e["controller"] for e in entries if e["passes"]}
        key = (item.get("condition", "ideal"), item.get("bandwidth_hz"))
        groups[key] = ok if key not in groups else groups[key] & ok
    order = [e["controller"] for entries in per.values() for e in entries]
    answers = [
        {"condition": c, "bandwidth": b, "everywhere": sorted(ok, key=order.index)}
        for (c, b), ok in groups.items()
    ]
    # One condition and one bandwidth: the answer over every scenario, as before.
    everywhere = answers[0]["everywhere"] if len(answers) == 1 else None
    return {"scenarios": per, "everywhere": everywhere, "answers": answers}


def versus_smc_markdown(result: Mapping) -> str:
    """:func:`versus_smc` as a Markdown table per scenario and the answer."""
    if not result["scenarios"]:
        return ""
    parts = [
        "Model-free, chattering-free (share of torque power above 10 Hz after "
        f"{AFTER_START_S:g} s below {HF_CHATTERING_FREE:g} on every joint and sample) and "
        "better than the model-based `smc` on every joint (mean IAE over the samples, "
        "per joint, divided by SMC's: below 1 is better)?\n"
    ]
    for scenario, entries in result["scenarios"].items():
        body = [
            [
                e["controller"],
                "yes" if e["model_based"] else "no",
                "-" if e["hf_power_share_max"] is None else f"{e['hf_power_share_max']:.3g}",
                " / ".join(f"{x:.2f}" for x in e["iae_ratio_to_smc"].values()),
                "**yes**" if e["passes"] else "no",
            ]
            for e in entries
        ]
        head = ["controller", "model-based", "HF share max [-]", "IAE / SMC's per joint [-]"]
        parts += [f"**{scenario}**\n", md_table([*head, "passes"], body) + "\n"]
    answers = result.get("answers") or [{"everywhere": result["everywhere"]}]
    for a in answers:
        names = a["everywhere"]
        where = "On every scenario above"
        if len(answers) > 1:
            bw = "" if a["bandwidth"] is None else f" at {a['bandwidth']:g} Hz"
            where = f"Under `{a['condition']}`{bw}, on every scenario"
        parts.append(
            (
                f"{where}: {', '.join(f'`{n}`' for n in names)} "
                f"{'passes' if len(names) == 1 else 'pass'} all three tests.\n"
            )
            if names
            else f"{where}: no controller passes all three tests.\n"
        )
    return "\n".join(parts)


def beyond_limits_cell(r: Mapping) -> str:
    """The limits cell of a row: ``ok``, or the largest excursion and how often, flagged.

    ``0.012 in 3/20 (!)``: 3 of the 20 runs left the position limits, the
    farthest by 0.012 rad (or m); ``-`` when the sweep did not record it.
    """
    worst = r.get("limit_excursion_max")
    if worst is None:
        return "-"
    if not r.get("beyond_limits"):
        return "ok"
    return f"{worst:.3g} in {r['beyond_limits']}/{r['samples']} (!)"


def leaderboard_cells(r: Mapping, *, hf_format: str = "{:.4g}") -> list:
    """The cells of one leaderboard row, in the column order of every leaderboard table."""
    hf = r["hf_power_share_max"]
    return [
        r.get("title", r["scenario"]),
        r["rank"],
        r["controller"],
        "yes" if r["model_based"] else "no",
        r["gains"],
        md_number(r["iae_mean"]),
        md_number(r["iae_p95"]),
        "-" if hf is None else hf_format.format(hf),
        md_number(r["chattering_index"]),
        md_number(r["effort"]),
        beyond_limits_cell(r),
        f"{r['diverged']}/{r['samples']}",
    ]


def leaderboard_markdown(rows: Sequence[Mapping], meta: Mapping) -> str:
    """The leaderboard as one Markdown table (cells escaped by :func:`md_table`)."""
    head = [
        "scenario",
        "rank",
        "controller",
        "model-based",
        "gains",
        "IAE mean [rad s]",
        "IAE p95",
        f"HF share max (> {DEFAULT_CUTOFF_HZ:g} Hz, t > {AFTER_START_S:g} s)",
        "chattering [N m/s]",
        "effort [N^2 m^2 s]",
        "beyond limits [rad or m]",
        "diverged",
    ]
    body = [leaderboard_cells(r, hf_format="{:.2f}") for r in rows]
    gains = "the rule's (suggest_gains)" if meta["gains"] == "auto" else "the scenarios' tables"
    intro = (
        f"{meta['samples']} perturbed plants per scenario (seed {meta['seed']}); gains: {gains}"
        + (f", bandwidth {_bandwidths(meta)} Hz" if meta["gains"] == "auto" else "")
        + (f"; conditions {', '.join(meta['conditions'])}" if meta.get("conditions") else "")
        + (f"; joints locked on every arm: {', '.join(meta['lock'])}" if meta.get("lock") else "")
        + ". IAE and chattering index summed over joints, means over the samples that did "
        "not diverge; ranked by mean IAE within each "
        + ("block (scenario, condition, bandwidth)." if _blocks(meta) else "scenario.")
        + (
            " (!): runs that left the joint position limits (the largest excursion, in how "
            "many runs)."
            if any(r.get("beyond_limits") for r in rows)
            else ""
        )
    )
    return intro + "\n\n" + md_table(head, body) + "\n"


def _ladder(meta: Mapping) -> bool:
    """Whether the compare ran a ladder of bandwidths (its meta holds their list)."""
    return isinstance(meta.get("bandwidth_hz"), list)


def _blocks(meta: Mapping) -> bool:
    """Whether the compare has several conditions or bandwidths per scenario."""
    return bool(meta.get("conditions")) or _ladder(meta)


def _bandwidths(meta: Mapping) -> str:
    """``3`` or ``1,2,4,8``: the compare's bandwidth or ladder [Hz]."""
    bw = meta["bandwidth_hz"]
    return ",".join(f"{b:g}" for b in bw) if isinstance(bw, list) else f"{bw:g}"


def _command(plan: Sequence[Mapping], meta: Mapping, doc: Path) -> str:
    """A ``fsmc-pin compare`` command line that redoes this comparison (the doc's path
    relative to the working directory when it is below it)."""
    specs = dict.fromkeys(item.get("spec", item["scenario"]) for item in plan)  # one per scenario
    words = ["fsmc-pin compare", *specs]
    words += ["--samples", str(meta["samples"]), "--seed", str(meta["seed"])]
    if meta["gains"] == "auto":
        words += ["--gains", "auto", "--bandwidth", _bandwidths(meta)]
    if meta.get("conditions"):
        words += ["--conditions", ",".join(meta["conditions"])]
    duration = plan[0]["params"].get("duration") if plan else None
    if duration is not None:
        words += ["--duration", f"{duration:g}"]
    for item in meta.get("lock", ()):
        words += ["--lock", item]
    try:
        where = Path(doc).resolve().relative_to(Path.cwd())
    except ValueError:
        where = Path(Path(doc).name)
    return " ".join(words + ["--out", "DIR", "--doc", where.as_posix()])


def answers_markdown(versus: Mapping) -> str:
    """The question's answer per condition and bandwidth, one line each (empty: no SMC)."""
    lines = []
    for a in versus.get("answers") or []:
        names = ", ".join(f"`{n}`" for n in a["everywhere"]) or "no controller"
        bw = "the scenarios' gains" if a["bandwidth"] is None else f"{a['bandwidth']:g} Hz"
        lines.append(f"| `{a['condition']}` | {bw} | {names} |")
    if not lines:
        return ""
    head = "| condition | bandwidth | model-free, chattering-free, better than SMC on every arm |"
    return "\n".join([head, "|---|---|---|", *lines]) + "\n"


def _write_doc(doc: Path, out: Path, md: str, meta: Mapping, figures: bool, plan, versus) -> None:
    """The leaderboard as a Markdown report, its figures copied to ``img/<stem>_*.png``."""
    img = doc.parent / "img"
    parts = [
        "# Benchmark: every controller on every scenario",
        "",
        "Generated by `fsmc-pin compare` (fsmc_pin/studies/compare/):",
        "",
        f"    {_command(plan, meta, doc)}",
        "",
        "Rerun it to regenerate this page (a DIR that holds the finished samples reuses "
        "them). The controllers, their gains and parameters per scenario are in "
        "`DIR/leaderboard.json`.",
        "",
    ]
    answers = answers_markdown(versus)
    if answers:
        parts += [
            "## The answer",
            "",
            "Which controllers are model-free, chattering-free (share of torque power above "
            f"10 Hz after {AFTER_START_S:g} s below {HF_CHATTERING_FREE:g} on every joint and "
            "sample) and better than the model-based `smc` at the same bandwidth on every joint "
            "of every arm (mean IAE over the samples), per condition and bandwidth:",
            "",
            answers,
        ]
    parts += ["## The leaderboard", "", md]
    if figures:
        img.mkdir(parents=True, exist_ok=True)
        names = {**FIGURES, **(LADDER_FIGURES if _ladder(meta) else {})}
        for name, what in names.items():
            target = img / f"{doc.stem}_{name}"
            shutil.copyfile(out / name, target)
            parts += [f"![{what}](img/{target.name})", ""]
    write_atomic(doc, "\n".join(parts))


def write_leaderboard(out, plan, meta: Mapping, *, figures: bool = True, doc=None) -> dict:
    """Write leaderboard.json, leaderboard.md, the figures and the optional ``doc``; returns it."""
    out = Path(out)
    rows = leaderboard_rows(out, plan)
    board = {
        **meta,
        "scenarios": [item["scenario"] for item in plan],
        # by block (its title: the scenario, with a condition or a ladder also those), so
        # that every block's folder is named; one block per scenario: its name, as before
        "folders": {item["title"]: item["folder"] for item in plan},
        "rows": rows,
    }
    versus = versus_smc(out, plan, rows)
    board["versus_smc"] = versus
    write_json(out / "leaderboard.json", rows)
    # What compare_figure_data needs to redraw the figures later (fsmc_pin.plots), and the answer.
    write_json(
        out / "compare.json",
        {**meta, "plan": [dict(item) for item in plan], "versus_smc": versus},
    )
    md = leaderboard_markdown(rows, meta)
    extra = versus_smc_markdown(versus)
    if extra:
        md += "\n## Against the model-based SMC\n\n" + extra
    write_atomic(out / "leaderboard.md", md)
    if figures:
        data = compare_figure_data(out, plan, rows)
        save_figure(compare_scatter(data), out / "iae_vs_chattering.png")
        save_figure(compare_boxplots(data), out / "iae_boxplots.png")
        if _ladder(meta):
            save_figure(compare_pareto(rows), out / "pareto_iae_hf.png")
            save_figure(compare_pareto(rows, "peak_torque"), out / "pareto_iae_peak_torque.png")
    if doc is not None:
        _write_doc(Path(doc), out, md, meta, figures, plan, versus)
    return board
