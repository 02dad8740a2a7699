"""URDF, lock and scenario validation: the checks behind the catalogue's model cases.

The catalogue (tests/bad_inputs/cases_models.py) proves the one-line CLI
refusals; these tests pin the library side: urdfdom's output folded in and
never printed, locks honoured at their value, friction and perturbation
vectors checked, JSON without Infinity, the sample-count guard.
"""

import json
import math
import os

import numpy as np
import pytest
from bad_inputs.cases_models import ARM, J2, L2, SCENARIO, _arm

from fsmc_pin import InputError, RobotModelError, load_robot
from fsmc_pin.analysis.properties import check_properties
from fsmc_pin.analysis.report import PropertyResult
from fsmc_pin.cli import main
from fsmc_pin.cli._common import json_ready, parse_locks
from fsmc_pin.errors import ScenarioError
from fsmc_pin.model.urdf import (
    build_model,
    check_locks,
    lock_configuration,
    locked_joint_map,
    native_output_captured,
)
from fsmc_pin.model.urdf_checks import validate_urdf
from fsmc_pin.studies.scenarios import load_scenario


def _file(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- urdfdom's own output ----------------------------------------------------


def test_urdfdom_noise_is_folded_into_the_one_error_line(tmp_path, capfd):
    # Bypass the Python checks: Pinocchio itself refuses a revolute joint without <limit>.
    path = _file(tmp_path, _arm(J2, '<limit lower="-3" upper="3" effort="100" velocity="10"/>', ""))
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
    path = _file(tmp_path, _arm(J2, old, new))
    with pytest.raises(RobotModelError, match="joint"):
        load_robot(path)
    assert capfd.readouterr() == ("", "")


# -- the URDF checks -------------------------------------------------------------


def test_a_nan_in_the_inertial_origin_no_longer_drops_the_mass(tmp_path):
    path = _file(tmp_path, _arm(L2, 'xyz="0.5 0 0"', 'xyz="nan 0 0"'))
    with pytest.raises(RobotModelError, match="link 'link2' <inertial>: <origin"):
        load_robot(path)
    assert load_robot(_file(tmp_path, ARM, "good.urdf")).total_mass == pytest.approx(2.0)


def test_validate_urdf_reads_limits_friction_and_mimic(tmp_path):
    text = _arm(J2, "</joint>", '<mimic joint="joint1"/></joint>')
    info = validate_urdf(_file(tmp_path, text))
    j1, j2 = info.joints["joint1"], info.joints["joint2"]
    assert (j1.lower, j1.upper, j1.damping, j1.friction) == (-3.0, 3.0, 0.1, 0.1)
    assert j2.mimic == "joint1" and j1.mimic is None


def test_a_massless_placeholder_link_is_accepted(tmp_path):
    text = _arm(L2, "</robot>", "").rstrip() + (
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
    info = validate_urdf(_file(tmp_path, _arm(J2, "</joint>", mimic)))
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


def test_a_continuous_joint_is_locked_at_its_angle():
    robot = load_robot("kinova")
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
def test_with_friction_checks_its_coefficients(kwargs, pattern):
    with pytest.raises(InputError, match=pattern):
        load_robot("two_link_payload").with_friction(**kwargs)


def test_perturbed_checks_lengths_types_and_seeded_range():
    robot = load_robot("two_link_payload")
    with pytest.raises(InputError, match="expected 1 or 2 values"):
        robot.perturbed(mass=[0.1, 0.1, 0.1])
    with pytest.raises(InputError, match="not a number"):
        robot.perturbed(friction=True)
    with pytest.raises(InputError, match=r"with a seed, fractions must lie in \(-1, 1\)"):
        robot.perturbed(mass=1.0, seed=1)
    assert robot.perturbed(mass=1.0).total_mass == pytest.approx(2 * robot.total_mass)


# -- scenarios -----------------------------------------------------------------------


def _scenario(tmp_path, old, new):
    assert old in SCENARIO
    return load_scenario(_file(tmp_path, SCENARIO.replace(old, new, 1), "s.toml"))


def test_the_catalogue_scenario_is_valid(tmp_path):
    sc = _scenario(tmp_path, "kp = 55.0", "kp = 55")
    assert sc.controllers["pd"]["params"]["kp"] == 55.0
    assert sc.plant().nv == 2


@pytest.mark.parametrize(
    "old, new, pattern",
    [
        ("kp = 55.0", "kp = true", r"'controllers\.pd\.kp' must be a number .*got true or false"),
        ("kp = 55.0", 'kp = "high"', r"'controllers\.pd\.kp' must be a number .*got a string"),
        ("viscous = 0.1", "viscous = -5", r"'robot\.viscous' must be >= 0, got -5"),
        ("dt = 0.001", "dt = 0", r"'simulation\.dt' must be > 0"),
        ("substeps = 1", "substeps = true", r"'simulation\.substeps' must be an integer"),
        ("duration = 0.01", "duration = -1", r"'duration' must be > 0"),
    ],
)
def test_scenario_values_are_checked_on_load(tmp_path, old, new, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        _scenario(tmp_path, old, new)


def test_a_string_parameter_declared_as_str_is_accepted(tmp_path):
    text = SCENARIO + '[controllers.fsmc]\nkp = 55.0\nkd = 22.0\nk = 50.0\nds_init = "zero"\n'
    sc = load_scenario(_file(tmp_path, text, "s.toml"))
    assert sc.controllers["fsmc"]["params"]["ds_init"] == "zero"


def test_scenario_vectors_of_the_wrong_length_are_named(tmp_path):
    sc = _scenario(tmp_path, "viscous = 0.1", "viscous = [0.1, 0.2, 0.3]")
    with pytest.raises(ScenarioError, match=r"'robot\.viscous' has 3 values.*2 joints"):
        sc.nominal_robot()
    sc = _scenario(tmp_path, "inertia = 0.15", "inertia = [0.1]")
    with pytest.raises(ScenarioError, match=r"'perturbation\.inertia' has 1 values"):
        sc.plant()


# -- JSON and the sample-count guard --------------------------------------------


def test_json_outputs_write_null_for_non_finite_values(tmp_path, capsys):
    assert json_ready({"a": [1.0, math.inf], "b": np.float64(-np.inf), "c": np.nan}) == {
        "a": [1.0, None],
        "b": None,
        "c": None,
    }
    result = PropertyResult("p", "t", None, value=math.inf, details={"x": np.array([np.nan])})
    assert json.loads(json.dumps(result.to_dict(), allow_nan=False))["value"] is None
    urdf = _file(tmp_path, ARM.replace('velocity="10"', 'velocity="0"'))
    assert main(["info", str(urdf), "--json"]) == 0
    text = capsys.readouterr().out
    assert "Infinity" not in text and "NaN" not in text
    json.loads(text)


def test_check_refuses_a_sample_count_that_would_not_finish():
    robot = load_robot("two_link_payload")
    with pytest.raises(InputError, match=r"samples=1000000000: .*use at most \d+ samples"):
        check_properties(robot, samples=10**9)
    assert check_properties(robot, samples=20, slotine_li_samples=4).passed


def test_check_cli_exit_codes_two_for_bad_input_one_only_for_a_failed_check(tmp_path, capfd):
    assert main(["check", "two_link_payload", "--lock", "joint1=nan"]) == 2
    assert main(["check", "two_link_payload", "--samples", "1000000000"]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(ln.startswith("fsmc-pin check: error: ") for ln in err)
    out = tmp_path / "c.json"
    assert main(["check", "two_link_payload", "--samples", "20", "--json", str(out)]) == 0
    text = out.read_text()
    assert "Infinity" not in text and "NaN" not in text


# -- warnings on the command line: one prefixed line each, never beside a refusal -------


def _noisy_run(fail: bool, tmp_path):
    """A command body that warns as the library can: numpy overflow (ten times, one
    place), a complex cast, and matplotlib's log axis of zeros; then fails if asked."""

    def run(args):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from fsmc_pin.plots import save_figure

        for _ in range(10):
            np.exp(np.array([1000.0]))  # RuntimeWarning: overflow encountered in exp
        np.array([1 + 1j]).astype(float)  # ComplexWarning
        fig, ax = plt.subplots()
        ax.plot([1.0, 2.0], [0.0, 0.0])
        ax.set_yscale("log")  # UserWarning on drawing: no positive values
        save_figure(fig, tmp_path / "fig.png")
        plt.close(fig)
        if fail:
            raise InputError("--out x: a refusal after the warnings")
        print("done")
        return 0

    return run


def test_cli_warnings_are_one_prefixed_line_each_after_success(tmp_path, capfd, monkeypatch):
    import fsmc_pin.cli.info as info

    monkeypatch.setattr(info, "run", _noisy_run(False, tmp_path))
    assert main(["info", "two_link_payload"]) == 0
    out, err = capfd.readouterr()
    assert out == "done\n"
    lines = err.splitlines()
    assert len(lines) == len(set(lines)) == 3, err
    assert all(ln.startswith("fsmc-pin info: warning: ") for ln in lines), err
    assert any("RuntimeWarning: overflow encountered in exp" in ln for ln in lines), err
    assert any("ComplexWarning: Casting complex values to real" in ln for ln in lines), err
    assert any("UserWarning: Data has no positive values" in ln for ln in lines), err


def test_cli_warnings_never_join_a_refusal(tmp_path, capfd, monkeypatch):
    import fsmc_pin.cli.info as info

    monkeypatch.setattr(info, "run", _noisy_run(True, tmp_path))
    assert main(["info", "two_link_payload"]) == 2
    _, err = capfd.readouterr()
    assert err.splitlines() == ["fsmc-pin info: error: --out x: a refusal after the warnings"]


def test_cli_quiet_drops_warnings(tmp_path, capfd, monkeypatch):
    import fsmc_pin.cli.info as info

    monkeypatch.setattr(info, "run", _noisy_run(False, tmp_path))
    assert main(["-q", "info", "two_link_payload"]) == 0
    out, err = capfd.readouterr()
    assert (out, err) == ("done\n", "")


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


def test_simulate_refuses_absurd_timing_before_any_work():
    from fsmc_pin.control.registry import make_controller
    from fsmc_pin.sim.simulate import simulate
    from fsmc_pin.sim.trajectories import paper_two_link_reference

    plant = load_robot("two_link_payload")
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
def test_library_counts_that_are_not_whole_numbers_are_input_errors(bad):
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
        gain_scales(load_robot("two_link_payload"), samples=bad)
