"""Sensible starts: a start outside the joint limits is named, not reported as divergence."""

import numpy as np
import pytest

import fsmc_pin
from fsmc_pin.cli import main
from fsmc_pin.errors import InputError


def _zero_ref(n):
    return lambda t: (np.zeros(n), np.zeros(n), np.zeros(n))


def test_neutral_pose_outside_the_limits_is_named(kinova_robot):
    robot = kinova_robot  # joints 2, 3, 5 have limits that exclude 0
    ctrl = fsmc_pin.make_controller("pd", robot, kp=1.0, kd=1.0)
    with pytest.raises(
        InputError,
        match="initial state outside the joint limits: joint "
        "'j2s6s200_joint_2' starts at 0 rad \\(the neutral pose",
    ):
        fsmc_pin.simulate(robot, ctrl, _zero_ref(6), 0.01, check_reference=False)
    inside = robot.describe()["pose_inside_limits"]
    lo, hi = robot.position_limits
    assert all(
        not (np.isfinite(a) and np.isfinite(b)) or a <= q <= b for q, a, b in zip(inside, lo, hi)
    )
    res = fsmc_pin.simulate(
        robot, ctrl, lambda t: (np.array(inside), np.zeros(6), np.zeros(6)), 0.002, q0=inside
    )
    assert res.t.size == 3


def test_q0_outside_the_limits_is_named(two_link_robot):
    robot = two_link_robot  # limits [-pi, pi]
    ctrl = fsmc_pin.make_controller("pd", robot, kp=1.0, kd=1.0)
    with pytest.raises(InputError, match="joint 'joint2' starts at 4 rad \\(q0\\)"):
        fsmc_pin.simulate(robot, ctrl, _zero_ref(2), 0.01, q0=[0.0, 4.0], check_reference=False)


def test_info_says_when_the_neutral_pose_is_outside(capsys):
    assert main(["info", "kinova"]) == 0
    out = capsys.readouterr().out
    assert "neutral pose (every joint coordinate 0) is outside the joint limits" in out
    assert "M(q) at a pose inside the limits" in out
    assert main(["info", "ur5"]) == 0
    assert "M(q) at the neutral pose" in capsys.readouterr().out
