"""The bounds of fsmc_pin.limits: one table, short quotes, absurd values refused before work."""

import numpy as np
import pytest

from fsmc_pin import InputError, load_robot
from fsmc_pin.studies.scenarios import load_scenario

# -- the bounds of fsmc_pin.limits ------------------------------------------------------


def test_the_bounds_table_names_every_bound():
    from fsmc_pin import limits

    names = {n for n in dir(limits) if n.startswith(("MAX_", "MIN_"))}
    assert names == set(limits.BOUNDS)
    for name, (value, _unit, where) in limits.BOUNDS.items():
        assert getattr(limits, name) == value and value > 0 and where


def test_quote_keeps_messages_short():
    from fsmc_pin.limits import quote

    assert quote(1e308) == "1e+308"
    assert quote(55) == "55"
    assert quote("9" * 700) == "9999999999... (700 digits)"
    assert quote("-" + "9" * 700) == "-999999999... (700 digits)"
    assert quote("x" * 50) == "xxxxxxxxxx... (50 characters)"


def test_simulate_refuses_absurd_timing_before_any_work(two_link_robot):
    from fsmc_pin.control.registry import make_controller
    from fsmc_pin.sim.simulate import simulate
    from fsmc_pin.sim.trajectories import paper_two_link_reference

    plant = two_link_robot
    ctrl = make_controller("pd", load_robot("two_link_payload"), dt=1e-3, kp=55.0, kd=22.0)
    ref = paper_two_link_reference()
    with pytest.raises(InputError, match=r"substeps 1000000000: must be at most 1000"):
        simulate(plant, ctrl, ref, 0.01, dt=1e-3, substeps=10**9)
    with pytest.raises(InputError, match=r"duration 1e\+308: must be at most 1e\+09 \[s\]"):
        simulate(plant, ctrl, ref, 1e308, dt=1e-3)
    with pytest.raises(InputError, match=r"dt=1e\+09: must be from 1e-09 to 1 \[s\]"):
        simulate(plant, ctrl, ref, 1e9, dt=1e9)


def test_many_substeps_give_the_same_run_in_smaller_chunks():
    """Past 8 substeps a chunk is shorter (bounded grids); the numbers do not change."""
    from fsmc_pin.sim import recording

    scenario = load_scenario("paper_two_link")  # a sine disturbance: sampled per stage
    saved = recording.CHUNK_SAMPLES
    try:
        recording.CHUNK_SAMPLES = 32  # chunks of 32 * 8 / 16 = 16 samples
        a = scenario.run("pd", duration=0.05, substeps=16)
        recording.CHUNK_SAMPLES = 10**6  # one chunk for the whole run
        b = scenario.run("pd", duration=0.05, substeps=16)
    finally:
        recording.CHUNK_SAMPLES = saved
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "4", 2.5])
def test_library_counts_that_are_not_whole_numbers_are_input_errors(bad, two_link_robot):
    """nan, inf or text as a count or a seed of the Python API: one InputError, not ValueError."""
    from fsmc_pin.analysis.gains import gain_scales
    from fsmc_pin.studies.sweep import check_workers, resolve_params

    with pytest.raises(InputError, match=r"--samples .*: must be a positive integer"):
        resolve_params("paper_two_link", samples=bad, controllers=["pd"])
    with pytest.raises(InputError, match=r"--seed .*: must be an integer in \[0, 2\*\*63\)"):
        resolve_params("paper_two_link", samples=2, controllers=["pd"], seed=bad)
    with pytest.raises(InputError, match=r"--workers .*: must be a positive integer"):
        check_workers(bad)
    with pytest.raises(InputError, match=r"samples=.*: must be an integer >= 1"):
        gain_scales(two_link_robot, samples=bad)
