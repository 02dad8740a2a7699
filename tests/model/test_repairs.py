"""URDF repairs (fsmc_pin.model.repairs): opt-in, reported, against independent values.

Mass properties are checked against trimesh's own (for primitives, which
fsmc_pin computes in closed form) and against closed forms (for meshes,
which fsmc_pin reads with trimesh).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest
import trimesh

from fsmc_pin import load_robot
from fsmc_pin.errors import RobotModelError
from fsmc_pin.model.repairs import REPAIRS, parse_repairs
from fsmc_pin.model.robot import RobotModelWarning
from tests.support import urdfs


def _inertial(mass, diag=(0.01, 0.01, 0.01), xyz="0 0 0.1", rpy="0 0 0", off=(0, 0, 0)):
    return urdfs.inertial(mass, xyz, diag=diag, off=off, rpy=rpy)


def _arm(tmp_path, links: dict, name="arm.urdf", extra="") -> str:
    """A serial arm: base, then one revolute joint per entry of ``links`` (name -> body xml)."""
    parts, parent = [urdfs.link("base")], "base"
    for k, (link, inner) in enumerate(links.items()):
        parts.append(urdfs.link(link, inner))
        xyz = "0 0 0.1" if k == 0 else "0 0 0.3"
        limits = dict(lower=-2, upper=2, effort=50, velocity=3)
        parts.append(urdfs.joint(f"j{k + 1}", parent, link, xyz=xyz, axis="0 1 0", **limits))
        parent = link
    return str(urdfs.write(tmp_path, name, urdfs.robot("arm", *parts, extra)))


def _load(path, repairs=(), **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = load_robot(path, repairs=repairs, **kw)
    notes = [str(w.message) for w in caught if issubclass(w.category, RobotModelWarning)]
    return robot, notes


def _body(robot, joint: str):
    """(mass, com, inertia about com) of the body moved by ``joint``, as Pinocchio holds it."""
    inertia = robot.model.inertias[robot.model.getJointId(joint)]
    return inertia.mass, np.array(inertia.lever), np.array(inertia.inertia)


# -- parsing -------------------------------------------------------------------------------


def test_parse_repairs_orders_and_formats():
    got = parse_repairs(["bound_inertia=1e-6", "balance_inertia", "inertia_from_geometry=mass:2"])
    assert [r.name for r in got] == ["inertia_from_geometry", "balance_inertia", "bound_inertia"]
    assert [r.spec for r in got] == [
        "inertia_from_geometry=mass:2",
        "balance_inertia",
        "bound_inertia=1e-06",
    ]


@pytest.mark.parametrize(
    "item, words",
    [
        ("bound_ma", "unknown; the repairs are"),
        ("bound_mass", "give bound_mass=KG"),
        ("bound_mass=-1", "not a finite number > 0"),
        ("bound_mass=nan", "not a finite number > 0"),
        ("balance_inertia=2", "takes no value"),
        ("inertia_from_geometry=2", "density:KG_M3 or =mass:KG"),
        ("inertia_from_geometry=mass:x", "not a finite number > 0"),
    ],
)
def test_parse_repairs_refuses_in_one_line(item, words):
    with pytest.raises(RobotModelError, match=re.escape(words)) as info:
        parse_repairs([item])
    assert "\n" not in str(info.value) and item in str(info.value)


def test_a_repair_given_twice_is_refused():
    with pytest.raises(RobotModelError, match="given twice"):
        parse_repairs(["bound_mass=1", "bound_mass=2"])


# -- the default is the refusal, naming the repair that then works ---------------------------


def _faulty(tmp_path):
    return _arm(
        tmp_path,
        {
            # principal moments 0.01, 0.01, 0.0207: the triangle inequality fails by 3.5 %
            "l1": _inertial(2.0, (0.01, 0.01, 0.0207)),
            "l2": _inertial(0.0, (0.001, 0.001, 0.001)),  # massless with an inertia
            "l3": _inertial(1.0),
        },
    )


def test_all_faults_of_a_file_in_one_message_each_naming_its_repair(tmp_path):
    path = _faulty(tmp_path)
    with pytest.raises(RobotModelError) as info:
        load_robot(path)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(f"{path}: 2 faults: ")
    assert "link 'l1'" in text and "repair balance_inertia" in text
    assert "link 'l2'" in text and "repair massless_links" in text


def test_the_named_repairs_then_work_and_are_reported(tmp_path):
    path = _faulty(tmp_path)
    robot, notes = _load(path, ["massless_links", "balance_inertia"])
    assert robot.nv == 3
    assert robot.repairs == ["massless_links", "balance_inertia"]
    assert len(robot.repair_report) == 2 and robot.repair_report == notes
    assert "repair balance_inertia" in notes[1] and "l1" in notes[1]
    eig = np.linalg.eigvalsh(_body(robot, "j1")[2])
    # 0.01 + 0.01 < 0.0207: each smaller moment is raised by 0.00035 to make I1 + I2 = I3
    np.testing.assert_allclose(eig, [0.01035, 0.01035, 0.0207], rtol=1e-9)
    # j2's body: the massless l2 with a zero inertia is nothing; j3 moves l3 only
    assert _body(robot, "j2")[0] == 0.0
    assert robot.urdf_xml is not None and "0.01035" in robot.urdf_xml


def test_balance_inertia_keeps_the_principal_axes(tmp_path):
    rpy = "0.3 -0.2 0.5"
    path = _arm(tmp_path, {"l1": _inertial(1.0, (0.01, 0.01, 0.0207), rpy=rpy)})
    robot, _ = _load(path, ["balance_inertia"])
    _, _, got = _body(robot, "j1")
    # Pinocchio's rotation of the URDF rpy, applied to the closed-form repaired moments
    import pinocchio as pin

    R = pin.rpy.rpyToMatrix(0.3, -0.2, 0.5)
    np.testing.assert_allclose(got, R @ np.diag([0.01035, 0.01035, 0.0207]) @ R.T, atol=1e-12)


def test_balance_inertia_leaves_a_valid_inertia_unchanged(ur5_robot):
    plain = ur5_robot
    robot, notes = _load("ur5", ["balance_inertia"])
    assert notes == [] and robot.repair_report == [] and robot.urdf_xml is None
    for a, b in zip(plain.model.inertias, robot.model.inertias):
        np.testing.assert_array_equal(a.inertia, b.inertia)
        assert a.mass == b.mass


def test_a_massless_root_welded_to_the_world_is_accepted(tmp_path):
    path = _arm(tmp_path, {"l1": _inertial(1.0)})
    text = (
        open(path)
        .read()
        .replace('<link name="base"/>', f'<link name="base">{_inertial(0.0, (1, 1, 1))}</link>')
    )
    open(path, "w").write(text)
    robot, notes = _load(path)
    assert robot.nv == 1 and notes == []


def test_bound_mass_and_bound_inertia_are_floors(tmp_path):
    links = {"l1": _inertial(2.0), "l2": "", "l3": _inertial(1e-4, (1e-9, 2e-9, 3e-9)), "l4": ""}
    path = _arm(tmp_path, links)
    with pytest.raises(RobotModelError, match="joint 'j4': moves nothing massive.*bound_mass=KG"):
        load_robot(path)  # l4 has no <inertial>
    robot, notes = _load(path, ["bound_mass=0.05", "bound_inertia=1e-5"])
    assert _body(robot, "j1")[0] == 2.0  # above the floor: unchanged
    m2, c2, i2 = _body(robot, "j2")
    assert m2 == 0.05 and np.allclose(c2, 0) and np.allclose(i2, 1e-5 * np.eye(3))
    m3, _, i3 = _body(robot, "j3")
    assert m3 == 0.05
    np.testing.assert_allclose(np.linalg.eigvalsh(i3), [1e-5, 1e-5, 1e-5])
    assert _body(robot, "j4")[0] == 0.05
    assert [n.split(": repair ")[1].split(":")[0] for n in notes] == [
        "bound_mass=0.05",
        "bound_inertia=1e-05",
    ]


# -- inertia_from_geometry against trimesh and closed forms ---------------------------------


def _trimesh_props(mesh, density):
    mesh.density = density
    return mesh.mass, np.array(mesh.center_mass), np.array(mesh.moment_inertia)


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_primitive_mass_properties_match_trimesh(tmp_path, shape):
    if shape == "box":
        geom, mesh = '<box size="0.1 0.2 0.4"/>', trimesh.creation.box(extents=(0.1, 0.2, 0.4))
    else:
        geom = '<cylinder radius="0.05" length="0.3"/>'
        mesh = trimesh.creation.cylinder(radius=0.05, height=0.3, sections=512)
    link = f'<collision><origin xyz="0 0 0.2"/><geometry>{geom}</geometry></collision>'
    path = _arm(tmp_path, {"l1": link})
    robot, notes = _load(path, ["inertia_from_geometry=density:2700"])
    mass, com, inertia = _body(robot, "j1")
    want_m, want_c, want_i = _trimesh_props(mesh, 2700.0)
    rtol = 1e-9 if shape == "box" else 2e-4  # a 512-sided prism against the true cylinder
    np.testing.assert_allclose(mass, want_m, rtol=rtol)
    np.testing.assert_allclose(com, want_c + [0, 0, 0.2], atol=1e-12)
    np.testing.assert_allclose(inertia, want_i, rtol=rtol, atol=1e-12)
    assert "2700 kg/m^3" in notes[0] and "l1" in notes[0]


def test_a_millimetre_mesh_gives_the_closed_form_of_its_box(tmp_path):
    (tmp_path / "meshes").mkdir()
    box = trimesh.creation.box(extents=(100.0, 200.0, 400.0))  # millimetres
    box.apply_translation((0.0, 0.0, 50.0))
    box.export(tmp_path / "meshes" / "part.stl")
    link = (
        '<visual><origin xyz="0 0 0.1" rpy="0 0 1.5707963267948966"/><geometry>'
        '<mesh filename="package://arm/meshes/part.stl" scale="0.001 0.001 0.001"/>'
        "</geometry></visual>"
    )
    (tmp_path / "arm").mkdir()
    path = _arm(tmp_path / "arm", {"l1": link})
    (tmp_path / "arm" / "meshes").symlink_to(tmp_path / "meshes")
    robot, _ = _load(path, ["inertia_from_geometry=mass:3"], package_dirs=[str(tmp_path)])
    mass, com, inertia = _body(robot, "j1")
    a, b, c = 0.1, 0.2, 0.4  # the box in metres; the visual origin turns it by 90 deg about z
    assert mass == pytest.approx(3.0)
    np.testing.assert_allclose(com, [0.0, 0.0, 0.15], atol=1e-12)
    want = 3.0 / 12 * np.diag([a * a + c * c, b * b + c * c, a * a + b * b])
    np.testing.assert_allclose(inertia, want, rtol=1e-9, atol=1e-15)


def test_inertia_from_geometry_names_a_missing_mesh(tmp_path):
    link = '<collision><geometry><mesh filename="package://nowhere/x.stl"/></geometry></collision>'
    path = _arm(tmp_path, {"l1": link})
    with pytest.raises(RobotModelError) as info:
        _load(path, ["inertia_from_geometry"])
    text = str(info.value)
    assert "joint 'j1': moves nothing massive" in text and "\n" not in text
    assert "repair inertia_from_geometry: could not use link 'l1': mesh" in text
    assert "not found (add --package-dir)" in text


# -- tolerated files and plausibility ---------------------------------------------------------


def test_undeclared_xml_prefixes_are_tolerated_with_a_note(tmp_path):
    path = _arm(tmp_path, {"l1": _inertial(1.0)}, extra='<drake:collision_filter_group name="g"/>')
    text = open(path).read().replace('<link name="l1">', '<link name="l1" sensor:x="1">')
    open(path, "w").write(text)
    robot, notes = _load(path)
    assert robot.nv == 1
    assert len(notes) == 1 and "undeclared XML prefixes drake:, sensor: tolerated" in notes[0]
    # ... and a repaired file keeps loading (the placeholder namespaces serialize back)
    open(path, "w").write(text.replace('<mass value="1.0"/>', '<mass value="0.0"/>'))
    robot, notes = _load(path, ["bound_mass=0.5", "massless_links"])
    assert robot.nv == 1 and _body(robot, "j1")[0] == 0.5


def test_an_inertia_in_gram_square_millimetres_is_flagged(tmp_path):
    path = _arm(tmp_path, {"l1": _inertial(1.0, (1e4, 1e4, 1e4)), "l2": _inertial(1.0)})
    _, notes = _load(path)
    assert len(notes) == 1 and "radius of gyration 100 m" in notes[0] and "j1" in notes[0]


@pytest.mark.parametrize("spec", ["two_link_payload", "scara3", "ur5", "panda", "kinova"])
def test_shipped_arms_load_without_a_note(spec):
    locks = ["panda_finger_joint1"] if spec == "panda" else []
    _, notes = _load(spec, locked_joints=locks)
    assert notes == []


# -- every door: metadata, scenario, command line ---------------------------------------------


def test_repairs_reach_the_scenario_and_the_result_metadata(tmp_path):
    from importlib.resources import files

    from fsmc_pin import simulate
    from fsmc_pin.studies.scenarios import load_scenario

    _faulty(tmp_path)
    text = files("fsmc_pin.studies.scenarios").joinpath("paper_two_link.toml").read_text()
    text = re.sub(r'spec = "two_link_payload".*', 'spec = "arm.urdf"', text)
    text = text.replace(
        "locked_joints = []", 'locked_joints = []\nrepair = ["massless_links", "balance_inertia"]'
    )
    text = re.sub(r"(?m)^(viscous|coulomb) = .*$", "", text)
    (tmp_path / "s.toml").write_text(text)
    sc = load_scenario(tmp_path / "s.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RobotModelWarning)
        robot = sc.nominal_robot()
    assert robot.repairs == ["massless_links", "balance_inertia"] and robot.nv == 3
    from fsmc_pin.control import PD
    from fsmc_pin.sim.trajectories import MultiSine

    reference = MultiSine(np.zeros(3))
    result = simulate(robot, PD(robot, kp=1.0, kd=0.1), reference, 0.01, dt=0.001)
    meta = result.metadata["robot"]
    assert meta["repairs"] == robot.repairs and meta["repair_report"] == robot.repair_report


@pytest.mark.slow
@pytest.mark.subprocess
def test_cli_info_takes_repair_and_prints_each_repair_once(tmp_path):
    path = _faulty(tmp_path)
    cmd = [sys.executable, "-m", "fsmc_pin.cli", "info", path, "--json"]
    refused = subprocess.run(cmd, capture_output=True, text=True)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1
    ok = subprocess.run(
        cmd + ["--repair", "balance_inertia", "--repair", "massless_links"],
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0, ok.stderr
    lines = ok.stderr.splitlines()
    assert len(lines) == 2 and all("warning: RobotModelWarning" in ln for ln in lines)
    assert json.loads(ok.stdout)["nv"] == 3


def test_repairs_list_is_documented():
    import fsmc_pin.model.repairs as mod

    for name in REPAIRS:
        assert f"``{name}" in mod.__doc__


def test_a_joint_that_moves_no_mass_joins_the_other_faults_in_one_message(tmp_path):
    links = {"l1": _inertial(2.0, (0.01, 0.01, 0.0207)), "l2": "", "l3": ""}
    path = _arm(tmp_path, links)
    with pytest.raises(RobotModelError) as info:
        load_robot(path)
    text = str(info.value)
    assert text.startswith(f"{path}: 3 faults: ") and "\n" not in text
    assert "joints 'j2', 'j3': moves nothing massive" in text
    assert "repair bound_mass=KG with bound_inertia=KG_M2 (they have no geometry" in text
    # locked, the massless end is no fault; the named repairs fix the rest
    with pytest.raises(RobotModelError, match="joint 'j3'.*on its axis.*bound_inertia=KG_M2"):
        _load(path, ["balance_inertia", "bound_mass=0.1"])  # l3's point mass is on j3's axis
    robot, _ = _load(path, ["balance_inertia", "bound_mass=0.1", "bound_inertia=1e-4"])
    assert robot.nv == 3
    robot, _ = _load(path, ["balance_inertia"], locked_joints=["j2", "j3"])
    assert robot.nv == 1


def test_a_limit_without_effort_names_the_repair_that_then_gives_one(tmp_path):
    path = _arm(tmp_path, {"l1": _inertial(1.0), "l2": _inertial(1.0)})
    text = open(path).read().replace(' effort="50"', "", 2)
    open(path, "w").write(text)
    with pytest.raises(RobotModelError) as info:
        load_robot(path)
    msg = str(info.value)
    want = f"{path}: 2 faults: joints 'j1', 'j2': <limit> has no 'effort' attribute"
    assert msg.startswith(want) and "repair missing_effort=N" in msg and "\n" not in msg
    robot, notes = _load(path, ["missing_effort=12.5"])
    assert robot.effort_limits.tolist() == [12.5, 12.5]
    assert notes == [
        f"{path}: repair missing_effort=12.5: set the effort limit to 12.5 on 2 joints: j1, j2"
    ]
    with pytest.raises(RobotModelError, match="give missing_velocity=V"):
        parse_repairs(["missing_velocity"])


def test_init_refuses_effort_limits_that_cannot_do_the_task_and_names_bound_effort(tmp_path):
    # Two 1 kg links: the shoulder's gravity torque (about 1.96 N m at 0.1 m + 0.3 m of lever
    # away from upright) is far above an effort limit of 0.05 N m.
    from fsmc_pin.studies.scenarios.template import scenario_plan

    path = _arm(tmp_path, {"l1": _inertial(1.0), "l2": _inertial(1.0)})
    text = open(path).read().replace(' effort="50"', ' effort="0.05"')
    open(path, "w").write(text)
    with pytest.raises(RobotModelError) as info:
        scenario_plan(path, controllers=["pd"])
    msg = str(info.value)
    assert "its effort limits cannot do the task: joint" in msg and "\n" not in msg
    value = re.search(r"repair bound_effort=([0-9.e+-]+) ", msg).group(1)
    # The repair named then works: the limits are raised, reported, and init plans the task.
    robot, notes = _load(path, [f"bound_effort={value}"])
    assert robot.effort_limits.tolist() == [float(value)] * 2
    assert notes == [
        f"{path}: repair bound_effort={float(value):g}: raised the effort limit to "
        f"{float(value):g} on 2 joints: j1 (was 0.05), j2 (was 0.05)"
    ]
    plan = scenario_plan(path, controllers=["pd"], repairs=[f"bound_effort={value}"])
    # Independently: the reference's inverse dynamics stays within the new limits.
    qd, vd, ad = plan.reference().sample(np.linspace(0, 6.3, 200))
    tau = [np.abs(robot.inverse_dynamics(q, v, a)) for q, v, a in zip(qd, vd, ad)]
    assert np.max(tau) + plan.disturbance.max() <= float(value)


def test_bound_effort_leaves_larger_limits_alone(tmp_path):
    path = _arm(tmp_path, {"l1": _inertial(1.0), "l2": _inertial(1.0)})
    robot, notes = _load(path, ["bound_effort=20"])  # the file's 50 N m stay
    assert robot.effort_limits.tolist() == [50.0, 50.0] and notes == []
