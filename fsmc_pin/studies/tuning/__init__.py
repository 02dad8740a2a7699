"""The tuning studies: the FSMC's parameters, smc_bl's layer, the gain rule's bandwidth and filter.

The first study picks the FSMC's open parameters (docs/tuning.md).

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

Run ``fsmc-pin tune --out DIR [--jobs N] [--quick]``; it writes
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

A third, ``--stage gain_rule`` (:func:`run_gain_rule_study`,
:mod:`.gain_rule_study`), picks the blind gain rule's default bandwidth.

A fourth, ``--stage time_constants`` (:func:`run_time_constant_study`,
:mod:`.time_constants`), chooses the rule's s' filter cut-off as a multiple
of the bandwidth and records what the rule's boundary layer (the FSMC's,
derived, not chosen) costs against the sample-time floor.

The parts: :mod:`.common` (runs, criterion), :mod:`.fsmc` (the FSMC study),
:mod:`.rule` (``phi_rule``, ``mass_scale``), :mod:`.smc_bl` (the smc_bl
study), :mod:`.gain_rule_study`, :mod:`.report` (Markdown) and
:mod:`.figures`. The command line is ``fsmc-pin tune`` (:mod:`fsmc_pin.cli.tune`).
"""

from .common import ARMS, HF_SHARE_MAX, STUDY_DURATION, TV_RATIO_MAX, choose, evaluate, run_one
from .fsmc import GRID, QUICK_GRID, SI_GRID, SUP_RATIOS, gains, run_study, si_params
from .gain_rule_study import run_gain_rule_study, write_gain_rule_study
from .report import markdown_report, smc_bl_report
from .rule import mass_scale, phi_rule, smallest_mass_eigenvalue
from .smc_bl import SMC_BL_RHO, SMC_BL_RHOS, run_smc_bl_study
from .time_constants import run_time_constant_study, scenario_scales, time_constant_report

__all__ = [
    "ARMS",
    "GRID",
    "SI_GRID",
    "QUICK_GRID",
    "SUP_RATIOS",
    "STUDY_DURATION",
    "TV_RATIO_MAX",
    "HF_SHARE_MAX",
    "gains",
    "si_params",
    "run_one",
    "evaluate",
    "choose",
    "run_study",
    "markdown_report",
    "SMC_BL_RHOS",
    "SMC_BL_RHO",
    "mass_scale",
    "smallest_mass_eigenvalue",
    "phi_rule",
    "run_smc_bl_study",
    "smc_bl_report",
    "run_gain_rule_study",
    "write_gain_rule_study",
    "run_time_constant_study",
    "time_constant_report",
    "scenario_scales",
]
