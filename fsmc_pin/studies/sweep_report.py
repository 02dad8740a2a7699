"""The reports of a sweep: statistics per controller and metric, Markdown, figures.

Computed from the records sorted by sample index, so they do not depend on
the order the samples finished in or on interruptions.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..io import write_atomic, write_json
from .markdown import md_table
from .sweep_params import params_hash

__all__ = ["summarize", "summary_markdown", "write_reports"]

_PERCENTILES = (5, 50, 95)


def _stats(values: list[float], indices: list[int]) -> dict:
    """n, mean, std (ddof=1), p5/p50/p95, worst (max) and its sample index of ``values``."""
    arr = np.asarray(values, dtype=float)
    out = {"n": int(arr.size)}
    if arr.size == 0:
        out.update(mean=None, std=None, worst=None, worst_index=None)
        out.update({f"p{p}": None for p in _PERCENTILES})
        return out
    out["mean"] = float(arr.mean())
    out["std"] = float(arr.std(ddof=1)) if arr.size > 1 else 0.0
    for p in _PERCENTILES:
        out[f"p{p}"] = float(np.percentile(arr, p))
    # Every recorded metric (IAE, chattering, effort) is "larger is worse".
    k = int(np.argmax(arr))
    out["worst"] = float(arr[k])
    out["worst_index"] = int(indices[k])
    return out


def summarize(records: Sequence[Mapping], params: Mapping) -> dict:
    """Statistics per controller and metric over the finished samples.

    For each controller: ``samples`` (records seen), ``failures`` (count of
    diverged runs), ``diverged`` (their indices and reasons), and per metric
    ``n, mean, std (ddof=1), p5, p50, p95, worst (max), worst_index`` over
    the runs that did not diverge. Records are taken in index order, so the
    result does not depend on completion order.
    """
    records = sorted(records, key=lambda r: int(r["index"]))
    out = {"params": dict(params), "hash": params_hash(params), "controllers": {}}
    for name in params["controllers"]:
        values: dict[str, list[float]] = {}
        idx: dict[str, list[int]] = {}
        failures = []
        seen = 0
        for rec in records:
            run = rec["runs"].get(name)
            if run is None:
                continue
            seen += 1
            if run["diverged"]:
                failures.append({"index": int(rec["index"]), "reason": run["reason"]})
                continue
            for key, val in run["metrics"].items():
                if val is None:
                    continue
                values.setdefault(key, []).append(float(val))
                idx.setdefault(key, []).append(int(rec["index"]))
        out["controllers"][name] = {
            "samples": seen,
            "failures": len(failures),
            "diverged": failures,
            "metrics": {k: _stats(values[k], idx[k]) for k in sorted(values)},
        }
    return out


def _g(x) -> str:
    """A statistic for the Markdown table: 4 significant digits, ``-`` for None."""
    return "-" if x is None else f"{x:.4g}"


_SUMMARY_HEAD = ("metric", "mean", "std", "p5", "p50", "p95", "worst", "worst sample")


def _summary_row(key: str, s: Mapping) -> list[str]:
    """One metric's row of a controller's table (cells under :data:`_SUMMARY_HEAD`)."""
    stats = [_g(s[k]) for k in ("mean", "std", "p5", "p50", "p95", "worst")]
    return [key, *stats, str(s["worst_index"])]


def summary_markdown(summary: Mapping) -> str:
    """The summary as Markdown: one table per controller."""
    p = summary["params"]
    pert = ", ".join(f"{k} ±{v}" for k, v in p["perturb"].items()) or "none"
    lines = [
        f"# Sweep of `{p['scenario']}`",
        "",
        f"{p['samples']} samples, seed {p['seed']}, perturbation {pert}"
        + (f", duration {p['duration']:g} s" if p.get("duration") else "")
        + f". Parameters hash `{summary['hash'][:16]}`.",
        "",
    ]
    for name, c in summary["controllers"].items():
        lines += [
            f"## {name}",
            "",
            f"{c['samples']} runs, **{c['failures']} diverged**.",
            "",
            md_table(_SUMMARY_HEAD, [_summary_row(k, s) for k, s in c["metrics"].items()]),
        ]
        if c["diverged"]:
            lines += ["", "Diverged samples:", ""]
            for f in c["diverged"][:20]:
                lines.append(f"- sample {f['index']}: {f['reason']}")
            if len(c["diverged"]) > 20:
                lines.append(f"- ... and {len(c['diverged']) - 20} more (see summary.json)")
        lines.append("")
    return "\n".join(lines)


def _plot_keys(summary: Mapping) -> list[str]:
    """Metrics shown in the figures: totals and scalar indices, not per joint."""
    keys = []
    for c in summary["controllers"].values():
        for k in c["metrics"]:
            if k not in keys:
                keys.append(k)
    preferred = [k for k in keys if k.count(".") == 0 or k.endswith(".total")]
    return preferred or keys[:6]


def _figures(out: Path, summary: Mapping, records: Sequence[Mapping]) -> None:
    """Write ``boxplots.png`` and ``histograms.png`` (totals and scalar indices) into ``out``."""
    # Deferred: matplotlib is slow to import, and Agg is selected only when drawing.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary["controllers"])
    keys = _plot_keys(summary)[:6]
    if not keys:
        return

    def series(name, key):
        vals = []
        for rec in records:
            run = rec["runs"].get(name)
            if run and not run["diverged"] and run["metrics"].get(key) is not None:
                vals.append(run["metrics"][key])
        return vals

    def save(fig, fname):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        write_atomic(out / fname, buf.getvalue())

    ncol = min(3, len(keys))
    nrow = math.ceil(len(keys) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        data = [series(n, key) for n in names]
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=names)
        ax.set_title(key)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    fig.suptitle(f"{summary['params']['scenario']}: {summary['params']['samples']} plants")
    fig.tight_layout()
    save(fig, "boxplots.png")

    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        for n in names:
            d = series(n, key)
            if d:
                ax.hist(d, bins=min(30, max(5, len(d) // 4)), alpha=0.5, label=n)
        ax.set_title(key)
        ax.set_ylabel("samples")
        ax.legend(fontsize=8)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    fig.tight_layout()
    save(fig, "histograms.png")


def write_reports(out, summary: Mapping, records: Sequence[Mapping], *, figures: bool = True):
    """Write summary.json, summary.md and (optionally) the PNG figures, atomically."""
    out = Path(out)
    write_json(out / "summary.json", summary)
    write_atomic(out / "summary.md", summary_markdown(summary))
    if figures:
        _figures(out, summary, records)
