"""Scenario files: the bundled paper experiments and the strict schema."""

from importlib.resources import files

import numpy as np
import pytest

from fsmc_pin import ScenarioError
from fsmc_pin.sim.trajectories import paper_scara_reference, paper_two_link_reference
from fsmc_pin.studies.scenarios import bundled_scenarios, load_scenario


def bundled_text(name="paper_two_link"):
    return (files("fsmc_pin.studies.scenarios") / f"{name}.toml").read_text()


def test_bundled_scenarios_hold_the_paper_setup():
    assert {"paper_two_link", "paper_scara"} <= set(bundled_scenarios())
    two = load_scenario("paper_two_link")
    assert two.robot["spec"] == "two_link_payload"
    assert two.perturbation == {"mass": 0.15, "inertia": 0.15, "friction": 0.15, "seed": None}
    assert two.disturbance == {
        "kind": "sine",
        "amplitude": 5.0,
        "omega": 3.0,
        "phase": 0.0,
        "joints": None,
    }
    assert two.duration == 20.0 and two.initial == {"q0": [0.0, 0.0], "v0": [0.0, 0.0]}
    paper = {"kp": 55.0, "kd": 22.0, "k": 50.0}
    assert two.controllers["smc"]["params"] == paper
    fsmc = two.controllers["fsmc"]["params"]
    assert {k: fsmc[k] for k in paper} == paper
    # The normalizations are the controller's gain rule (set nowhere, docs/paper.md U1), so
    # the scenario's FSMC is the one make_controller builds from the paper's gains.
    assert "ds_cutoff_hz" in fsmc and not {"s_scale", "ds_scale"} & set(fsmc)
    built = two.make_controller("fsmc")
    np.testing.assert_allclose(built.s_scale, 0.2 * 50.0 / 22.0, rtol=1e-15)
    np.testing.assert_allclose(built.ds_scale, 1000 * 50.0 * 55.0 / 22.0**2, rtol=1e-15)
    assert set(two.controllers) >= {"smc_bl", "fuzzy_smc", "pd", "pd_gravity", "ctc"}
    assert two.make_reference().describe() == paper_two_link_reference().describe()
    scara = load_scenario("paper_scara")
    assert scara.robot["spec"] == "scara3" and scara.perturbation["mass"] == 0.14
    fsmc = scara.controllers["fsmc"]["params"]
    assert {k: fsmc[k] for k in ("kp", "kd", "k")} == {"kp": 500.0, "kd": 30.0, "k": 500.0}
    assert scara.controllers["smc"]["params"] == {"kp": 500.0, "kd": 30.0, "k": 500.0}
    assert scara.make_reference().describe() == paper_scara_reference().describe()
    assert scara.robot["coulomb"] == 12.0


def test_assumptions_are_commented():
    text = bundled_text()
    for key in ("duration", "q0", "v0", "dt", "joints", "seed", "inertia"):
        line = next(ln for ln in text.splitlines() if ln.startswith(key))
        assert "ASSUMED" in line, key


def write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("duration = 20.0", "duration = 20.0\nspeed = 1", "unknown key 'speed'"),
        ("omega = 3.0 ", "omegaa = 3.0 ", "unknown key 'disturbance.omegaa'"),
        ("duration = 20.0", "", "missing key 'duration'"),
        ("substeps = 1 ", "", "missing key 'simulation.substeps'"),
        ("duration = 20.0", 'duration = "long"', "key 'duration' must be a finite number"),
        ("saturate = true", "saturate = 1", "key 'simulation.saturate' must be true or false"),
        ('seed = "none"', "seed = 1.5", "key 'perturbation.seed' must be"),
        ('kind = "paper_two_link"', 'kind = "spiral"', "key 'reference.kind' must be one of"),
        ("[controllers.fsmc]", "[controllers.lqr]", "unknown controller 'lqr'"),
        (
            "kp = 55.0\nkd = 22.0\n\n[controllers.pd_gravity]",
            "kq = 55.0\nkd = 22.0\n\n[controllers.pd_gravity]",
            "unknown key 'controllers.pd.kq'",
        ),
        ("k = 50.0", "k = 50.0\ndt = 0.01", "controllers.fsmc.dt' is not allowed"),
        ("k = 50.0", 'k = [50.0, "x"]', "key 'controllers.fsmc.k' must be"),
        ("[initial]", "[initial\n", "not valid TOML"),
    ],
)
def test_schema_errors_name_the_key_and_file(tmp_path, old, new, message):
    text = bundled_text()
    assert old in text
    path = write(tmp_path, text.replace(old, new, 1))
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_unknown_scenario_lists_bundled():
    with pytest.raises(ScenarioError, match="paper_two_link"):
        load_scenario("no_such_scenario")


def test_path_scenario_with_relative_urdf_and_quintic(tmp_path, two_link_robot):
    urdf = two_link_robot.urdf_path
    (tmp_path / "arm.urdf").write_text(urdf.read_text())
    text = bundled_text().replace('spec = "two_link_payload"', 'spec = "arm.urdf"')
    text = text.replace(
        'kind = "paper_two_link"',
        'kind = "quintic"\nq_start = [0.0, 0.0]\nq_end = [0.5, 0.2]\nmove_time = 1.0\n'
        "t_start = 0.0",
    )
    sc = load_scenario(write(tmp_path, text))
    res = sc.run("pd", duration=0.1)
    assert res.metadata["robot"]["urdf"].endswith("arm.urdf")
    assert res.metadata["simulate"]["reference"]["kind"] == "quintic"
    with pytest.raises(ScenarioError, match="no controller 'lqr'"):
        sc.make_controller("lqr")


def test_locked_joints_may_be_a_table_of_positions(tmp_path):
    from importlib.resources import files

    from fsmc_pin.errors import ScenarioError
    from fsmc_pin.studies.scenarios import load_scenario

    text = files("fsmc_pin.studies.scenarios").joinpath("panda.toml").read_text()
    assert "locked_joints = [" in text
    start = text.index("locked_joints = [")
    end = text.index("]", start) + 1
    table = "locked_joints = { panda_finger_joint1 = 0.02 }"
    (tmp_path / "p.toml").write_text(text[:start] + table + text[end:])
    robot = load_scenario(tmp_path / "p.toml").nominal_robot()
    # the mimic follower panda_finger_joint2 takes its leader's 0.02 m
    assert robot.locked_joints == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
    bad = text[:start] + 'locked_joints = { panda_finger_joint1 = "x" }' + text[end:]
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(ScenarioError, match="robot.locked_joints.*table of joint = finite number"):
        load_scenario(tmp_path / "bad.toml")
