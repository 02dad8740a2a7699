"""The leaderboard of :func:`fsmc_pin.studies.compare.compare`: rows, Markdown, figures.

Everything is computed from the sweep folders' records sorted by sample
index (:func:`~.sweep.load_records`), so it does not depend on the order
the samples finished in or on interruptions.
"""

from __future__ import annotations

import io
import math
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..io import write_atomic, write_json
from ..sim.metrics import AFTER_START_S, DEFAULT_CUTOFF_HZ
from .markdown import md_table
from .sweep import load_records

__all__ = [
    "LEADERBOARD_KEYS",
    "FIGURES",
    "leaderboard_rows",
    "leaderboard_markdown",
    "scatter_figure",
    "boxplot_figure",
    "write_leaderboard",
]

#: The keys every leaderboard row has.
LEADERBOARD_KEYS = (
    "scenario",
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
    "diverged",
)
#: The figures (file name -> what it shows).
FIGURES = {
    "iae_vs_chattering.png": "IAE vs chattering index per sample, log axes, one panel per scenario",
    "iae_boxplots.png": "IAE over the samples per controller, one panel per scenario",
}
_HF_KEY = "hf_power_share_after_start."


def _series(records, label: str, key: str) -> list[float]:
    """``key`` of ``label``'s runs that did not diverge, in sample order."""
    out = []
    for rec in records:
        run = rec["runs"].get(label)
        if run and not run["diverged"] and run["metrics"].get(key) is not None:
            out.append(float(run["metrics"][key]))
    return out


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


def _row(item: Mapping, label: str, records) -> dict:
    params = item["params"]
    iae = _series(records, label, "iae.total")
    return {
        "scenario": item["scenario"],
        "controller": label,
        "spec": item["specs"][label],
        "model_based": item["model_based"][label],
        "gains": item["gains"].get(label),
        "samples": sum(1 for r in records if label in r["runs"]),
        "iae_mean": _mean(iae),
        "iae_p95": float(np.percentile(iae, 95)) if iae else None,
        "hf_power_share_max": _hf_max(records, label),
        "chattering_index": _mean(_series(records, label, "chattering_index.total")),
        "effort": _mean(_series(records, label, "effort.total")),
        "diverged": sum(1 for r in records if r["runs"].get(label, {}).get("diverged")),
        "params": params.get("controller_params", {}).get(label),
    }


def leaderboard_rows(out, plan: Sequence[Mapping]) -> list[dict]:
    """One row per (scenario, controller), ranked per scenario by mean IAE.

    ``iae_mean``/``iae_p95``: mean and 95th percentile over the samples of
    the IAE summed over joints [rad s]; ``hf_power_share_max``: the largest
    after-start share of torque power above 10 Hz over joints and samples;
    ``chattering_index`` [N m/s] and ``effort`` [N^2 m^2 s]: summed over
    joints, mean over samples; ``diverged``: the count of diverged runs (the
    statistics are over the others). A controller with every run diverged
    ranks last.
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


def _g(x) -> str:
    return "-" if x is None else f"{x:.4g}"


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
        "diverged",
    ]
    body = [
        [
            r["scenario"],
            r["rank"],
            r["controller"],
            "yes" if r["model_based"] else "no",
            r["gains"],
            _g(r["iae_mean"]),
            _g(r["iae_p95"]),
            "-" if r["hf_power_share_max"] is None else f"{r['hf_power_share_max']:.2f}",
            _g(r["chattering_index"]),
            _g(r["effort"]),
            f"{r['diverged']}/{r['samples']}",
        ]
        for r in rows
    ]
    gains = "the rule's (suggest_gains)" if meta["gains"] == "auto" else "the scenarios' tables"
    intro = (
        f"{meta['samples']} perturbed plants per scenario (seed {meta['seed']}); gains: {gains}"
        + (f", bandwidth {meta['bandwidth_hz']:g} Hz" if meta["gains"] == "auto" else "")
        + ". IAE and chattering index summed over joints, means over the samples that did "
        "not diverge; ranked per scenario by mean IAE."
    )
    return intro + "\n\n" + md_table(head, body) + "\n"


def _pyplot():
    # Deferred: matplotlib is slow to import, and Agg is selected only when drawing.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _panels(plt, n: int):
    ncol = min(2, n)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.0 * ncol, 4.6 * nrow), squeeze=False)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat)[:n]


def scatter_figure(data: Mapping[str, Mapping[str, tuple]]):
    """IAE vs chattering index, log axes, one panel per scenario; returns the Figure.

    ``data``: scenario -> controller -> (IAE per sample, chattering per sample).
    Small dots are the samples, the large marker their mean.
    """
    plt = _pyplot()
    fig, axes = _panels(plt, len(data))
    for ax, (scenario, ctrls) in zip(axes, data.items()):
        for k, (label, (iae, chat)) in enumerate(ctrls.items()):
            if not iae:
                continue
            color = f"C{k % 10}"
            ax.scatter(chat, iae, s=8, alpha=0.35, color=color)
            ax.scatter([np.mean(chat)], [np.mean(iae)], s=60, color=color, label=label, ec="k")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("chattering index, summed over joints [N m/s]")
        ax.set_ylabel("IAE, summed over joints [rad s]")
        ax.set_title(scenario)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def boxplot_figure(data: Mapping[str, Mapping[str, tuple]]):
    """Box plots of the IAE over the samples per controller, one panel per scenario."""
    plt = _pyplot()
    fig, axes = _panels(plt, len(data))
    for ax, (scenario, ctrls) in zip(axes, data.items()):
        labels = list(ctrls)
        series = [ctrls[n][0] if ctrls[n][0] else [np.nan] for n in labels]
        ax.boxplot(series, tick_labels=labels)
        ax.set_yscale("log")
        ax.set_ylabel("IAE, summed over joints [rad s]")
        ax.set_title(scenario)
        ax.tick_params(axis="x", labelrotation=45)
        ax.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def _save_figure(fig, path: Path) -> None:
    """Write ``fig`` as a 200 dpi PNG atomically and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=200)
    _pyplot().close(fig)
    write_atomic(path, buf.getvalue())


def _figure_data(out, plan) -> dict:
    data = {}
    for item in plan:
        _, records = load_records(Path(out) / item["folder"])
        data[item["scenario"]] = {
            label: (
                _series(records, label, "iae.total"),
                _series(records, label, "chattering_index.total"),
            )
            for label in item["params"]["controllers"]
        }
    return data


def _write_doc(doc: Path, out: Path, md: str, meta: Mapping, figures: bool) -> None:
    """The leaderboard as a Markdown report, its figures copied to ``img/<stem>_*.png``."""
    img = doc.parent / "img"
    parts = [
        "# Benchmark: every controller on every scenario",
        "",
        "Generated by `fsmc-pin compare` (fsmc_pin/studies/compare.py); rerun the same "
        "command to regenerate it (finished samples are reused).",
        "",
        md,
    ]
    if figures:
        img.mkdir(parents=True, exist_ok=True)
        for name, what in FIGURES.items():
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
        "folders": {item["scenario"]: item["folder"] for item in plan},
        "rows": rows,
    }
    write_json(out / "leaderboard.json", rows)
    md = leaderboard_markdown(rows, meta)
    write_atomic(out / "leaderboard.md", md)
    if figures:
        data = _figure_data(out, plan)
        _save_figure(scatter_figure(data), out / "iae_vs_chattering.png")
        _save_figure(boxplot_figure(data), out / "iae_boxplots.png")
    if doc is not None:
        _write_doc(Path(doc), out, md, meta, figures)
    return board
