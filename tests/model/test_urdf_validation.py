"""URDF and lock validation: the checks behind the catalogue's model cases.

The catalogue (tests/support/bad_inputs/cases_models.py) proves the one-line
CLI refusals; these tests pin the library side: urdfdom's output folded in
and never printed, locks honoured at their value, friction and perturbation
vectors checked. Scenario values are checked in
tests/studies/test_scenario_validation.py, JSON and warnings in
tests/cli/test_json_and_warnings.py, the bounds in tests/core/test_limits.py.
"""

import math
import os

import numpy as np
import pytest

from fsmc_pin import InputError, RobotModelError, load_robot
from fsmc_pin.cli._common import parse_locks
from fsmc_pin.model.urdf import (
    build_model,
    check_locks,
    lock_configuration,
    locked_joint_map,
    native_output_captured,
)
from fsmc_pin.model.urdf_checks import validate_urdf
from tests.support.urdfs import ARM, J2, L2, edited_arm


def _file(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- urdfdom's own output ----------------------------------------------------


def test_urdfdom_noise_is_folded_into_the_one_error_line(tmp_path, capfd):
    # Bypass the Python checks: Pinocchio itself refuses a revolute joint without <limit>.
    path = _file(
        tmp_path, edited_arm(J2, '<limit lower="-3" upper="3" effort="100" velocity="10"/>', "")
    )
    with pytest.raises(RobotModelError) as info:
        build_model(path)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    msg = str(info.value)
    assert "\n" not in msg
    assert "urdfdom: Error: Joint [joint2] is of type REVOLUTE" in msg


def test_native_output_is_captured_and_python_output_is_not(capfd):
    print("before", flush=True)
    with native_output_captured() as lines:
        os.write(2, b"Error: noise from C\n")
        os.write(1, b"Info: more noise\n")
    print("after", flush=True)
    out, err = capfd.readouterr()
    assert lines == ["Error: noise from C", "Info: more noise"]
    assert out == "before\nafter\n" and err == ""


@pytest.mark.parametrize(
    "old, new",
    [
        ('<limit lower="-3" upper="3" effort="100" velocity="10"/>', ""),
        ('xyz="0 1 0"', 'xyz="0 nan 0"'),
        ('<parent link="link1"/>', '<parent link="nowhere"/>'),
        ('name="joint2"', 'name="joint1"'),
    ],
)
def test_faults_urdfdom_reports_give_one_line_and_nothing_on_the_streams(tmp_path, capfd, old, new):
    path = _file(tmp_path, edited_arm(J2, old, new))
    with pytest.raises(RobotModelError, match="joint"):
        load_robot(path)
    assert capfd.readouterr() == ("", "")


# -- the URDF checks -------------------------------------------------------------


def test_a_nan_in_the_inertial_origin_no_longer_drops_the_mass(tmp_path):
    path = _file(tmp_path, edited_arm(L2, 'xyz="0.5 0 0"', 'xyz="nan 0 0"'))
    with pytest.raises(RobotModelError, match="link 'link2' <inertial>: <origin"):
        load_robot(path)
    assert load_robot(_file(tmp_path, ARM, "good.urdf")).total_mass == pytest.approx(2.0)


def test_validate_urdf_reads_limits_friction_and_mimic(tmp_path):
    text = edited_arm(J2, "</joint>", '<mimic joint="joint1"/></joint>')
    info = validate_urdf(_file(tmp_path, text))
    j1, j2 = info.joints["joint1"], info.joints["joint2"]
    assert (j1.lower, j1.upper, j1.damping, j1.friction) == (-3.0, 3.0, 0.1, 0.1)
    assert j2.mimic == "joint1" and j1.mimic is None


def test_a_massless_placeholder_link_is_accepted(tmp_path):
    text = edited_arm(L2, "</robot>", "").rstrip() + (
        '\n  <joint name="tcp" type="fixed"><parent link="link2"/><child link="tcp"/></joint>'
        '\n  <link name="tcp"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" '
        'iyy="0" iyz="0" izz="0"/></inertial></link>\n</robot>\n'
    )
    assert load_robot(_file(tmp_path, text)).nv == 2


def test_an_inertia_on_the_triangle_boundary_is_accepted(tmp_path):
    # A thin rod: I1 = 0, I2 = I3 (the equality case of I1 + I2 >= I3).
    text = ARM.replace('ixx="0.01"', 'ixx="0"')
    assert load_robot(_file(tmp_path, text)).nv == 2


def test_panda_mimic_fingers_must_be_locked_together():
    with pytest.raises(RobotModelError, match="'panda_finger_joint2' mimics"):
        load_robot("panda")
    with pytest.raises(RobotModelError, match="lock 'panda_finger_joint1'.* follows it"):
        load_robot("panda", locked_joints=["panda_finger_joint2"])
    robot = load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    assert robot.nv == 7
    # The leader alone, at a position: the follower takes it (multiplier 1, offset 0).
    robot = load_robot("panda", locked_joints=["panda_finger_joint1=0.03"])
    assert robot.nv == 7
    assert robot.locked_joints == {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03}


def test_a_mimic_follower_is_locked_at_multiplier_times_its_leader_plus_offset(tmp_path):
    # (The two-joint test arm has nothing left to move once both are locked: the locks
    # are checked on the validated file, as load_robot checks them before building.)
    mimic = '<mimic joint="joint1" multiplier="-2" offset="0.1"/></joint>'
    info = validate_urdf(_file(tmp_path, edited_arm(J2, "</joint>", mimic)))
    with pytest.raises(RobotModelError, match=r"lock 'joint1'"):
        check_locks(info, {})  # both free: the coupling cannot be simulated
    # joint1 locked at 0.05 puts joint2 at -2 * 0.05 + 0.1 = 0.
    locked = check_locks(info, locked_joint_map({"joint1": 0.05}))
    assert locked == {"joint1": 0.05, "joint2": pytest.approx(0.0, abs=1e-15)}
    assert check_locks(info, locked_joint_map(["joint1=-0.2"]))["joint2"] == pytest.approx(0.5)
    # A follower locked elsewhere contradicts the <mimic> relation: refused, naming both.
    with pytest.raises(RobotModelError, match=r"'joint2' mimics 'joint1'.*locked at 0.3.*at 0.5"):
        check_locks(info, {"joint1": -0.2, "joint2": 0.3})
    with pytest.raises(RobotModelError, match=r"'joint1=x': position 'x' is not a number"):
        locked_joint_map(["joint1=x"])


# -- locks -------------------------------------------------------------------------


def test_a_lock_holds_the_joint_at_its_value():
    robot = load_robot("two_link_payload", locked_joints={"joint1": 0.5})
    assert robot.joint_names == ["joint2"]
    moved = load_robot("two_link_payload", locked_joints={"joint1": 0.0})
    assert not np.allclose(robot.gravity([0.0]), moved.gravity([0.0]))


def test_a_continuous_joint_is_locked_at_its_angle(kinova_robot):
    robot = kinova_robot
    k = robot.joint_types.index("continuous")
    cont = robot.joint_names[k]
    full = robot.model
    jm = full.joints[full.getJointId(cont)]
    q = lock_configuration(full, {cont: 1.0})
    np.testing.assert_allclose(q[jm.idx_q : jm.idx_q + 2], [math.cos(1.0), math.sin(1.0)])
    assert load_robot("kinova", locked_joints={cont: 1.0}).nv == robot.nv - 1


@pytest.mark.parametrize(
    "locks, pattern",
    [
        ({"joint1": math.nan}, "position nan is not finite"),
        ({"joint1": math.inf}, "position inf is not finite"),
        ({"joint1": "0.5"}, "position '0.5' is not a number"),
        ({"joint1": 3.5}, r"at 3.5 is outside its limits"),
        (["joint1", "joint1"], "is locked twice"),
        (["payload_joint"], "is a fixed joint"),
        (["elbow"], "'elbow' does not exist"),
    ],
)
def test_bad_locks_are_refused_naming_the_joint(locks, pattern):
    with pytest.raises(RobotModelError, match=pattern) as info:
        load_robot("two_link_payload", locked_joints=locks)
    assert "two_link_payload.urdf" in str(info.value)


def test_parse_locks_refuses_nan_and_duplicates():
    assert parse_locks(["joint1=0.5", "joint2"]) == {"joint1": 0.5, "joint2": None}
    with pytest.raises(InputError, match="not a finite number"):
        parse_locks(["joint1=nan"])
    with pytest.raises(InputError, match="locked twice"):
        parse_locks(["joint1", "joint1=1"])


# -- friction and perturbation vectors ----------------------------------------------


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        ({"viscous": [0.1, 0.2, 0.3]}, "expected 1 or 2 values"),
        ({"viscous": -1.0}, "must be finite and >= 0"),
        ({"coulomb": [np.nan, 0.0]}, "must be finite and >= 0"),
        ({"coulomb": True}, "not a number"),
    ],
)
def test_with_friction_checks_its_coefficients(kwargs, pattern, two_link_robot):
    with pytest.raises(InputError, match=pattern):
        two_link_robot.with_friction(**kwargs)


def test_perturbed_checks_lengths_types_and_seeded_range(two_link_robot):
    robot = two_link_robot
    with pytest.raises(InputError, match="expected 1 or 2 values"):
        robot.perturbed(mass=[0.1, 0.1, 0.1])
    with pytest.raises(InputError, match="not a number"):
        robot.perturbed(friction=True)
    with pytest.raises(InputError, match=r"with a seed, fractions must lie in \(-1, 1\)"):
        robot.perturbed(mass=1.0, seed=1)
    assert robot.perturbed(mass=1.0).total_mass == pytest.approx(2 * robot.total_mass)
