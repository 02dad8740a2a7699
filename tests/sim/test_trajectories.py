"""References: the paper's sinusoids, the quintic move, callables, limit checks."""

import math

import numpy as np
import pytest

from fsmc_pin import InputError
from fsmc_pin.sim.trajectories import (
    FunctionReference,
    MultiSine,
    Quintic,
    as_reference,
    check_limits,
    paper_scara_reference,
    paper_two_link_reference,
)

T = np.linspace(0.0, 7.0, 57)


def test_two_link_reference_is_eq_39_40():
    qd, vd, ad = paper_two_link_reference().sample(T)
    # Written from the paper: qd1 = 0.3 + 0.1 sin t, qd2 = 0.4 + 0.1 cos t.
    np.testing.assert_allclose(qd[:, 0], 0.3 + 0.1 * np.sin(T), atol=1e-15)
    np.testing.assert_allclose(qd[:, 1], 0.4 + 0.1 * np.cos(T), atol=1e-15)
    np.testing.assert_allclose(vd[:, 0], 0.1 * np.cos(T), atol=1e-15)
    np.testing.assert_allclose(vd[:, 1], -0.1 * np.sin(T), atol=1e-15)
    np.testing.assert_allclose(ad[:, 0], -0.1 * np.sin(T), atol=1e-15)
    np.testing.assert_allclose(ad[:, 1], -0.1 * np.cos(T), atol=1e-15)


def test_scara_reference_is_eq_48_50():
    t = T
    qd, _, _ = paper_scara_reference().sample(t)
    q1 = 0.3 + 0.1 * np.sin(t) + 0.3 * np.sin(1.7 * t) + 0.2 * np.sin(2.9 * t)
    q2 = 0.4 + 0.1 * np.cos(t) + 0.3 * np.sin(2.9 * t) + 0.2 * np.sin(3.7 * t)
    q3 = 0.1 + 0.1 * np.sin(t) + 0.2 * np.sin(1.8 * t) + 0.3 * np.sin(3.7 * t)
    np.testing.assert_allclose(qd, np.column_stack([q1, q2, q3]), atol=1e-14)


@pytest.mark.parametrize(
    "ref",
    [paper_scara_reference(), Quintic([0.1, -0.2], [1.0, 0.5], move_time=2.0, t_start=1.0)],
    ids=["scara", "quintic"],
)
def test_derivatives_match_finite_differences(ref):
    t = np.linspace(0.3, 3.7, 23)
    eps = 1e-6
    qp, vp, _ = ref.sample(t + eps)
    qm, vm, _ = ref.sample(t - eps)
    _, vd, ad = ref.sample(t)
    np.testing.assert_allclose(vd, (qp - qm) / (2 * eps), atol=1e-8)
    np.testing.assert_allclose(ad, (vp - vm) / (2 * eps), atol=1e-7)


def test_quintic_endpoints_and_midpoint():
    ref = Quintic([0.0, 1.0], [2.0, -1.0], move_time=4.0, t_start=1.0)
    qd, vd, ad = ref.sample(np.array([0.0, 1.0, 3.0, 5.0, 9.0]))
    np.testing.assert_allclose(qd[0], [0.0, 1.0])
    np.testing.assert_allclose(qd[1], [0.0, 1.0])
    np.testing.assert_allclose(qd[2], [1.0, 0.0])  # p(1/2) = 1/2
    np.testing.assert_allclose(qd[3], [2.0, -1.0])
    np.testing.assert_allclose(qd[4], [2.0, -1.0])
    np.testing.assert_allclose(vd[[0, 1, 3, 4]], 0.0, atol=1e-15)
    np.testing.assert_allclose(ad[[0, 1, 3, 4]], 0.0, atol=1e-15)
    # Peak speed of the quintic: 15/8 * distance / T at the middle.
    np.testing.assert_allclose(vd[2], [15 / 8 * 2.0 / 4.0, -15 / 8 * 2.0 / 4.0])


def test_function_reference_and_errors():
    ref = as_reference(lambda t: ([math.sin(t)], [math.cos(t)], [-math.sin(t)]))
    assert isinstance(ref, FunctionReference) and ref.n == 1
    qd, vd, _ = ref.sample([0.5, 1.0])
    np.testing.assert_allclose(qd[:, 0], np.sin([0.5, 1.0]))
    with pytest.raises(InputError, match="qd, qd', qd''"):
        as_reference(lambda t: ([0.0], [0.0])).sample([0.0])
    with pytest.raises(InputError, match="robot has 2"):
        as_reference(MultiSine([0.0]), n=2)
    with pytest.raises(InputError, match="move_time"):
        Quintic([0.0], [1.0], move_time=0.0)


def test_check_limits_names_joint_and_time(two_link_robot):
    robot = two_link_robot  # +-pi position, 10 rad/s velocity limits
    check_limits(paper_two_link_reference(), robot, 20.0)
    ref = MultiSine([0.0, 0.0], [(1, 4.0, 1.0, 0.0)])  # 4 sin t passes pi at asin(pi/4)
    with pytest.raises(InputError, match=r"joint2.*upper position limit.*t=0\.90"):
        check_limits(ref, robot, 5.0)
    fast = MultiSine([0.0, 0.0], [(0, 0.5, 30.0, 0.0)])  # 15 rad/s at t = 0
    with pytest.raises(InputError, match=r"joint1.*velocity limit.*t=0 s"):
        check_limits(fast, robot, 1.0)
