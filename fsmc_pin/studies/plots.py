"""Matplotlib figures of the reproduction (Agg backend, PNG files).

* :func:`joint_figure`: one joint of one robot, FSMC and SMC overlaid:
  (a) desired and actual position, (b) tracking error, (c) applied torque;
  the paper's Figures 4 and 5 (two-link, links 1 and 2) and the SCARA
  figures.
* :func:`kr_figure`: the reaching gain kr(t) of the FSMC's supervisor per
  joint, with its bounds k/9 and 8k/9.
* :func:`iae_bar_chart`: IAE per joint of every controller, both robots.

Figures are drawn at :data:`DPI` to keep the PNG files small. Controllers
get their colours from :data:`PALETTE` in the order they are drawn
(:func:`controller_colors`), so any controller name works and the study's
first controllers keep the first colours. The module knows nothing of the
study's robots and controllers beyond what it is given (``summary`` and
the arguments).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..io import write_atomic
from ..sim.result import load_result

__all__ = [
    "PALETTE",
    "controller_colors",
    "joint_figure",
    "kr_figure",
    "iae_bar_chart",
    "robot_figures",
    "figure_names",
    "figure_captions",
    "DPI",
]

#: Resolution of the PNG files [dots per inch].
DPI = 80

#: Colours of the controllers, in the order they are drawn: matplotlib's tab10,
#: the viewer's colours too (the study draws FSMC first, blue, then SMC, orange).
PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)


def controller_colors(labels) -> dict:
    """label -> colour of :data:`PALETTE`, in the order of ``labels`` (repeats after ten)."""
    unique = list(dict.fromkeys(labels))
    return {label: PALETTE[i % len(PALETTE)] for i, label in enumerate(unique)}


def _pyplot():
    # Deferred: matplotlib is slow to import and only the figure writers need it.
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _is_prismatic(joint_type) -> bool:
    return bool(joint_type) and "prismatic" in str(joint_type).lower()


def _units(joint_type) -> tuple[str, str]:
    """(position unit, torque unit) of a joint."""
    return ("m", "N") if _is_prismatic(joint_type) else ("rad", "N m")


def _save(fig, path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    _pyplot().close(fig)
    return write_atomic(path, buf.getvalue())


def figure_names(key: str, n_joints: int) -> list[str]:
    """File names of the joint figures of robot ``key`` (Figures 4, 5 for the two-link)."""
    if key == "two_link":
        return [f"fig{4 + j}_two_link_joint{j + 1}.png" for j in range(n_joints)]
    return [f"fig_{key}_joint{j + 1}.png" for j in range(n_joints)]


def joint_figure(
    results: dict,
    joint: int,
    title: str,
    path,
    labels: dict | None = None,
    colors: dict | None = None,
) -> Path:
    """Position, error and torque of one joint, every result overlaid.

    Parameters
    ----------
    results : dict of label -> Result
        Drawn in order; the first result's reference is drawn as "desired".
    joint : int
        Joint index.
    title : str
        Figure title.
    path : path
        PNG file, written atomically.
    labels : dict, optional
        label -> legend text.
    colors : dict, optional
        label -> colour; default :func:`controller_colors` in the order of ``results``.
    """
    plt = _pyplot()
    labels = labels or {}
    colors = colors or controller_colors(results)
    first = next(iter(results.values()))
    jtype = (first.metadata.get("joint_types") or [None] * first.q.shape[1])[joint]
    pu, tu = _units(jtype)
    fig, axes = plt.subplots(
        4, 1, figsize=(7.5, 9.0), gridspec_kw={"height_ratios": [1, 1, 1, 0.8]}
    )
    ax, zoom = axes[:3], axes[3]
    for a in ax[:2]:
        a.sharex(ax[2])
    # A 50 ms window in the middle of the run shows what the full-length torque
    # panel cannot: whether the torque switches from sample to sample.
    t_mid = 0.5 * (first.t[0] + first.t[-1])
    win = (first.t >= t_mid) & (first.t <= t_mid + 0.05)
    ax[0].plot(first.t, first.qd[:, joint], "k--", lw=1.4, label="desired")
    # Draw the last result first so the first (FSMC) stays on top.
    items = list(results.items())
    for label, r in items[::-1]:
        c = colors.get(label)
        name = labels.get(label, label)
        ax[0].plot(r.t, r.q[:, joint], color=c, lw=1.0, label=name)
        ax[1].plot(r.t, r.error[:, joint], color=c, lw=0.9, label=name)
        ax[2].plot(r.t, r.tau[:, joint], color=c, lw=0.5, label=name, alpha=0.85)
        w = win if r.t.size == first.t.size else (r.t >= t_mid) & (r.t <= t_mid + 0.05)
        zoom.step(r.t[w], r.tau[w, joint], where="post", color=c, lw=0.9, label=name)
    ax[0].set_ylabel(f"position [{pu}]")
    ax[0].set_title("(a) desired and actual position", fontsize=10)
    ax[1].set_ylabel(f"error qd - q [{pu}]")
    ax[1].set_title("(b) tracking error", fontsize=10)
    ax[1].axhline(0.0, color="0.6", lw=0.6)
    ax[2].set_ylabel(f"torque [{tu}]" if tu == "N m" else f"force [{tu}]")
    ax[2].set_title("(c) applied " + ("torque" if tu == "N m" else "force"), fontsize=10)
    ax[2].set_xlabel("time [s]")
    zoom.set_ylabel(ax[2].get_ylabel())
    zoom.set_xlabel("time [s]")
    zoom.set_title(f"(d) zoom: {t_mid:g} s to {t_mid + 0.05:g} s (held samples)", fontsize=10)
    wanted = ["desired"] + [labels.get(label, label) for label in results]
    for a in axes:
        a.grid(True, lw=0.4, alpha=0.6)
        handles, names = a.get_legend_handles_labels()
        order = sorted(range(len(names)), key=lambda i: wanted.index(names[i]))
        a.legend([handles[i] for i in order], [names[i] for i in order], fontsize=8, loc="best")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def kr_figure(result, title: str, path, color: str = PALETTE[0]) -> Path:
    """kr(t) of the adaptive FSMC per joint (in ``color``), with the bounds k/9 and 8k/9 [N m]."""
    plt = _pyplot()
    kr = result.signals["kr"]
    n = kr.shape[1]
    params = (result.metadata.get("controller") or {}).get("params") or {}
    k = np.broadcast_to(np.asarray(params.get("k", np.nan), dtype=float), (n,))
    types = result.metadata.get("joint_types") or [None] * n
    names = result.joint_names
    fig, ax = plt.subplots(n, 1, figsize=(7.5, 1.9 * n + 0.8), sharex=True, squeeze=False)
    for j in range(n):
        a = ax[j, 0]
        a.plot(result.t, kr[:, j], color=color, lw=0.8, label="kr = k kf")
        if np.isfinite(k[j]):
            a.axhline(k[j] / 9, color="0.4", ls=":", lw=1, label="k/9, 8k/9 (bounds)")
            a.axhline(8 * k[j] / 9, color="0.4", ls=":", lw=1)
        tu = _units(types[j])[1]
        a.set_ylabel(f"kr [{tu}]")
        a.set_title(f"{names[j]}", fontsize=10)
        a.grid(True, lw=0.4, alpha=0.6)
        a.legend(fontsize=8, loc="upper right")
    ax[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def robot_figures(key: str, title: str, files: dict, out, labels: dict | None = None) -> tuple:
    """All figures of one robot from its saved runs (label -> .npz); returns ("png", names).

    Module-level so that a worker process can run it. ``labels`` maps a
    controller label to its legend text; colours follow the order of ``files``.
    """
    results = {label: load_result(path) for label, path in files.items()}
    first = next(iter(results.values()))
    n = first.q.shape[1]
    names = figure_names(key, n)
    out = Path(out)
    short = title.split(" (")[0]
    colors = controller_colors(results)
    for j in range(n):
        fig_no = f"Figure {4 + j}: " if key == "two_link" else ""
        joint_figure(
            results,
            j,
            f"{fig_no}{short}, {first.joint_names[j]}: FSMC vs SMC",
            out / names[j],
            labels=labels,
            colors=colors,
        )
    written = list(names)
    if "fsmc" in results and "kr" in results["fsmc"].signals:
        name = f"fig_kr_{key}.png"
        kr_figure(
            results["fsmc"],
            f"{short}: reaching gain kr(t) of the FSMC supervisor",
            out / name,
            color=colors["fsmc"],
        )
        written.append(name)
    return "png", written


def iae_bar_chart(summary: dict, out, *, controllers=None, labels: dict | None = None) -> list[str]:
    """Grouped bars of IAE per joint and controller, one panel per robot (log scale).

    Parameters
    ----------
    summary : dict
        ``summary["robots"][key]`` holds ``title``, ``joint_names``,
        ``joint_types`` and ``controllers`` (label -> metrics with ``iae``
        [rad s or m s]).
    out : path
        Folder of ``fig_iae.png``.
    controllers : sequence of str, optional
        The controllers drawn, in this order (which also assigns the colours);
        default: every controller of the summary, in its order.
    labels : dict, optional
        label -> legend text.

    Returns
    -------
    list of str
        ``["fig_iae.png"]``.
    """
    plt = _pyplot()
    robots = summary["robots"]
    if controllers is None:
        controllers = [c for rob in robots.values() for c in rob["controllers"]]
    controllers = list(dict.fromkeys(controllers))
    colors = controller_colors(controllers)
    legend = labels or {}
    fig, axes = plt.subplots(1, len(robots), figsize=(10, 4.2), squeeze=False)
    for a, (key, rob) in zip(axes[0], robots.items()):
        joints = rob["joint_names"] or []
        types = rob["joint_types"] or [None] * len(joints)
        width = 0.8 / len(controllers)
        x = np.arange(len(joints))
        for i, label in enumerate(controllers):
            iae = rob["controllers"].get(label, {}).get("iae")
            if iae is None:
                continue
            a.bar(
                x + (i - (len(controllers) - 1) / 2) * width,
                iae,
                width,
                label=legend.get(label, label),
                color=colors[label],
            )
        a.set_xticks(x)
        a.set_xticklabels(
            [f"{n}\n[{'m s' if _is_prismatic(t) else 'rad s'}]" for n, t in zip(joints, types)]
        )
        a.set_yscale("log")
        a.set_ylabel("IAE (log scale)")
        a.set_title(rob.get("title", key), fontsize=10)
        a.grid(True, axis="y", which="both", lw=0.4, alpha=0.5)
    axes[0, -1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle("IAE per joint (eq. 32), perturbed plant with disturbance", fontsize=11)
    fig.tight_layout()
    _save(fig, Path(out) / "fig_iae.png")
    return ["fig_iae.png"]


def figure_captions(summary: dict) -> list[tuple[str, str]]:
    """(file name, caption) of every PNG figure, in reading order."""
    out = []
    for key, rob in summary["robots"].items():
        joints = rob["joint_names"] or []
        short = rob.get("title", key)
        for j, name in enumerate(figure_names(key, len(joints))):
            fig_no = f"Figure {4 + j} (rebuilt): " if key == "two_link" else ""
            out.append(
                (name, f"{fig_no}{short}, {joints[j]}: position, error, torque; FSMC and SMC")
            )
        out.append((f"fig_kr_{key}.png", f"{short}: kr(t) of the FSMC supervisor"))
    out.append(("fig_iae.png", "IAE per joint of every controller (log scale)"))
    return [(n, c) for n, c in out if n in set(summary.get("figures", {}).get("png", [n]))]
