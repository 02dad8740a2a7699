"""``fsmc-pin init ROBOT``: a complete scenario for any arm that runs as is.

Each generated file is read back as a scenario, its robot compared with the
one loaded directly, its reference evaluated against the joint limits, and
every controller run on it (short runs, no divergence allowed).
"""

from __future__ import annotations

import json
import math
import re
import sys

import numpy as np
import pinocchio as pin
import pytest

from fsmc_pin import load_robot
from fsmc_pin.analysis.gains import has_gain_rule
from fsmc_pin.control.registry import available_controllers
from fsmc_pin.errors import FsmcError
from fsmc_pin.studies.scenarios import load_scenario, scenario_template
from fsmc_pin.studies.scenarios.template import scenario_plan
from tests.support import urdfs

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

RUN_S = 0.3  # simulated time of each run [s]: enough to diverge, short enough for CI


def _link(name, mass, com_z, ixx, izz) -> str:
    return urdfs.link(name, urdfs.inertial(mass, f"0 0 {com_z}", diag=(ixx, ixx, izz)))


def _joint(name, kind, parent, child, z, axis, lower, upper, effort, velocity, extra="") -> str:
    limits = dict(lower=lower, upper=upper, effort=effort, velocity=velocity)
    return urdfs.joint(name, parent, child, kind, xyz=f"0 0 {z}", axis=axis, extra=extra, **limits)


def mimic_urdf(path):
    """A two-joint arm with a two-finger gripper: finger_b = 0.5 finger_a + 0.01 (<mimic>)."""
    body = [
        urdfs.link("base"),
        _link("upper", 1.0, 0.2, 0.02, 0.002),
        _link("fore", 0.6, 0.15, 0.008, 0.001),
        _link("finger_a", 0.05, 0.02, 1e-5, 1e-5),
        _link("finger_b", 0.05, 0.02, 1e-5, 1e-5),
        _joint("shoulder", "revolute", "base", "upper", 0, "0 1 0", -1.5, 1.5, 20, 2),
        _joint("elbow", "revolute", "upper", "fore", 0.4, "0 1 0", -2.0, 2.0, 10, 2),
        _joint("finger_a_joint", "prismatic", "fore", "finger_a", 0.3, "0 1 0", 0, 0.03, 5, 0.1),
        _joint(
            "finger_b_joint",
            "prismatic",
            "fore",
            "finger_b",
            0.3,
            "0 -1 0",
            0,
            0.03,
            5,
            0.1,
            '<mimic joint="finger_a_joint" multiplier="0.5" offset="0.01"/>',
        ),
    ]
    path.write_text(urdfs.robot("mimic_arm", *body))
    return path


def stiff_urdf(path):
    """A light wrist (izz 1.4e-4 kg m^2) with 2 N m s/rad of damping: RK4 at 1 ms is unstable."""
    body = [
        urdfs.link("base"),
        _link("upper", 1.0, 0.2, 0.02, 0.002),
        _link("wrist", 0.01, 0.0, 1e-4, 1.4e-4),
        _joint("shoulder", "revolute", "base", "upper", 0, "0 1 0", -1.5, 1.5, 20, 2),
        _joint(
            "twist",
            "revolute",
            "upper",
            "wrist",
            0.4,
            "0 0 1",
            -2.0,
            2.0,
            2,
            3,
            '<dynamics damping="2.0" friction="0.0"/>',
        ),
    ]
    path.write_text(urdfs.robot("stiff_arm", *body))
    return path


def _rule_controllers() -> set:
    return {info.name for info in available_controllers() if has_gain_rule(info.cls)}


def _run_all(path, out_dir, cli) -> dict:
    code, out, err = cli("run", path, "--out", out_dir, "--json", "--duration", RUN_S)
    assert code == 0, err
    return json.loads(out)


def _check_reference_inside(sc, robot, horizon: float) -> None:
    """The reference, sampled every 5 ms over ``horizon``, stays inside the limits."""
    ref = sc.make_reference()
    t = np.arange(0.0, horizon, 0.005)
    qd, vd, _ = ref.sample(t)
    lo, hi = robot.position_limits
    assert np.all(qd > lo) and np.all(qd < hi)
    # The bound of the sum of the amplitudes holds for every t, not only the samples.
    amp = np.zeros(robot.nv)
    for j, a, _, _ in sc.reference["terms"]:
        amp[j] += abs(a)
    offset = np.asarray(sc.reference["offset"])
    assert np.all(offset - amp > lo) and np.all(offset + amp < hi)
    vlim = robot.velocity_limits
    assert np.all(np.abs(vd) <= 0.5 * vlim + 1e-12)  # VELOCITY_SHARE of each limit
    # The run starts on the reference.
    np.testing.assert_allclose(sc.initial["q0"], qd[0], atol=1e-12)
    np.testing.assert_allclose(sc.initial["v0"], vd[0], rtol=1e-4)


ARMS = [
    ("two_link_payload", []),
    ("scara3", []),
    ("ur5", []),
    ("panda", ["panda_finger_joint1", "panda_finger_joint2"]),
    ("mimic", []),
]


@pytest.mark.slow
@pytest.mark.parametrize("spec, locks", ARMS, ids=[a[0] for a in ARMS])
def test_init_writes_a_scenario_that_loads_the_same_robot_and_runs_every_controller(
    spec, locks, tmp_path, monkeypatch, cli
):
    monkeypatch.chdir(tmp_path)
    if spec == "mimic":
        spec = mimic_urdf(tmp_path / "mimic_arm.urdf").name  # relative, as typed
    path = tmp_path / "out" / "scenario.toml"
    args = [spec, "--out", path, "--duration", "2"]
    for lock in locks:
        args += ["--lock", lock]
    code, out, err = cli("init", *args)
    assert code == 0, err
    assert out.startswith(f"wrote {path}")
    text = path.read_text()
    assert str(tmp_path) not in text  # paths relative to the scenario's folder
    monkeypatch.chdir(path.parent)
    sc = load_scenario(path)
    robot = sc.nominal_robot()
    if spec.endswith("mimic_arm.urdf"):
        spec = str(tmp_path / spec)
        with pytest.raises(FsmcError, match="mimic"):
            load_robot(spec)  # the mimic joint left free: refused, so init must lock it
        direct = load_robot(spec, locked_joints=["finger_a_joint"])
        # The follower at 0.5 x leader + 0.01, the leader at 0.
        assert robot.locked_joints == {"finger_a_joint": None, "finger_b_joint": 0.01}
    else:
        direct = load_robot(spec, locked_joints=locks or ())
    assert robot.nv == direct.nv and robot.joint_names == direct.joint_names
    assert robot.locked_joints == direct.locked_joints
    np.testing.assert_allclose(
        robot.mass_matrix(robot.neutral()), direct.mass_matrix(direct.neutral())
    )
    _check_reference_inside(sc, robot, horizon=max(sc.duration, 60.0))
    assert set(sc.controllers) == _rule_controllers()
    summary = _run_all(path, tmp_path / "results", cli)
    assert set(summary["controllers"]) == _rule_controllers()
    diverged = [k for k, v in summary["controllers"].items() if v["diverged"]]
    assert not diverged, diverged


def test_panda_without_locks_gets_its_finger_leader_locked(tmp_path, cli):
    code, out, err = cli("init", "panda", "-c", "pd", "--duration", "1")
    assert code == 0, err
    data = tomllib.loads(out)
    assert data["robot"]["locked_joints"] == ["panda_finger_joint1"]
    path = tmp_path / "panda.toml"
    path.write_text(out)
    robot = load_scenario(path).nominal_robot()
    assert robot.nv == 7 and set(robot.locked_joints) == {
        "panda_finger_joint1",
        "panda_finger_joint2",
    }


@pytest.mark.slow
def test_the_pose_is_far_from_singularities_and_inside_the_middle_half():
    # Planar 2R arm: the Jacobian is singular at q2 = 0 (stretched) and best near |q2| = pi/2,
    # the edge of the middle half of its +-pi range.
    plan = scenario_plan("two_link_payload", controllers=["pd"])
    assert abs(math.sin(plan.pose[1])) > 0.95
    for name in ("two_link_payload", "ur5"):
        plan = scenario_plan(name, controllers=["pd"])
        robot = plan.robot
        lo, hi = robot.position_limits
        quarter = (hi - lo) / 4
        assert np.all(plan.pose >= lo + quarter - 1e-3) and np.all(plan.pose <= hi - quarter + 1e-3)
        # Independently: the singular values of the tool frame's Jacobian at q*, and at the
        # middle of the ranges (the first candidate), which must not score higher.
        frame = robot.model.getFrameId(plan.frame)

        def sigma_min(q, robot=robot, frame=frame):
            J = pin.computeFrameJacobian(
                robot.model, robot.data, robot.configuration(q), frame, pin.LOCAL_WORLD_ALIGNED
            )
            return np.linalg.svd(J, compute_uv=False)[-1]

        np.testing.assert_allclose(plan.singular_values[-1], sigma_min(plan.pose))
        assert sigma_min(plan.pose) >= sigma_min((lo + hi) / 2)
        assert sigma_min(plan.pose) > 0.1


def test_the_disturbance_is_a_few_percent_of_the_effort_limits():
    plan = scenario_plan("ur5", controllers=["pd"])
    effort = plan.robot.effort_limits  # UR5: 150 N m (shoulder, elbow), 28 N m (wrist)
    assert np.all(plan.disturbance > 0) and np.all(plan.disturbance <= 0.03 * effort + 1e-9)
    assert plan.disturbance[1] == pytest.approx(0.03 * 150.0)  # the heavy shoulder: 3 %


def test_substeps_follow_the_integration_stability_check(tmp_path, cli):
    urdf = stiff_urdf(tmp_path / "stiff_arm.urdf")
    path = tmp_path / "stiff.toml"
    code, _, err = cli("init", urdf, "-c", "pd", "-c", "ctc", "--out", path, "--duration", "1")
    assert code == 0, err
    sc = load_scenario(path)
    chosen = sc.simulation["substeps"]
    # Independently: RK4 needs dt lambda / substeps < 2.785, lambda = F_v / M_22 here.
    robot = sc.nominal_robot()
    lam = 2.0 / robot.mass_matrix(np.asarray(sc.reference["offset"]))[1, 1]
    assert chosen >= math.ceil(1e-3 * lam / 2.785) > 1
    # simulate's own check refuses one substep and names the count it needs.
    sc.simulation["substeps"] = 1
    with pytest.raises(FsmcError, match=r"substeps >= (\d+)") as info:
        sc.run("pd", duration=0.01)
    assert int(re.search(r"substeps >= (\d+)", str(info.value)).group(1)) <= chosen
    summary = _run_all(path, tmp_path / "results", cli)
    assert not any(v["diverged"] for v in summary["controllers"].values())


def test_relative_paths_are_written_relative_to_the_output_folder(tmp_path, monkeypatch, cli):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "robots").mkdir()
    mimic_urdf(tmp_path / "robots" / "arm.urdf")
    (tmp_path / "meshes").mkdir()
    args = ["robots/arm.urdf", "--package-dir", "meshes", "-c", "pd", "--out", "out/arm.toml"]
    code, _, err = cli("init", *args)
    assert code == 0, err
    data = tomllib.loads((tmp_path / "out" / "arm.toml").read_text())
    assert data["robot"]["spec"] == "../robots/arm.urdf"
    assert data["robot"]["package_dirs"] == ["../meshes"]
    monkeypatch.chdir(tmp_path / "robots")  # read from elsewhere: still the same robot
    assert load_scenario(tmp_path / "out" / "arm.toml").nominal_robot().nv == 2


def test_out_refuses_an_existing_file_without_force(tmp_path, cli):
    path = tmp_path / "s.toml"
    path.write_text("keep me")
    code, _, err = cli("init", "two_link_payload", "-c", "pd", "--out", path)
    assert code == 2 and path.read_text() == "keep me"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--force" in lines[0] and "Traceback" not in err
    code, _, err = cli("init", "two_link_payload", "-c", "pd", "--out", path, "--force")
    assert code == 0, err
    assert load_scenario(path).controllers.keys() == {"pd"}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


def test_stdout_is_the_text_of_the_python_function(cli):
    code, out, err = cli("init", "scara3", "-c", "pd", "-c", "smc", "--duration", "3")
    assert code == 0, err
    text = scenario_template(
        "scara3",
        controllers=["pd", "smc"],
        duration=3.0,
        command="fsmc-pin init scara3 --controller pd --controller smc --duration 3",
    )
    assert out == text
    data = tomllib.loads(text)
    assert data["duration"] == 3.0 and set(data["controllers"]) == {"pd", "smc"}
    # Every key of the file carries a comment, as in the bundled scenarios.
    for line in text.splitlines():
        if re.match(r"^[a-z_0-9]+ = ", line):
            assert "#" in line, line


def test_a_bandwidth_given_is_kept_and_its_risks_are_comments(cli):
    code, out, err = cli("init", "panda", "-c", "pd", "--bandwidth", "3", "--duration", "1")
    assert code == 0, err
    data = tomllib.loads(out)
    # kp = I_max omega^2: the ratio to kd = 2 I_max omega is omega / 2 at 3 Hz on every joint.
    kp, kd = (np.asarray(data["controllers"]["pd"][k]) for k in ("kp", "kd"))
    np.testing.assert_allclose(kp / kd, math.pi * 3.0, rtol=1e-4)
    assert "3 Hz (given)" in out
    if "risks it could not remove" in out:  # the checks' warnings reach stderr too
        assert "warning" in err


@pytest.mark.parametrize(
    "args, match",
    [
        (["no_such_robot"], "unknown robot"),
        (["ur5", "-c", "no_such_controller"], "no_such_controller"),
        (["ur5", "--duration", "-1"], "duration"),
        (["ur5", "--dt", "0.5", "--bandwidth", "3"], "Nyquist"),
    ],
)
def test_bad_input_is_one_line(args, match, cli):
    code, out, err = cli("init", *args)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and out == ""
    assert len(lines) == 1 and lines[0].startswith("fsmc-pin init: error: "), err
    assert re.search(match, lines[0]), lines[0]


def fast_urdf(path):
    """The mimic arm's two joints with a URDF that allows 1000 rad/s (as TriFinger's does)."""
    body = [
        urdfs.link("base"),
        _link("upper", 1.0, 0.2, 0.02, 0.002),
        _link("fore", 0.6, 0.15, 0.008, 0.001),
        _joint("shoulder", "revolute", "base", "upper", 0, "0 1 0", -1.5, 1.5, 20, 1000),
        _joint("elbow", "revolute", "upper", "fore", 0.4, "0 1 0", -2.0, 2.0, 10, 1000),
    ]
    path.write_text(urdfs.robot("fast_arm", *body))
    return path


def test_the_velocity_box_is_the_references_speed_not_the_urdfs(tmp_path):
    from fsmc_pin.studies.scenarios.template_arm import SPEED_FACTOR

    urdf = fast_urdf(tmp_path / "fast.urdf")
    plan = scenario_plan(str(urdf), controllers=["smc", "fsmc"])
    # Independently: the reference's peak speed is sum |A omega| of its terms at time scale 1.
    peak = np.zeros(2)
    for j, a, w, _ in plan.terms:
        peak[j] += abs(a * w) / plan.time_scale
    box = plan.rule.scales.velocity_limit
    np.testing.assert_allclose(box, SPEED_FACTOR * peak.max(), rtol=1e-3)
    assert "reference's peak speed" in plan.velocity_source
    urdf_box = scenario_plan(str(urdf), controllers=["smc", "fsmc"], velocity_limits="urdf")
    np.testing.assert_allclose(urdf_box.rule.scales.velocity_limit, [1000.0, 1000.0])
    # The Coriolis bound grows as the box squared: the URDF's box gives a switching gain
    # far above the reference's (and above the effort limits).
    k_ref, k_urdf = plan.gains["smc"]["k"], urdf_box.gains["smc"]["k"]
    assert np.all(np.asarray(k_urdf) > 100 * np.asarray(k_ref))
    # A box given is kept.
    given = scenario_plan(str(urdf), controllers=["smc"], velocity_limits=[0.7, 0.9])
    np.testing.assert_allclose(given.rule.scales.velocity_limit, [0.7, 0.9])


def test_init_velocity_limit_urdf_on_the_command_line(tmp_path, cli):
    urdf = fast_urdf(tmp_path / "fast.urdf")
    code, out, err = cli("init", urdf, "-c", "smc", "--velocity-limit", "urdf")
    assert code == 0, err
    assert "(the URDF's velocity limits)" in " ".join(out.replace("#", " ").split())
    code, out, _ = cli("init", urdf, "-c", "smc")
    assert code == 0 and "reference's peak speed" in " ".join(out.replace("#", " ").split())


def test_every_switching_gain_covers_the_disturbance_init_writes():
    # ur5's wrists and gen3lite-like light links: the model-based k alone is below 3 %
    # of the effort limit; the rule is given the disturbance and covers it.
    specs = ["smc", "smc_bl", "ismc", "fsmc"]
    plan = scenario_plan("ur5", controllers=specs)
    for spec in specs:
        k = np.asarray(plan.gains[spec]["k"], dtype=float)
        assert np.all(k >= plan.disturbance), spec
    np.testing.assert_allclose(plan.rule.scales.disturbance_max, plan.disturbance, rtol=0.02)


def test_the_disturbance_cap_uses_the_joints_smallest_inertia(tmp_path):
    from fsmc_pin.analysis.gains import gain_scales

    urdf = fast_urdf(tmp_path / "fast.urdf")
    plan = scenario_plan(str(urdf), controllers=["pd"])
    scales = gain_scales(plan.robot, bandwidth=plan.rule.controllers["pd"].bandwidth_hz)
    amp = np.zeros(2)
    for j, a, _, _ in plan.terms:
        amp[j] += abs(a)
    w = scales.bandwidth_rad_s
    cap = 0.5 * amp * scales.inertia_min * w * w
    assert np.all(plan.disturbance <= cap * 1.01)
    assert np.all(plan.disturbance <= 0.03 * plan.robot.effort_limits + 1e-9)
