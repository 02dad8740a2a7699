"""Metrics against closed-form values."""

import math

import numpy as np
import pytest

from fsmc_pin import InputError
from fsmc_pin.sim import metrics as M
from tests.support import urdfs

T_END = 2 * math.pi
T = np.linspace(0.0, T_END, 200001)


def test_error_integrals_of_a_sine():
    e = np.column_stack([np.sin(T), 0.5 * np.ones_like(T)])
    np.testing.assert_allclose(M.iae(T, e), [4.0, 0.5 * T_END], rtol=1e-8)
    np.testing.assert_allclose(M.ise(T, e), [math.pi, 0.25 * T_END], rtol=1e-8)
    # int_0^2pi t |sin t| dt = pi + 3 pi = 4 pi ; int t * 0.5 dt = T^2 / 4
    np.testing.assert_allclose(M.itae(T, e), [4 * math.pi, T_END**2 / 4], rtol=1e-8)
    np.testing.assert_allclose(M.rms(T, e), [1 / math.sqrt(2), 0.5], rtol=1e-8)
    np.testing.assert_allclose(M.max_abs(e), [1.0, 0.5], rtol=1e-9)


def test_iae_is_the_trapezoid_rule_on_the_grid():
    t = np.array([0.0, 1.0, 3.0])
    e = np.array([1.0, -1.0, 3.0])
    assert M.iae(t, e) == pytest.approx(0.5 * (1 + 1) * 1 + 0.5 * (1 + 3) * 2)


def test_effort_and_total_variation():
    a, f = 3.0, 2.0  # 3 sin(2 pi 2 t) over 5 s: 10 periods
    t = np.linspace(0.0, 5.0, 100001)
    tau = a * np.sin(2 * math.pi * f * t)
    assert M.effort(t, tau) == pytest.approx(a * a * 5.0 / 2, rel=1e-8)
    # Total variation of a sine is 4 a per period: 4 a f per second.
    assert M.total_variation_rate(t, tau) == pytest.approx(4 * a * f, rel=1e-6)
    assert M.chattering_index(t, tau) == pytest.approx(4 * a * f, rel=1e-6)
    # A sign-switching torque +-K at every sample: 2K per sample.
    ts = np.arange(1001) * 1e-3
    sw = 7.0 * (-1.0) ** np.arange(1001)
    assert M.total_variation_rate(ts, sw) == pytest.approx(2 * 7.0 / 1e-3)


def test_high_frequency_share():
    t = np.arange(10000) * 1e-3  # 10 s at 1 kHz: 2 Hz and 50 Hz are exact bins
    slow = np.cos(2 * math.pi * 2 * t)
    fast = 0.5 * np.cos(2 * math.pi * 50 * t)
    trend = 4.0 + 0.3 * t
    tau = np.column_stack([trend + slow + fast, trend + slow, trend])
    share = M.high_frequency_share(t, tau, cutoff_hz=10.0)
    # Power 1/2 at 2 Hz, 1/8 at 50 Hz: 0.125 / 0.625 = 0.2 above 10 Hz.
    np.testing.assert_allclose(share, [0.2, 0.0, 0.0], atol=1e-6)
    assert M.high_frequency_share(t, tau, cutoff_hz=60.0)[0] == pytest.approx(0.0, abs=1e-6)


def test_bad_inputs():
    with pytest.raises(InputError, match="samples"):
        M.iae(np.arange(3.0), np.zeros(4))
    with pytest.raises(InputError, match="increasing"):
        M.iae(np.array([0.0, 1.0, 1.0]), np.zeros(3))
    with pytest.raises(InputError, match="not finite"):
        M.iae(np.arange(3.0), np.array([0.0, np.nan, 1.0]))


def test_limit_excursion_is_how_far_beyond_each_limit():
    q = np.array([[0.0, 0.5, 9.0], [1.3, -0.7, -9.0], [0.2, 0.1, 0.0]])
    lower = np.array([-1.0, -0.5, -np.inf])  # the third joint has no limit
    upper = np.array([1.0, 0.5, np.inf])
    np.testing.assert_allclose(M.limit_excursion(q, lower, upper), [0.3, 0.2, 0.0])


def test_a_run_beyond_a_joint_limit_reports_it_in_every_summary(two_link_robot):
    from fsmc_pin import simulate
    from fsmc_pin.control import make_controller
    from fsmc_pin.sim.trajectories import MultiSine

    plant = two_link_robot
    lo, hi = plant.position_limits
    # A reference past joint 1's upper limit (not checked): the PD follows it there.
    ref = MultiSine([hi[0] + 0.2, 0.0], [(0, 0.05, 3.0, 0.0)])
    runs = {}
    for every in (1, 10):
        ctrl = make_controller("pd", plant.perturbed(), kp=2000.0, kd=200.0)
        runs[every] = simulate(
            plant, ctrl, ref, 1.0, q0=[hi[0] - 0.1, 0.0], check_reference=False,
            record_every=every,
        )  # fmt: skip
    full = runs[1]
    by_hand = [max(0.0, full.q[:, 0].max() - hi[0]), max(0.0, lo[1] - full.q[:, 1].min())]
    assert by_hand[0] > 0.1
    np.testing.assert_allclose(full.metrics()["limit_excursion"], by_hand, rtol=1e-12)
    # Recorded every 10th sample, the run's metrics still see every sample.
    np.testing.assert_allclose(runs[10].metrics()["limit_excursion"], by_hand, rtol=1e-12)
    assert full.metadata["position_limits"]["upper"][0] == pytest.approx(hi[0])


def test_a_joint_whose_urdf_gives_no_range_is_never_beyond_it(tmp_path):
    # <limit lower="0" upper="0"> (or none) on a revolute joint: Pinocchio reads [0, 0],
    # which the simulation treats as no limit; the metric must agree.
    from fsmc_pin import load_robot, simulate
    from fsmc_pin.control import make_controller
    from fsmc_pin.sim.trajectories import MultiSine

    text = urdfs.robot(
        "p",
        urdfs.link("base"),
        urdfs.link("arm", urdfs.inertial(1, "0 0 -0.5")),
        urdfs.joint("j", "base", "arm", axis="0 1 0", lower=0, upper=0, effort=100, velocity=10),
    )
    path = urdfs.write(tmp_path, "pendulum.urdf", text)
    plant = load_robot(path)
    ctrl = make_controller("pd", plant, kp=400.0, kd=40.0)
    result = simulate(plant, ctrl, MultiSine([0.3], [(0, 0.2, 2.0, 0.0)]), 0.5, q0=[0.3])
    assert np.max(np.abs(result.q)) > 0.25  # far from the "limits" [0, 0]
    assert list(result.metrics()["limit_excursion"]) == [0.0]
    assert result.metadata["position_limits"] == {"lower": [None], "upper": [None]}
