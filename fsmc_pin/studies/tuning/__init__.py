"""The tuning studies: the FSMC's open parameters and the smc_bl layer width (docs/tuning.md).

``python -m fsmc_pin.studies.tuning`` reruns them (:func:`main`, :mod:`.study`).
The parts: :mod:`.common` (runs, criterion, evaluated points), :mod:`.fsmc`,
:mod:`.smc_bl`, :mod:`.rule` (the layer-width rule), :mod:`.report`, and
:mod:`.gain_rule_study` (the blind gain rule's default bandwidth).
"""

from .common import ARMS, HF_SHARE_MAX, STUDY_DURATION, TV_RATIO_MAX, choose, evaluate, run_one
from .fsmc import GRID, QUICK_GRID, SI_GRID, SUP_RATIOS, gains, run_study, si_params
from .report import markdown_report, smc_bl_report
from .rule import mass_scale, phi_rule, smallest_mass_eigenvalue
from .smc_bl import SMC_BL_RHO, SMC_BL_RHOS, run_smc_bl_study
from .study import main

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
    "main",
]
