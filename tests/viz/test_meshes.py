"""Meshes in the viewer: missing ones drawn as shapes, package folders and repairs, page size.

The arm of most tests is a two-joint arm (both about +y, link 1 0.3 m and
link 2 0.2 m along x) whose link 1 is a 0.3 m box mesh in a package folder
the loader does not search unless told, and whose link 2 names a mesh that
exists nowhere. Poses are checked against the closed-form kinematics
(a rotation q about +y takes x to (cos q, 0, -sin q)), decoded from the page
as the browser reads it (tests/support/viz_page.py). The size check builds the
synthetic 44-joint chain of tests/data/make_chain_arm.py.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import coal
import numpy as np
import pytest

from fsmc_pin import load_robot
from fsmc_pin.cli import main
from fsmc_pin.errors import InputError
from fsmc_pin.model.geometry import robot_geometry
from fsmc_pin.model.loading import RobotModelWarning
from fsmc_pin.model.meshes import mesh_file
from fsmc_pin.viz import Viewer
from fsmc_pin.viz.scene import key_frame_rate
from tests.support import urdfs
from tests.support.paths import DATA, load_script
from tests.support.viz_page import clips, commands, mesh_vertices, node_command, raw_commands

FOUND = "package://meshpkg/link.stl"
NOWHERE = "package://meshpkg/missing.stl"


def _inertial(m, x, i) -> str:
    return urdfs.inertial(m, f"{x} 0 0", diag=(1e-4, i, i))


def write_arm(root: Path, l2_inertial: bool = True) -> Path:
    """root/arm/arm.urdf, its found mesh in root/pkgs/meshpkg; returns the URDF path."""
    import trimesh

    pkg = root / "pkgs" / "meshpkg"
    pkg.mkdir(parents=True)
    box = trimesh.creation.box(extents=(0.3, 0.04, 0.04))
    box.apply_translation((0.15, 0.0, 0.0))
    box.export(pkg / "link.stl")
    l2 = _inertial(0.5, 0.1, 2e-3) if l2_inertial else ""
    limits = dict(axis="0 1 0", lower=-3, upper=3, effort=50, velocity=5)
    text = urdfs.robot(
        "arm",
        urdfs.link("base"),
        urdfs.link(
            "l1",
            _inertial(1.0, 0.15, 8e-3),
            f'<visual><geometry><mesh filename="{FOUND}"/></geometry></visual>',
            f'<collision><geometry><mesh filename="{FOUND}"/></geometry></collision>',
        ),
        urdfs.link("l2", l2, f'<visual><geometry><mesh filename="{NOWHERE}"/></geometry></visual>'),
        urdfs.link("tool"),
        urdfs.joint("j1", "base", "l1", **limits),
        urdfs.joint("j2", "l1", "l2", xyz="0.3 0 0", **limits),
        urdfs.joint("tool_joint", "l2", "tool", "fixed", xyz="0.2 0 0", axis=None, limit=False),
    )
    (root / "arm").mkdir()
    return urdfs.write(root / "arm", "arm.urdf", text)


def along_x(q) -> np.ndarray:
    """Where a rotation q [rad] about +y takes the x axis, shape (n, 3)."""
    q = np.asarray(q, dtype=float)
    return np.column_stack([np.cos(q), np.zeros_like(q), -np.sin(q)])


def synthetic(nv: int, duration: float, dt: float = 2e-3, amplitude: float = 0.5):
    t = np.arange(0.0, duration + dt / 2, dt)
    qd = np.column_stack([amplitude * np.sin((0.3 + 0.1 * k) * t + k) for k in range(nv)])
    return t, qd + 0.05 * np.exp(-2 * t)[:, None], qd


def viewer_warnings(viewer) -> tuple[str, list[str]]:
    """The page and the RobotModelWarning messages building it raised (every one recorded)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        html = viewer.static_html(fps=10)
    return html, [str(w.message) for w in caught if issubclass(w.category, RobotModelWarning)]


# -- what Pinocchio would load ---------------------------------------------------------


def test_mesh_file_follows_pinocchio_rules(tmp_path, monkeypatch):
    (tmp_path / "p" / "meshes").mkdir(parents=True)
    stl = tmp_path / "p" / "meshes" / "a.stl"
    stl.write_bytes(b"solid a\nendsolid a\n")
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    dirs = [str(tmp_path / "x"), str(tmp_path)]
    assert mesh_file("package://p/meshes/a.stl", dirs) == str(tmp_path / "p/meshes/a.stl")
    assert mesh_file("model://p/meshes/a.stl", dirs) == str(tmp_path / "p/meshes/a.stl")
    assert mesh_file("p/meshes/a.stl", dirs) == str(tmp_path / "p/meshes/a.stl")
    assert mesh_file(f"file://{stl}", []) == str(stl)
    assert mesh_file(str(stl), []) == str(stl)
    assert mesh_file("package://p/meshes/b.stl", dirs) is None
    assert mesh_file("package://p/meshes", dirs) is None  # a folder: Pinocchio fails on it
    assert mesh_file("http://example.org/a.stl", dirs) is None  # a scheme it refuses


# -- missing meshes: simple shapes, one warning ----------------------------------------


def test_missing_meshes_are_drawn_as_shapes_with_one_warning(tmp_path):
    robot = load_robot(write_arm(tmp_path))
    with pytest.raises(
        InputError, match=r"2 mesh file\(s\) not found or unreadable, the first .*--package-dir"
    ):
        robot.geometry_models()
    geometry = robot_geometry(robot)
    assert geometry.missing == (FOUND, NOWHERE) and geometry.replaced == 3
    for name, length in (("l1_0", 0.3), ("l2_0", 0.2)):  # capsules to the child joint
        obj = geometry.visual.geometryObjects[geometry.visual.getGeometryId(name)]
        assert isinstance(obj.geometry, coal.Capsule)
        assert 2 * obj.geometry.halfLength == pytest.approx(length)
        np.testing.assert_allclose(obj.placement.rotation[:, 2], [1.0, 0.0, 0.0], atol=1e-12)
    t, q, qd = synthetic(2, 1.0)
    viewer = Viewer()
    viewer.add(robot, t, q, qd, label="a")
    viewer.add(robot, t, 0.5 * q, qd, label="b")
    html, messages = viewer_warnings(viewer)
    assert len(messages) == 1, messages  # two runs, arm and ghost: one warning
    assert f"2 mesh file(s) not found or unreadable, the first '{FOUND}'" in messages[0]
    assert "3 part(s) drawn as simple shapes" in messages[0] and "--package-dir" in messages[0]
    anim = clips(commands(html))
    for label, qq in (("a", q), ("b", 0.5 * q)):
        fps, tracks = anim[f"/meshcat/{label}/arm/visuals/l1_0"]
        times, centre = tracks[".position"]
        qs = np.column_stack([np.interp(times / fps, t, qq[:, j]) for j in range(2)])
        np.testing.assert_allclose(centre, 0.15 * along_x(qs[:, 0]), atol=1e-5)
        _, tracks = anim[f"/meshcat/{label}/arm/visuals/l2_0"]
        expected = 0.3 * along_x(qs[:, 0]) + 0.1 * along_x(qs[:, 0] + qs[:, 1])
        np.testing.assert_allclose(tracks[".position"][1], expected, atol=1e-5)


def test_an_unreadable_mesh_is_drawn_as_a_shape(tmp_path):
    # Pinocchio's loader fails on a file that exists but is no mesh; the file is named
    # in its message by its resolved path, so it is replaced like a missing one.
    urdf = write_arm(tmp_path)
    (tmp_path / "pkgs" / "meshpkg" / "missing.stl").write_bytes(b"no mesh\x00\x01")
    robot = load_robot(urdf, package_dirs=[str(tmp_path / "pkgs")])
    geometry = robot_geometry(robot)
    assert geometry.missing == (NOWHERE,) and geometry.replaced == 1
    obj = geometry.visual.geometryObjects[geometry.visual.getGeometryId("l2_0")]
    assert isinstance(obj.geometry, coal.Capsule)


def test_a_package_dir_finds_the_mesh(tmp_path):
    robot = load_robot(write_arm(tmp_path), package_dirs=[str(tmp_path / "pkgs")])
    geometry = robot_geometry(robot)
    assert geometry.missing == (NOWHERE,) and geometry.replaced == 1
    t, q, qd = synthetic(2, 0.5)
    viewer = Viewer()
    viewer.add(robot, t, q, qd, label="a")
    html, messages = viewer_warnings(viewer)
    assert (
        len(messages) == 1
        and f"1 mesh file(s) not found or unreadable, the first '{NOWHERE}'" in messages[0]
    )
    box = mesh_vertices(node_command(commands(html), "a/arm/visuals/l1_0"))
    assert box.shape == (8, 3)  # the box mesh, drawn where the file puts it
    np.testing.assert_allclose(box.min(axis=0), [0.0, -0.02, -0.02], atol=1e-6)
    np.testing.assert_allclose(box.max(axis=0), [0.3, 0.02, 0.02], atol=1e-6)


# -- the command line: --package-dir, [robot] package_dirs, --repair ----------------------


def scenario(folder: Path, extra: str = "") -> Path:
    text = f"""name = "arm_view"
description = "two-joint mesh arm"
duration = 0.2
[robot]
spec = "arm.urdf"
locked_joints = []
coulomb_velocity_scale = 0.0
{extra}
[perturbation]
mass = 0.0
inertia = 0.0
friction = 0.0
seed = "none"
[disturbance]
kind = "none"
[reference]
kind = "multisine"
offset = [0.0, 0.0]
terms = [[0, 0.3, 2.0, 0.0], [1, 0.3, 3.0, 0.0]]
[initial]
q0 = [0.0, 0.0]
v0 = 0.0
[simulation]
dt = 0.001
substeps = 1
saturate = false
noise_q = 0.0
noise_v = 0.0
noise_seed = "none"
[controllers.pd]
kp = 50.0
kd = 5.0
"""
    path = folder / "arm_view.toml"
    path.write_text(text)
    return path


def run_view(argv, capsys) -> tuple[int, list[str], list[str]]:
    code = main(["view", *argv])
    out, err = capsys.readouterr()
    return code, out.splitlines(), err.splitlines()


def test_cli_view_package_dirs_and_one_warning(tmp_path, capsys):
    urdf = write_arm(tmp_path)
    toml = str(scenario(urdf.parent))
    html = tmp_path / "o.html"
    code, _, err = run_view([toml, "--html", str(html)], capsys)
    assert code == 0 and len(err) == 1, err
    assert err[0].startswith("fsmc-pin view: warning: RobotModelWarning: robot 'arm': 2 mesh")
    code, _, err = run_view(
        [toml, "--package-dir", str(tmp_path / "pkgs"), "--html", str(html)], capsys
    )
    assert (
        code == 0
        and len(err) == 1
        and f"1 mesh file(s) not found or unreadable, the first '{NOWHERE}'" in err[0]
    )
    assert mesh_vertices(node_command(commands(html.read_text()), "pd/arm/visuals/l1_0")).shape == (
        8,
        3,
    )
    # the same folder from the scenario, relative to its file
    toml = str(scenario(urdf.parent, extra='package_dirs = ["../pkgs"]'))
    code, _, err = run_view([toml, "--html", str(html)], capsys)
    assert code == 0 and len(err) == 1 and "1 mesh file(s) not found" in err[0]


def test_cli_view_repairs_for_scenarios_and_results(tmp_path, capsys):
    urdf = write_arm(tmp_path, l2_inertial=False)  # joint j2 moves nothing massive
    toml = str(scenario(urdf.parent))
    html = str(tmp_path / "o.html")
    code, _, err = run_view([toml, "--html", html], capsys)
    assert code == 2 and len(err) == 1 and "moves nothing massive" in err[0]
    repairs = ["--repair", "bound_mass=0.1", "--repair", "bound_inertia=0.0001"]
    pkg = ["--package-dir", str(tmp_path / "pkgs")]
    code, out, err = run_view([toml, *repairs, *pkg, "--html", html], capsys)
    assert code == 0, err
    assert any("repair bound_mass=0.1" in line for line in err)
    assert sum("mesh file(s) not found" in line for line in err) == 1
    # a result keeps its repairs and package folders: viewing it needs neither option
    assert main(["run", toml, *repairs, *pkg, "--out", str(tmp_path / "r")]) == 0
    capsys.readouterr()
    code, out, err = run_view([str(tmp_path / "r" / "arm_view_pd.npz"), "--html", html], capsys)
    assert code == 0, err
    assert [line for line in err if "mesh file(s)" in line] == [
        "fsmc-pin view: warning: RobotModelWarning: robot 'arm': 1 mesh file(s) not found or "
        f"unreadable, the first '{NOWHERE}'; 1 part(s) drawn as simple shapes instead: give the "
        "folder their package:// URIs resolve against with --package-dir DIR"
    ]
    assert mesh_vertices(
        node_command(commands(Path(html).read_text()), "pd/arm/visuals/l1_0")
    ).shape == (8, 3)


# -- the key-frame cap -----------------------------------------------------------------


def test_key_frame_rate_caps_the_frames():
    assert key_frame_rate(20.0, 30.0, 1.0, 1800) == 30.0  # 601 frames
    assert key_frame_rate(120.0, 30.0, 1.0, 1800) == pytest.approx(1799 / 120.0)
    # 60 s of animation at 30 fps is 1801 key frames
    assert key_frame_rate(120.0, 30.0, 2.0, 1800) == pytest.approx(1799 / 60.0)
    assert key_frame_rate(120.0, 30.0, 2.0, 1801) == 30.0
    assert key_frame_rate(1e4, 30.0, 1.0, None) == 30.0
    for bad in (1, 2.5, True, "x"):
        with pytest.raises(InputError, match="max_frames"):
            key_frame_rate(1.0, 30.0, 1.0, bad)


def test_cli_view_max_frames(tmp_path, capsys):
    html = tmp_path / "a.html"
    argv = ["paper_two_link", "--controller", "pd", "--duration", "2", "--html", str(html)]
    code, out, _ = run_view([*argv, "--max-frames", "11"], capsys)
    assert code == 0
    assert "2 s at 5 fps, lowered from 30 by --max-frames 11" in out[-1]
    fps, tracks = clips(commands(html.read_text()))["/meshcat/pd/arm/visuals/mass_payload_joint"]
    times, _ = tracks[".position"]
    assert fps == 5.0 and times.size == 11 and times[-1] / fps == pytest.approx(2.0)
    code, _, err = run_view([*argv, "--max-frames", "1"], capsys)
    assert code == 2 and len(err) == 1 and "--max-frames 1: must be" in err[0]


# -- a 44-joint arm within 25 MB -------------------------------------------------------


def _chain_module():
    return load_script(DATA / "make_chain_arm.py")


def _rotation(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    if axis == "y":
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def chain_origins(q) -> np.ndarray:
    """Link origins of the chain at q (joints 0.1 m apart along z, axes y, x, y, ...)."""
    rot, pos, out = np.eye(3), np.zeros(3), []
    for i, qi in enumerate(q):
        pos = pos + rot @ np.array([0.0, 0.0, 0.0 if i == 0 else 0.1])
        rot = rot @ _rotation("y" if i % 2 == 0 else "x", qi)
        out.append(pos)
    return np.array(out)


@pytest.mark.slow
def test_a_44_joint_arm_page_is_within_25_mb(tmp_path):
    urdf = _chain_module().write_chain_arm(tmp_path, joints=44, subdivisions=4)
    robot = load_robot(urdf)
    assert robot.nv == 44
    t, q, qd = synthetic(44, 20.0, amplitude=0.2)
    viewer = Viewer()
    viewer.add(robot, t, q, qd, label="a")
    viewer.add(robot, t, 1.02 * q, qd, label="b")
    path = viewer.write_html(tmp_path / "chain.html")
    size = path.stat().st_size
    # 40.2 MB before meshes were shared and key frames packed (docs/viewer.md)
    assert size < 25e6 and size < 6e6, f"{size / 1e6:.1f} MB"
    html = path.read_text()
    # the module mesh (2562 vertices) is in the page once: 176 parts draw it
    meshes = [
        c for _, c in raw_commands(html) if c["type"] == "set_object" and "/visuals/l" in c["path"]
    ]
    assert len(meshes) == 2 * 2 * 44  # two runs, arm and ghost
    positions = [
        m["object"]["geometries"][0]["data"]["attributes"]["position"]["array"] for m in meshes
    ]
    defined = [p for p in positions if "fsmcDef" in p]
    assert len(defined) == 1 and len(defined[0]["v"].data) == 2562 * 3 * 2
    assert sum("fsmcRef" in p for p in positions) == len(meshes) - 1
    anim = clips(commands(html))
    for label, qq in (("a", q), ("b", 1.02 * q)):
        fps, tracks = anim[f"/meshcat/{label}/arm/visuals/l43_0"]
        times, pos = tracks[".position"]
        assert times[-1] / fps == pytest.approx(20.0)
        for k in (0, 150, times.size - 1):
            theta = [np.interp(times[k] / fps, t, qq[:, j]) for j in range(44)]
            np.testing.assert_allclose(pos[k], chain_origins(theta)[43], atol=2e-5)


def test_a_result_of_a_user_urdf_named_like_a_known_robot_shows_that_file(tmp_path, two_link_robot):
    # A user's 'ur5.urdf' (here the two-link arm under that name) is not example-robot-data's
    # ur5: viewing its result must load the recorded file, not the known name.
    import shutil

    from fsmc_pin import simulate
    from fsmc_pin.control import make_controller
    from fsmc_pin.sim.trajectories import MultiSine
    from fsmc_pin.viz.base import robot_for_result

    shutil.copy(two_link_robot.urdf_path, tmp_path / "ur5.urdf")
    mine = load_robot(tmp_path / "ur5.urdf")
    assert mine.name == "ur5" and mine.nv == 2
    ctrl = make_controller("pd", mine, kp=100.0, kd=20.0)
    result = simulate(mine, ctrl, MultiSine([0.1, 0.2]), 0.01, q0=[0.1, 0.2])
    again = robot_for_result(result)
    assert again.urdf_path == mine.urdf_path and again.nv == 2
