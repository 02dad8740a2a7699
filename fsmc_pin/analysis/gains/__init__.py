"""The blind gain rule, measured and checked on any arm (``fsmc-pin gains``).

The rule itself (each controller's gains from one bandwidth and the arm's
scales) is the controllers' own, in :mod:`fsmc_pin.control.gain_rule`; this
package measures the scales on an arm and checks the gains it gives:

* :mod:`.scales`: :func:`gain_scales`, the arm's
  :class:`~fsmc_pin.control.gain_rule.GainScales` (inertia, gravity,
  friction and Coriolis bounds over the sampled poses and velocities);
* :mod:`.rule`: :func:`suggest_gains` and :func:`checked_gains`, the rule
  run for one or several controllers, with the checks below;
* :mod:`.checks`: the checks at the sample time (zero-order-hold stability of
  the PD and TDC loops) and against the effort limits, and
  :class:`GainRiskWarning` for what remains;
* :mod:`.probe`: :class:`ArmProbe`, the dynamics the checks sample.

docs/tuning.md ("The blind gain rule") says how the rule and its default
bandwidth were chosen.
"""

from .checks import (
    GAIN_MARGIN,
    GainCheck,
    GainRiskWarning,
    arm_checks,
    compromise_bandwidth,
    controller_checks,
    floor_bandwidth,
    gravity_share,
    loop_family,
    pd_loop_stable,
    tdc_stable_interval,
    zoh_pd_polynomial,
    zoh_tdc_polynomial,
)
from .probe import ArmProbe
from .rule import (
    DEFAULT_BANDWIDTH_HZ,
    GainRuleResult,
    RuleGains,
    checked_gains,
    has_gain_rule,
    suggest_gains,
)
from .scales import DEFAULT_SAMPLES, gain_scales, searched_coupling

__all__ = [
    "DEFAULT_BANDWIDTH_HZ",
    "DEFAULT_SAMPLES",
    "gain_scales",
    "searched_coupling",
    "suggest_gains",
    "has_gain_rule",
    "checked_gains",
    "GainRuleResult",
    "RuleGains",
    "GainCheck",
    "GainRiskWarning",
    "GAIN_MARGIN",
    "zoh_pd_polynomial",
    "pd_loop_stable",
    "zoh_tdc_polynomial",
    "tdc_stable_interval",
    "floor_bandwidth",
    "compromise_bandwidth",
    "ArmProbe",
    "loop_family",
    "gravity_share",
    "controller_checks",
    "arm_checks",
]
