"""compare --gains auto: the rule's switching gains cover the scenario's own disturbance."""

import numpy as np

from fsmc_pin.analysis.gains import gain_scales, suggest_gains
from fsmc_pin.control import resolve_controller
from fsmc_pin.studies.compare import compare_plan
from fsmc_pin.studies.scenarios import load_scenario


def test_auto_gains_cover_the_scenarios_disturbance():
    plan = compare_plan(["paper_two_link"], samples=2, duration=0.05, gains="auto",
                        controllers=["smc"])  # fmt: skip
    k = np.asarray(plan[0]["params"]["controller_params"]["smc"]["k"])
    sc = load_scenario("paper_two_link")
    nominal, dt = sc.nominal_robot(), float(sc.simulation["dt"])
    bound = sc.make_disturbance().bound(nominal.nv)  # d = 5 sin 3t on every joint
    assert np.array_equal(bound, [5.0, 5.0])
    cls = resolve_controller("smc").cls
    with_d = suggest_gains(
        nominal, cls, scales=gain_scales(nominal, dt=dt, disturbance_bound=bound)
    )
    without = suggest_gains(nominal, cls, scales=gain_scales(nominal, dt=dt))
    assert np.allclose(k, with_d["k"]) and np.all(k > np.asarray(without["k"]))
