"""The study that picks the FSMC's open parameters (docs/tuning.md), rerunnable.

The paper leaves open the normalization of ``s`` and ``s'`` before Table 1
(``s_scale`` [rad/s], ``ds_scale`` [rad/s^2], ``s_sup_scale`` for the
supervisor) and how ``s'`` is estimated (``ds_cutoff_hz`` of the low-pass on
the backward difference, ``ds_init``). This module sweeps them for the
adaptive FSMC on both of the paper's arms, as bundled (``paper_two_link``
and ``paper_scara``: perturbed plant, ``d = 5 sin 3t``, the paper's gains),
and picks ONE parameter set by a criterion fixed before the sweep and blind
to every other controller except the FSMC's own PD part:

* **tracking**: the normalized IAE of an arm is the mean over its joints of
  ``IAE_j(FSMC) / IAE_j(PD)``, where PD is ``kp E + kd E'`` with the same
  gains, i.e. the FSMC with its robust term removed. It is dimensionless,
  so revolute and prismatic joints and both arms can be compared; 1 means
  the fuzzy term removes nothing of the PD error, 0 all of it.
* **chattering bound** (admissibility): on every joint of both arms, the
  chattering index (total variation of the applied torque per second) is
  at most :data:`TV_RATIO_MAX` times the PD's on the same joint, and the
  share of torque power above 10 Hz is at most :data:`HF_SHARE_MAX`. A run
  that diverges is not admissible.
* **choice**: among admissible points, the smallest worst-arm normalized
  IAE (``max`` over the two arms); ties (within 1e-9) go to the smaller
  worst-arm chattering ratio.

The conventional SMC is never run here. Stages, each on both arms:

1. full grid :data:`GRID` of ``s_scale x ds_scale x ds_cutoff_hz``
   (``s_sup_scale = s_scale``, ``ds_init = "zero"``) at :data:`STUDY_DURATION`;
2. around the stage-1 choice, one factor at a time: ``ds_init`` in
   ``{"zero", "difference"}`` and ``s_sup_scale / s_scale`` in
   :data:`SUP_RATIOS`; the same criterion decides;
3. the chosen point and the PD at the scenarios' full duration (20 s), to
   check that the choice stands on the full run.

Run ``python -m fsmc_pin.studies.tuning --out DIR [--jobs N] [--quick]``; it writes
``DIR/tuning.json`` (every run, the criterion, the choice), ``DIR/tuning.md``
(the tables) and ``DIR/tuning_iae_vs_chattering.png``, each atomically.

A second stage, ``--stage smc_bl`` (:func:`run_smc_bl_study`), picks the
boundary-layer width ``phi`` of the ``smc_bl`` baseline by the same kind of
criterion (IAE relative to the PD, the same chattering bound, the FSMC never
run). ``phi`` is swept relative to what the sampled loop can hold:
``phi = rho K dt / m_min`` (:func:`phi_rule`), where ``m_min`` is the
smallest eigenvalue of the nominal mass matrix along the run
(:func:`mass_scale`). Inside the layer ``sat(s / phi)`` is a gain ``K / phi``
on ``s``, and with the zero-order hold one sample changes ``s`` by about
``dt K / (m phi) s``: the slowest-inertia direction over-corrects (a
sampled-loop oscillation) when ``rho < 1`` and diverges within the layer
when ``rho < 1/2``. It writes ``DIR/smc_bl.json`` and ``DIR/smc_bl.md``.

This module is the public entry point and the command line (:func:`main`); the
parts are modules of their own: :mod:`.common` (runs, criterion),
:mod:`.fsmc` (the FSMC study), :mod:`.rule` (``phi_rule``,
``mass_scale``), :mod:`.smc_bl` (the smc_bl study) and
:mod:`.report` (Markdown, figure).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from ...errors import FsmcError
from ..runner import default_workers
from .fsmc import (
    run_study,
)
from .report import markdown_report, smc_bl_report
from .smc_bl import (
    run_smc_bl_study,
)

_log = logging.getLogger(__name__)

__all__ = ["main"]


def main(argv=None) -> int:
    """Command line: ``python -m fsmc_pin.studies.tuning [--stage S] [--out DIR] [--quick] ...``.

    Prints the report and the choice; returns the exit status (2 on an
    :class:`~fsmc_pin.errors.FsmcError`, reported in one line on stderr).
    """
    ap = argparse.ArgumentParser(
        prog="python -m fsmc_pin.studies.tuning", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--out", default="results/tuning", metavar="DIR", help="output folder")
    ap.add_argument("--quick", action="store_true", help="tiny grid at 2 s (smoke run)")
    ap.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="worker processes (default: the usable cores, as every command)",
    )
    ap.add_argument("--figure", default=None, metavar="PNG", help="figure path (default in DIR)")
    ap.add_argument(
        "--stage",
        choices=("fsmc", "smc_bl"),
        default="fsmc",
        help="fsmc: the FSMC's normalization and s' filter (default); smc_bl: the "
        "boundary-layer width of the smc_bl baseline",
    )
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")  # the study's progress
    jobs = default_workers() if args.jobs is None else args.jobs
    try:
        if args.stage == "smc_bl":
            study = run_smc_bl_study(args.out, quick=args.quick, jobs=jobs)
        else:
            study = run_study(args.out, quick=args.quick, jobs=jobs, figure=args.figure)
    except FsmcError as exc:
        _log.error("error: %s", exc)
        return 2
    report = smc_bl_report(study) if args.stage == "smc_bl" else markdown_report(study)
    sys.stdout.write(
        f"{report}\nchosen: {json.dumps(study['chosen'])}; wall {study['wall_time_s']:.0f} s\n"
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
