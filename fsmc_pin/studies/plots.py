"""Matplotlib figures of the reproduction (Agg backend, PNG files).

* :func:`joint_figure`: one joint of one robot, FSMC and SMC overlaid:
  (a) desired and actual position, (b) tracking error, (c) applied torque;
  the paper's Figures 4 and 5 (two-link, links 1 and 2) and the SCARA
  figures.
* :func:`kr_figure`: the reaching gain kr(t) of the FSMC's supervisor per
  joint, with its bounds k/9 and 8k/9.
* :func:`iae_bar_chart`: IAE per joint of every controller, both robots.

Figures are drawn at :data:`DPI` to keep the PNG files small.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = [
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

# Same colours as the viewer (matplotlib tab10): FSMC blue, SMC orange.
_COLORS = {
    "fsmc": "#1f77b4",
    "smc": "#ff7f0e",
    "smc_bl": "#2ca02c",
    "fuzzy_smc": "#d62728",
    "pd": "#9467bd",
    "pd_gravity": "#8c564b",
    "ctc": "#e377c2",
}


def _pyplot():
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
    import io

    from ..io import write_atomic

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    _pyplot().close(fig)
    return write_atomic(path, buf.getvalue())


def figure_names(key: str, n_joints: int) -> list[str]:
    """File names of the joint figures of robot ``key`` (Figures 4, 5 for the two-link)."""
    if key == "two_link":
        return [f"fig{4 + j}_two_link_joint{j + 1}.png" for j in range(n_joints)]
    return [f"fig_{key}_joint{j + 1}.png" for j in range(n_joints)]


def joint_figure(results: dict, joint: int, title: str, path, labels: dict | None = None) -> Path:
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
    """
    plt = _pyplot()
    labels = labels or {}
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
        c = _COLORS.get(label)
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


def kr_figure(result, title: str, path) -> Path:
    """kr(t) of the adaptive FSMC per joint, with the bounds k/9 and 8k/9 [N m]."""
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
        a.plot(result.t, kr[:, j], color=_COLORS["fsmc"], lw=0.8, label="kr = k kf")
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


def robot_figures(key: str, title: str, files: dict, out) -> tuple:
    """All figures of one robot from its saved runs (label -> .npz); returns ("png", names).

    Module-level so that a worker process can run it.
    """
    from ..sim.result import load_result
    from .reproduce import LABELS

    results = {label: load_result(path) for label, path in files.items()}
    first = next(iter(results.values()))
    n = first.q.shape[1]
    names = figure_names(key, n)
    out = Path(out)
    short = title.split(" (")[0]
    for j in range(n):
        fig_no = f"Figure {4 + j}: " if key == "two_link" else ""
        joint_figure(
            results,
            j,
            f"{fig_no}{short}, {first.joint_names[j]}: FSMC vs SMC",
            out / names[j],
            labels=LABELS,
        )
    written = list(names)
    if "fsmc" in results and "kr" in results["fsmc"].signals:
        name = f"fig_kr_{key}.png"
        kr_figure(
            results["fsmc"], f"{short}: reaching gain kr(t) of the FSMC supervisor", out / name
        )
        written.append(name)
    return "png", written


def iae_bar_chart(summary: dict, out) -> list[str]:
    """Grouped bars of IAE per joint and controller, one panel per robot (log scale)."""
    from .reproduce import CONTEXT_CONTROLLERS, LABELS, MAIN_CONTROLLERS, ROBOTS

    plt = _pyplot()
    robots = summary["robots"]
    labels = MAIN_CONTROLLERS + CONTEXT_CONTROLLERS
    fig, axes = plt.subplots(1, len(robots), figsize=(10, 4.2), squeeze=False)
    for a, (key, rob) in zip(axes[0], robots.items()):
        joints = rob["joint_names"] or []
        types = rob["joint_types"] or [None] * len(joints)
        width = 0.8 / len(labels)
        x = np.arange(len(joints))
        for i, label in enumerate(labels):
            iae = rob["controllers"][label].get("iae")
            if iae is None:
                continue
            a.bar(
                x + (i - (len(labels) - 1) / 2) * width,
                iae,
                width,
                label=LABELS[label],
                color=_COLORS.get(label),
            )
        a.set_xticks(x)
        a.set_xticklabels(
            [f"{n}\n[{'m s' if _is_prismatic(t) else 'rad s'}]" for n, t in zip(joints, types)]
        )
        a.set_yscale("log")
        a.set_ylabel("IAE (log scale)")
        a.set_title(ROBOTS[key][1], fontsize=10)
        a.grid(True, axis="y", which="both", lw=0.4, alpha=0.5)
    axes[0, -1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle("IAE per joint (eq. 32), perturbed plant with disturbance", fontsize=11)
    fig.tight_layout()
    _save(fig, Path(out) / "fig_iae.png")
    return ["fig_iae.png"]


def figure_captions(summary: dict) -> list[tuple[str, str]]:
    """(file name, caption) of every PNG figure, in reading order."""
    from .reproduce import ROBOTS

    out = []
    for key, rob in summary["robots"].items():
        joints = rob["joint_names"] or []
        short = ROBOTS[key][1]
        for j, name in enumerate(figure_names(key, len(joints))):
            fig_no = f"Figure {4 + j} (rebuilt): " if key == "two_link" else ""
            out.append(
                (name, f"{fig_no}{short}, {joints[j]}: position, error, torque; FSMC and SMC")
            )
        out.append((f"fig_kr_{key}.png", f"{short}: kr(t) of the FSMC supervisor"))
    out.append(("fig_iae.png", "IAE per joint of every controller (log scale)"))
    return [(n, c) for n, c in out if n in set(summary.get("figures", {}).get("png", [n]))]
