"""``fsmc-pin plot RESULT.npz [RESULT.npz ...]``: a figure of saved results (PNG, SVG or PDF).

The results are ``.npz`` files written by ``fsmc-pin run --out DIR``; several
are overlaid in one figure (one colour each, chattering traces thin and
behind; ``--layout panels`` gives each result its own torque and signal
rows). Without ``--out`` the figure is written beside the first result:
``<stem>.png`` for one file, ``<stem>_overlay.png`` for several. Every input
and every target (the figure, the ``--svg`` beside it, the dpi) is checked
before anything is drawn; each file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..files import check_output_file
from ..limits import MAX_DPI
from ..plots import FIGURE_FORMATS, check_signals, plot_results, save_figure
from ..sim.result import load_result

__all__ = ["NAME", "HELP", "ORDER", "add_arguments", "run", "default_output"]

NAME = "plot"
HELP = "draw saved results (.npz of run --out) as a figure: position, error, torque, signals"
ORDER = 45


def add_arguments(parser) -> None:
    parser.add_argument(
        "results", nargs="+", metavar="RESULT.npz", help="result files; several are overlaid"
    )
    parser.add_argument(
        "--joints",
        default=None,
        metavar="J,J",
        help="joints to draw: numbers from 1 or names, comma-separated (default: all)",
    )
    parser.add_argument(
        "--signals",
        default="",
        metavar="S,S",
        help="controller signals to draw below the torque, e.g. s,kr (default: none)",
    )
    parser.add_argument(
        "--labels",
        default=None,
        metavar="A,B",
        help="legend text per file, comma-separated (default: the controller names)",
    )
    parser.add_argument(
        "--layout",
        choices=("overlay", "panels"),
        default="overlay",
        help="overlay: every result on the same axes; panels: torque and signals one row "
        "per result (default: overlay)",
    )
    parser.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="figure file, .png, .svg or .pdf (default: beside the first result, "
        "<stem>.png, or <stem>_overlay.png for several results)",
    )
    parser.add_argument(
        "--svg", action="store_true", help="also write the SVG beside a .png or .pdf --out"
    )
    parser.add_argument(
        "--dpi", type=int, default=200, metavar="N", help="PNG resolution (default 200)"
    )
    parser.add_argument("--title", default=None, metavar="TEXT", help="figure title")


def _split(text) -> list[str]:
    return [x.strip() for x in (text or "").split(",") if x.strip()]


def default_output(paths) -> Path:
    """Where the figure goes without ``--out``: beside the first result file."""
    first = Path(paths[0])
    return first.with_name(first.stem + ("_overlay" if len(paths) > 1 else "") + ".png")


def _joint_names(result, path, tokens) -> list[str] | None:
    """``--joints`` tokens (numbers from 1 or names) as joint names of ``result``."""
    if not tokens:
        return None
    names = result.joint_names
    out = []
    for tok in tokens:
        if tok.isdigit() and 1 <= int(tok) <= len(names):
            out.append(names[int(tok) - 1])
        elif tok in names:
            out.append(tok)
        else:
            raise InputError(
                f"{path}: no joint {tok!r} (--joints takes 1..{len(names)} or {', '.join(names)})"
            )
    return list(dict.fromkeys(out))


def _labels(args, results) -> list[str] | None:
    labels = _split(args.labels)
    if args.labels is not None and len(labels) != len(results):
        raise InputError(
            f"--labels {args.labels!r}: {len(labels)} label(s) for {len(results)} result file(s)"
        )
    if labels:
        return labels
    ctrl = [str((r.metadata.get("controller") or {}).get("name", "?")) for r in results]
    if len(set(ctrl)) == len(ctrl):
        return ctrl
    stems = [Path(p).stem for p in args.results]
    return stems if len(set(stems)) == len(stems) else None


def _check_out(args) -> Path:
    out = Path(args.out) if args.out is not None else default_output(args.results)
    if out.suffix.lower().lstrip(".") not in FIGURE_FORMATS:
        raise InputError(
            f"--out {out}: unknown figure format {out.suffix or '(no suffix)'!r} "
            f"(use {', '.join('.' + f for f in FIGURE_FORMATS)})"
        )
    if not 1 <= args.dpi <= MAX_DPI:
        raise InputError(f"--dpi {args.dpi}: must be from 1 to {MAX_DPI} (limits.MAX_DPI)")
    out = check_output_file(out, "--out")
    if args.svg and out.suffix.lower() != ".svg":
        # Both targets are checked before the figure is drawn, so that a refused
        # SVG never leaves the PNG (or PDF) written.
        check_output_file(out.with_suffix(".svg"), "--svg")
    return out


def run(args) -> int:
    out = _check_out(args)
    results = [load_result(p) for p in args.results]
    tokens, signals = _split(args.joints), _split(args.signals)
    if args.joints is not None and not tokens:
        raise InputError(f"--joints {args.joints!r}: no joint given")
    joints = _joint_names(results[0], args.results[0], tokens)
    for path, r in zip(args.results, results):
        for name in joints or ():
            if name not in r.joint_names:
                raise InputError(f"{path}: no joint {name!r} (it has {', '.join(r.joint_names)})")
        check_signals(r, signals, str(path))
    fig = plot_results(
        results,
        _labels(args, results),
        joints,
        signals,
        layout=args.layout,
        title=args.title,
    )
    for path in save_figure(fig, out, dpi=args.dpi, svg=args.svg):
        print(f"figure written to {path}")
    return 0
