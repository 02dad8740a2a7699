"""The tuning study's figure: normalized IAE against the chattering ratio, per arm."""

from __future__ import annotations

import math

from .common import TV_RATIO_MAX, point_key

__all__ = ["tuning_figure", "DPI"]

#: Resolution of the study's PNG [dots per inch].
DPI = 110


def tuning_figure(study: dict, fig=None):
    """nIAE vs TV ratio per arm, every evaluated point, the choices ringed; returns the Figure.

    A plain :class:`matplotlib.figure.Figure` (no pyplot, no backend switch),
    or ``fig`` drawn into.
    """
    from matplotlib.figure import Figure  # deferred: matplotlib is slow to import

    arms = study["arms"]
    fig = Figure(figsize=(5.2 * len(arms), 4.2)) if fig is None else fig
    axes = fig.subplots(1, len(arms), squeeze=False)
    marks = {point_key(study["chosen"]): "tab:red", point_key(study["chosen_si"]): "tab:orange"}
    groups = (("stage1", "o"), ("stage2", "o"), ("stage_si", "s"))
    for ax, arm in zip(axes[0], arms):
        for name, marker in groups:
            for p in study[name]:
                e = p["per_arm"][arm]
                if not math.isfinite(e["nIAE"]):
                    continue
                ok = p["admissible"]
                ax.scatter(
                    e["tv_ratio"],
                    e["nIAE"],
                    s=18,
                    c=("tab:blue" if marker == "o" else "tab:green") if ok else "tab:gray",
                    marker=marker if ok else "x",
                    alpha=0.8,
                )
                if point_key(p["point"]) in marks:
                    ax.scatter(
                        e["tv_ratio"],
                        e["nIAE"],
                        s=140,
                        facecolors="none",
                        edgecolors=marks[point_key(p["point"])],
                        linewidths=1.5,
                    )
        ax.axvline(TV_RATIO_MAX, color="tab:red", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_xlabel("chattering index / PD's (worst joint)")
        ax.set_ylabel("IAE / PD's IAE (mean over joints)")
        ax.set_title(f"{arm}, {study['duration']:g} s")
        ax.grid(True, which="both", lw=0.3)
    fig.suptitle(
        "FSMC tuning. Circles: normalized grid, squares: SI grid; grey x: not admissible on both "
        "arms; red ring: chosen, orange ring: best SI set; dashed: TV bound",
        fontsize=8,
    )
    fig.tight_layout()
    return fig
