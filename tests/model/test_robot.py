"""load_robot and Robot: every fixed-base arm, perturbation, friction, bad input."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import fsmc_pin
from fsmc_pin import InputError, RobotModelError, load_robot
from fsmc_pin.model.robot import example_robot_data_names
from tests.support import urdfs

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
# baxter's grippers are <mimic> pairs: fsmc_pin simulates them only locked.
BAXTER_FINGERS = tuple(f"{s}_gripper_{f}_finger_joint" for s in "lr" for f in "lr")
# Shipped with inertias that violate the triangle inequality: refused (see below).
IMPOSSIBLE_INERTIA = ("allegro_left_hand", "allegro_right_hand")


def _locks(name):
    if name.startswith("panda"):
        return PANDA_FINGERS
    return BAXTER_FINGERS if name == "baxter" else ()


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [n for n in example_robot_data_names() if n not in IMPOSSIBLE_INERTIA]
    + ["two_link_payload", "scara3"],
)
def test_every_fixed_base_arm_loads_and_id_inverts_fd(name):
    robot = load_robot(name, locked_joints=_locks(name))
    assert robot.nv >= 1 and robot.nq >= robot.nv
    assert len(robot.joint_names) == robot.nv
    rng = np.random.default_rng(42)
    # Give every arm some friction so that H(q') is part of the round trip.
    robot = robot.with_friction(viscous=0.3, coulomb=0.7)
    for _ in range(20):
        q = robot.random_configuration(rng)
        v = rng.uniform(-1, 1, robot.nv)
        tau = rng.uniform(-10, 10, robot.nv)
        a = robot.forward_dynamics(q, v, tau)
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a), tau, rtol=0, atol=1e-9)
        # The disturbance enters with the sign of eq. (1): it opposes tau.
        td = rng.uniform(-1, 1, robot.nv)
        a_d = robot.forward_dynamics(q, v, tau, tau_d=td)
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a_d), tau - td, atol=1e-9)


def test_representative_arms_have_the_expected_structure(ur5_robot, kinova_robot):
    ur5 = ur5_robot
    assert (ur5.nq, ur5.nv) == (6, 6)
    panda = load_robot("panda", locked_joints=PANDA_FINGERS)
    assert (panda.nq, panda.nv) == (7, 7)
    assert not any("finger" in n for n in panda.joint_names)
    kinova = kinova_robot
    assert kinova.nq != kinova.nv
    assert "continuous" in kinova.joint_types
    # A continuous joint has no position limit; joint coordinates round-trip.
    lo, hi = kinova.position_limits
    k = kinova.joint_types.index("continuous")
    assert lo[k] == -np.inf and hi[k] == np.inf
    theta = np.linspace(-1.0, 1.0, kinova.nv)
    np.testing.assert_allclose(kinova.joint_coordinates(kinova.configuration(theta)), theta)
    # Methods accept joint coordinates where nq != nv.
    np.testing.assert_allclose(
        kinova.mass_matrix(theta), kinova.mass_matrix(kinova.configuration(theta))
    )


def test_mass_matrix_is_symmetric_and_matches_crba_applied_to_unit_accelerations(ur5_robot):
    robot = ur5_robot
    rng = np.random.default_rng(0)
    q = robot.random_configuration(rng)
    M = robot.mass_matrix(q)
    np.testing.assert_allclose(M, M.T, atol=0)
    v0 = np.zeros(robot.nv)
    G = robot.gravity(q)
    for i in range(robot.nv):
        e = np.zeros(robot.nv)
        e[i] = 1.0
        # RNEA with v = 0 and a = e_i is G + M e_i: an independent column of M.
        col = robot.inverse_dynamics(q, v0, e) - G
        np.testing.assert_allclose(M[:, i], col, atol=1e-10)


def test_ur5_mesh_uris_resolve(ur5_robot):
    robot = ur5_robot
    visual, _ = robot.geometry_models()
    assert visual.ngeoms > 0
    for g in visual.geometryObjects:
        if g.meshPath:
            assert os.path.isfile(g.meshPath), g.meshPath


def test_perturbed_returns_new_robot_and_leaves_original_untouched(two_link_robot):
    robot = two_link_robot
    masses = robot.body_masses.copy()
    inertia0 = robot.model.inertias[1].inertia.copy()
    p = robot.perturbed(mass=0.15, friction=0.15)
    assert p is not robot and p.model is not robot.model
    np.testing.assert_allclose(robot.body_masses, masses)
    np.testing.assert_allclose(robot.model.inertias[1].inertia, inertia0)
    np.testing.assert_allclose(p.body_masses, 1.15 * masses)
    np.testing.assert_allclose(p.model.inertias[1].inertia, 1.15 * inertia0)
    np.testing.assert_allclose(p.viscous, 1.15 * robot.viscous)
    np.testing.assert_allclose(p.coulomb, 1.15 * robot.coulomb)
    # Scaling every body by f scales M and G by f (the kinematics is unchanged).
    q = np.array([0.3, -0.8])
    np.testing.assert_allclose(p.mass_matrix(q), 1.15 * robot.mass_matrix(q), rtol=1e-12)
    np.testing.assert_allclose(p.gravity(q), 1.15 * robot.gravity(q), rtol=1e-12)


def test_perturbed_per_link_and_seeded(scara_robot):
    robot = scara_robot
    p = robot.perturbed(mass={"link2": -0.1, "joint3": 0.2})
    np.testing.assert_allclose(p.body_masses, robot.body_masses * [1.0, 0.9, 1.2])
    a = robot.perturbed(mass=0.14, friction=0.14, seed=7)
    b = robot.perturbed(mass=0.14, friction=0.14, seed=7)
    c = robot.perturbed(mass=0.14, friction=0.14, seed=8)
    np.testing.assert_array_equal(a.body_masses, b.body_masses)
    assert not np.array_equal(a.body_masses, c.body_masses)
    f = np.array(a.perturbation["mass_factors"])
    assert np.all((f >= 0.86) & (f <= 1.14))
    with pytest.raises(InputError, match="link9"):
        robot.perturbed(mass={"link9": 0.1})


def test_coulomb_at_rest_is_zero_and_smooth_option(two_link_robot):
    robot = two_link_robot
    np.testing.assert_array_equal(robot.friction_torque(np.zeros(2)), np.zeros(2))
    smooth = load_robot("two_link_payload", coulomb_velocity_scale=0.01)
    v = np.array([0.005, -1.0])
    expected = 0.1 * v + 0.1 * np.tanh(v / 0.01)
    np.testing.assert_allclose(smooth.friction_torque(v), expected)


# --- bad input ----------------------------------------------------------------


def _bad(jtype, mass, ixx) -> str:
    """One joint ``j1`` of type ``jtype`` moving ``l1`` (``mass``, inertia ``ixx``, 0.1, 0.1)."""
    return urdfs.robot(
        "bad",
        urdfs.link("base"),
        urdfs.joint("j1", "base", "l1", jtype, lower=-1, upper=1, effort=10, velocity=1),
        urdfs.link("l1", urdfs.inertial(mass, diag=(ixx, 0.1, 0.1))),
    )


def _write(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, pattern",
    [
        (_bad(jtype="floating", mass=1, ixx=0.1), "joint 'j1' is floating"),
        (_bad(jtype="planar", mass=1, ixx=0.1), "joint 'j1' is planar"),
        (_bad(jtype="revolute", mass=-1, ixx=0.1), "link 'l1': <mass value=\"-1\">"),
        (_bad(jtype="revolute", mass=1, ixx=-5), "link 'l1': <inertia> is not positive"),
        (_bad(jtype="revolute", mass=1, ixx=0.3), "link 'l1': <inertia> is not physic"),
        (_bad(jtype="fixed", mass=1, ixx=0.1), "no movable joint"),
        (_bad(jtype="prismatic", mass=0, ixx=0), "link 'l1': <mass value=\"0\"> with"),
        ("<robot name='x'><link name='a'></robot>", "malformed XML"),
    ],
)
def test_bad_urdf_raises_one_line_naming_the_fault(tmp_path, text, pattern):
    path = _write(tmp_path, text)
    with pytest.raises(RobotModelError, match=pattern) as info:
        load_robot(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert "arm.urdf" in msg


@pytest.mark.parametrize("name", IMPOSSIBLE_INERTIA)
def test_arms_with_an_impossible_inertia_are_refused_naming_the_link(name):
    with pytest.raises(RobotModelError, match="link '.*': <inertia> is not physically possible"):
        load_robot(name)


def test_missing_file_unknown_name_and_locked_joint(tmp_path):
    with pytest.raises(RobotModelError, match="nope.urdf: no such file"):
        load_robot(tmp_path / "nope.urdf")
    with pytest.raises(RobotModelError, match="unknown robot 'ur55'.*ur5"):
        load_robot("ur55")
    with pytest.raises(RobotModelError, match="locked joint 'finger' does not exist"):
        load_robot("panda", locked_joints=["finger"])


def test_bad_state_vectors_are_named(two_link_robot):
    robot = two_link_robot
    with pytest.raises(InputError, match="q: expected 2 values"):
        robot.mass_matrix([0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="v: joint2 is nan"):
        robot.coriolis_matrix([0.0, 0.0], [0.0, np.nan])
    with pytest.raises(InputError, match="tau: expected 2 values"):
        robot.forward_dynamics([0, 0], [0, 0], [1.0])
    with pytest.raises(InputError, match="q: joint2 is inf"):
        robot.gravity([0.0, np.inf])


def test_example_robot_data_dir_honours_environment(tmp_path, monkeypatch):
    real = fsmc_pin.example_robot_data_dir()
    assert (real / "ur_description").is_dir()
    monkeypatch.setenv("EXAMPLE_ROBOT_DATA_MODEL_DIR", str(tmp_path / "missing"))
    with pytest.raises(RobotModelError, match="EXAMPLE_ROBOT_DATA_MODEL_DIR"):
        fsmc_pin.example_robot_data_dir()


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "fsmc_pin.cli", *args], capture_output=True, text=True, timeout=120
    )


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("name", ["two_link_payload", "scara3", "ur5"])
def test_cli_info_prints_a_table(name):
    res = _cli("info", name)
    assert res.returncode == 0, res.stderr
    robot = load_robot(name)
    for joint in robot.joint_names:
        assert joint in res.stdout
    assert "M(q) at the neutral pose" in res.stdout


@pytest.mark.subprocess
def test_cli_info_json_and_lock():
    res = _cli(
        "info", "panda", "--lock", "panda_finger_joint1", "--lock", "panda_finger_joint2", "--json"
    )
    assert res.returncode == 0, res.stderr
    desc = json.loads(res.stdout)
    assert desc["nv"] == 7
    assert len(desc["mass_matrix_neutral"]) == 7


@pytest.mark.slow
@pytest.mark.subprocess
def test_cli_bad_input_is_one_line_no_traceback(tmp_path):
    bad = _write(tmp_path, textwrap.dedent("<robot><link name='a'>"), "broken.urdf")
    for args in (("info", "ur55"), ("info", str(bad)), ("info", "panda", "--lock", "xyz")):
        res = _cli(*args)
        assert res.returncode == 2
        assert "Traceback" not in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
        assert "error:" in res.stderr


def test_a_locked_joint_named_like_a_link_reduces_and_keeps_the_names():
    # so100's joint 'gripper' moves its link 'gripper': Pinocchio alone refuses to
    # reduce such a model ("Several frames match the filter", its issue #2313).
    full = load_robot("so100")
    robot = load_robot("so100", locked_joints=["gripper"])
    assert robot.nv == full.nv - 1 and "gripper" not in robot.joint_names
    kinds = {str(f.type) for f in robot.model.frames if f.name == "gripper"}
    assert kinds == {"BODY", "FIXED_JOINT"}
    # the dynamics are the full model's with the gripper held at 0
    q = np.linspace(-0.3, 0.4, robot.nv)
    q_full = np.append(q, 0.0) if full.joint_names[-1] == "gripper" else None
    assert q_full is not None
    np.testing.assert_allclose(
        robot.mass_matrix(q), full.mass_matrix(q_full)[: robot.nv, : robot.nv], atol=1e-12
    )
