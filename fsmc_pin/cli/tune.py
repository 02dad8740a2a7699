"""``fsmc-pin tune``: rerun a tuning study (docs/tuning.md).

Four studies, each blind to which controller wins: the FSMC's open
parameters (``--stage fsmc``, the default), the boundary-layer width of the
smc_bl baseline (``--stage smc_bl``), the blind gain rule's default
bandwidth (``--stage gain_rule``) and its boundary-layer and s' filter time
constants (``--stage time_constants``). Each prints its report and writes it
(JSON, Markdown, and for ``fsmc`` the figure) into ``--out``.
"""

from __future__ import annotations

import json
import sys

from ..errors import InputError
from ..studies.runner import default_workers
from ..studies.tuning import (
    markdown_report,
    run_gain_rule_study,
    run_smc_bl_study,
    run_study,
    run_time_constant_study,
    smc_bl_report,
    time_constant_report,
    write_gain_rule_study,
)

NAME = "tune"
HELP = (
    "rerun a tuning study: the FSMC's parameters, smc_bl's layer width, the gain rule's "
    "bandwidth and time constants"
)
ORDER = 50

#: Stage -> its default output folder.
STAGES = {
    "fsmc": "results/tuning",
    "smc_bl": "results/tuning",
    "gain_rule": "results/gain_rule",
    "time_constants": "results/time_constants",
}


def add_arguments(parser) -> None:
    parser.add_argument(
        "--stage",
        choices=tuple(STAGES),
        default="fsmc",
        help="fsmc: the FSMC's normalization and s' filter (default); smc_bl: the "
        "boundary-layer width of the smc_bl baseline; gain_rule: the blind gain rule's "
        "default bandwidth; time_constants: the rule's boundary-layer rate and s' filter "
        "cut-off per omega",
    )
    parser.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default: results/tuning, "
        "results/gain_rule or results/time_constants for those stages)"
    )  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="tiny grid at 2 s (smoke run)")
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="worker processes (default: the usable cores, as every command)",
    )
    parser.add_argument(
        "--figure", default=None, metavar="PNG", help="figure path (--stage fsmc; default in DIR)"
    )


def _refuse_options_of_other_stages(args) -> None:
    allowed = {
        "fsmc": {"quick", "jobs", "figure"},
        "smc_bl": {"quick", "jobs"},
        "gain_rule": set(),
        "time_constants": {"quick", "jobs"},
    }
    given = {"quick": args.quick, "jobs": args.jobs is not None, "figure": args.figure is not None}
    for option, used in given.items():
        if used and option not in allowed[args.stage]:
            raise InputError(f"--{option}: not an option of --stage {args.stage}")
    if args.jobs is not None and (isinstance(args.jobs, bool) or args.jobs < 1):
        raise InputError(f"--jobs {args.jobs}: must be a positive integer")


def run(args) -> int:
    _refuse_options_of_other_stages(args)
    out = args.out if args.out is not None else STAGES[args.stage]
    if args.stage == "gain_rule":
        study = run_gain_rule_study()
        sys.stdout.write(write_gain_rule_study(study, out) + "\n")
        return 0
    jobs = default_workers() if args.jobs is None else args.jobs
    if args.stage == "time_constants":
        study = run_time_constant_study(out, quick=args.quick, jobs=jobs)
        sys.stdout.write(
            f"{time_constant_report(study)}\nchosen: {json.dumps(study['chosen'])}; "
            f"wall {study['wall_time_s']:.0f} s\n"
        )
        return 0
    if args.stage == "smc_bl":
        study = run_smc_bl_study(out, quick=args.quick, jobs=jobs)
        report = smc_bl_report(study)
    else:
        study = run_study(out, quick=args.quick, jobs=jobs, figure=args.figure)
        report = markdown_report(study)
    sys.stdout.write(
        f"{report}\nchosen: {json.dumps(study['chosen'])}; wall {study['wall_time_s']:.0f} s\n"
    )
    return 0
