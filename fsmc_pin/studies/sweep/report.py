"""The reports of a sweep: statistics per controller and metric, Markdown, figures.

Computed from the records sorted by sample index, so they do not depend on
the order the samples finished in or on interruptions. Every metric carries
its unit (``summary["units"]``, from the scenario's joint types: N, not N m,
for a prismatic joint), shown in the Markdown table and on the figures'
axes (:func:`~fsmc_pin.studies.sweep_boxplots`,
:func:`~fsmc_pin.studies.sweep_histograms`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ...errors import FsmcError
from ...files import write_atomic, write_json
from ...sim.plotting import joint_unit, save_figure
from ..markdown import md_number, md_table
from ..scenarios import load_scenario
from .figures import sweep_boxplots, sweep_histograms
from .params import params_hash

__all__ = ["REPORT_FILES", "summarize", "summary_markdown", "write_reports", "metric_unit"]

#: The files :func:`write_reports` writes into a sweep folder.
REPORT_FILES = ("summary.json", "summary.md", "boxplots.png", "histograms.png")

_PERCENTILES = (5, 50, 95)
#: The largest excursion beyond the position limits over a run's joints [rad or m].
_EXCURSION = "limit_excursion.max"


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


def _joint_types(params: Mapping) -> dict | None:
    """joint name -> type of the sweep's robot (None if its scenario no longer loads)."""
    try:
        sc = load_scenario(params["scenario"])
        sc.lock(params.get("lock", []))
        robot = sc.nominal_robot()
    except (FsmcError, OSError, KeyError):
        return None
    return dict(zip(robot.joint_names, robot.joint_types))


def metric_unit(key: str, joint_types: Mapping | None) -> str:
    """Unit of a sweep metric ``<metric>.<joint>``, ``<metric>.total`` or ``.max``; "" if not known.

    A total over joints of different types has both units (``rad s + m s``),
    a largest value over them either (``rad or m``).
    """
    base, _, joint = key.partition(".")
    types = joint_types or {}
    if joint in ("total", "max") and types:
        units = list(dict.fromkeys(joint_unit(base, t) for t in types.values()))
        return (" + " if joint == "total" else " or ").join(units)
    return joint_unit(base, types.get(joint))


def summarize(records: Sequence[Mapping], params: Mapping) -> dict:
    """Statistics per controller and metric over the finished samples.

    For each controller: ``samples`` (records seen), ``failures`` (count of
    diverged runs), ``diverged`` (their indices and reasons),
    ``beyond_limits`` (count of the runs in which a joint went beyond its
    position limits: ``limit_excursion.max`` > 0), and per metric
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
            "beyond_limits": sum(1 for v in values.get(_EXCURSION, ()) if v > 0),
            "metrics": {k: _stats(values[k], idx[k]) for k in sorted(values)},
        }
    types = _joint_types(params)
    keys = {k for c in out["controllers"].values() for k in c["metrics"]}
    out["joint_types"] = types
    out["units"] = {k: metric_unit(k, types) for k in sorted(keys)}
    return out


_SUMMARY_HEAD = ("metric", "mean", "std", "p5", "p50", "p95", "worst", "worst sample")


def _summary_row(key: str, s: Mapping, unit: str) -> list[str]:
    """One metric's row of a controller's table (cells under :data:`_SUMMARY_HEAD`)."""
    stats = [md_number(s[k]) for k in ("mean", "std", "p5", "p50", "p95", "worst")]
    return [f"{key} [{unit}]" if unit else key, *stats, str(s["worst_index"])]


def _beyond_note(c: Mapping, units: Mapping) -> str:
    """`` N left the joint limits (largest excursion X unit).``, or "" if no run did."""
    n = c.get("beyond_limits") or 0
    if not n:
        return ""
    worst = c["metrics"][_EXCURSION]["worst"]
    unit = f" {units[_EXCURSION]}" if units.get(_EXCURSION) else ""
    return f" **{n} left the joint limits** (largest excursion {worst:.3g}{unit})."


def summary_markdown(summary: Mapping) -> str:
    """The summary as Markdown: one table per controller."""
    p = summary["params"]
    units = summary.get("units") or {}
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
            f"{c['samples']} runs, **{c['failures']} diverged**." + _beyond_note(c, units),
            "",
            md_table(
                _SUMMARY_HEAD,
                [_summary_row(k, s, units.get(k, "")) for k, s in c["metrics"].items()],
            ),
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
    keys = _plot_keys(summary)[:6]
    for name, draw in (
        ("boxplots.png", sweep_boxplots),
        ("histograms.png", sweep_histograms),
    ):
        fig = draw(summary, records, keys)
        if fig is not None:
            save_figure(fig, out / name)


def write_reports(out, summary: Mapping, records: Sequence[Mapping], *, figures: bool = True):
    """Write summary.json, summary.md and (optionally) the PNG figures, atomically."""
    out = Path(out)
    write_json(out / "summary.json", summary)
    write_atomic(out / "summary.md", summary_markdown(summary))
    if figures:
        _figures(out, summary, records)
