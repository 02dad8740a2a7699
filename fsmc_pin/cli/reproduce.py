"""``fsmc-pin reproduce``: the paper's Sec. 5 end to end (Table 3, Figures 4-5, claims)."""

from __future__ import annotations

from pathlib import Path

from ..studies.reproduce import reproduce

NAME = "reproduce"
HELP = "reproduce the paper's experiments: Table 3, Figures 4-5, a verdict on every claim"
ORDER = 5


def add_arguments(parser) -> None:
    parser.add_argument(
        "--out",
        default="reproduction",
        metavar="DIR",
        help="output folder for tables, figures, runs and report (default: reproduction)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="smoke run: 1 s per run, fewer sensitivity points (numbers are not the study's)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="K",
        help="worker processes for the independent runs (default: the usable cores, as "
        "every command; 1: no pool)",
    )
    parser.add_argument(
        "--doc",
        default=None,
        metavar="FILE",
        help="also write the report as this Markdown file (e.g. docs/reproduction.md), "
        "its figures copied to img/repro_*.png beside it",
    )
    parser.add_argument("--no-html", action="store_true", help="do not write the HTML animations")
    parser.add_argument(
        "--duration", type=float, default=None, metavar="T", help="simulated time of every run [s]"
    )


def run(args) -> int:
    # Every option (workers, duration, --out, --doc) is checked by reproduce() before
    # any run; SIGTERM ends the pool's workers as Ctrl-C does (exit 143, see fsmc_pin.cli).
    summary = reproduce(
        args.out,
        quick=args.quick,
        workers=args.workers,
        doc=args.doc,
        html=not args.no_html,
        duration=args.duration,
    )
    out = Path(args.out)
    print((out / "table3.md").read_text())
    print((out / "claims.md").read_text())
    t = summary["timing"]
    print(
        f"{len(summary['runs'])} runs; wall {t['total_s']:.1f} s (runs {t['runs_s']:.1f} s, "
        f"figures {t['figures_s']:.1f} s). Written to {out}/ (report.md, table3.md/.json, "
        "context, claims, sensitivity, fig*.png, runs/*.npz)"
    )
    return 0
