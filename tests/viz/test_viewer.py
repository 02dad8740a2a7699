"""The meshcat viewer without a browser: geometry, key frames, HTML content, server, memory.

Poses are checked against the paper arms' closed-form forward kinematics
(the URDF comments: two-link angles from the horizontal about -y, SCARA
joint 2 about -z and joint 3 along -z, l1 = l2 = 1 m), decoded from the
commands inlined in the exported page, not against the viewer's own code.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fsmc_pin import load_robot
from fsmc_pin.cli import main
from fsmc_pin.errors import InputError
from fsmc_pin.viz import (
    Viewer,
    animation_times,
    check_animation_size,
    end_effector_frame,
    link_geometry,
    start_server,
    write_html,
)
from fsmc_pin.viz.scene import FRAME_BYTES
from tests.support import urdfs
from tests.support.paths import ROOT
from tests.support.viz_page import clips, commands, mesh_vertices, node_command, raw_commands


def two_link_tip(q):
    q = np.atleast_2d(q)
    x = np.cos(q[:, 0]) + np.cos(q[:, 0] + q[:, 1])
    z = np.sin(q[:, 0]) + np.sin(q[:, 0] + q[:, 1])
    return np.column_stack([x, np.zeros_like(x), z])


def scara_tip(q):
    q = np.atleast_2d(q)
    x = np.cos(q[:, 0]) + np.cos(q[:, 0] - q[:, 1])
    y = np.sin(q[:, 0]) + np.sin(q[:, 0] - q[:, 1])
    return np.column_stack([x, y, -q[:, 2]])


def synthetic(robot, duration=2.0, dt=1e-3):
    t = np.arange(0.0, duration + dt / 2, dt)
    n = robot.nv
    qd = np.column_stack([0.3 + 0.2 * np.sin((k + 1) * t + k) for k in range(n)])
    q = qd + 0.1 * np.exp(-2 * t)[:, None]
    return t, q, qd


# -- timing -----------------------------------------------------------------


def test_animation_times_end_exactly_at_duration_over_speed():
    frames, ts = animation_times(2.0, fps=30, speed=1.0)
    assert frames[0] == 0 and frames[-1] == 60 and frames.size == 61
    np.testing.assert_allclose(ts, np.arange(61) / 30)
    frames, ts = animation_times(1.0, fps=30, speed=0.7)  # 1/0.7 s = 42.857 frames
    assert frames[-1] == pytest.approx(30 / 0.7)
    assert frames[-2] == 42
    assert ts[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(np.diff(ts[:-1]), 0.7 / 30)


@pytest.mark.parametrize(
    "kwargs, match",
    [({"fps": 0}, "fps=0"), ({"speed": -1}, "speed=-1"), ({"fps": float("nan")}, "fps=nan")],
)
def test_animation_times_rejects_bad_options(kwargs, match):
    with pytest.raises(InputError, match=match):
        animation_times(1.0, **kwargs)


# -- link geometry ------------------------------------------------------------


def test_two_link_geometry_spans_the_paper_links(two_link_robot):
    geom = link_geometry(two_link_robot)
    names = [g.name for g in geom.geometryObjects]
    assert "mass_payload_joint" in names  # the 0.5 kg point mass
    data = two_link_robot.model.createData()
    gdata = geom.createData()
    q = np.array([0.4, -0.9])
    pin.forwardKinematics(two_link_robot.model, data, q)
    pin.updateGeometryPlacements(two_link_robot.model, data, geom, gdata)
    elbow = np.array([np.cos(q[0]), 0.0, np.sin(q[0])])
    tip = two_link_tip(q)[0]
    by_name = {g.name: gdata.oMg[i] for i, g in enumerate(geom.geometryObjects)}
    np.testing.assert_allclose(by_name["link_joint1_joint2"].translation, elbow / 2, atol=1e-12)
    np.testing.assert_allclose(
        by_name["link_joint2_tip"].translation, (elbow + tip) / 2, atol=1e-12
    )
    np.testing.assert_allclose(by_name["joint_joint2"].translation, elbow, atol=1e-12)
    np.testing.assert_allclose(by_name["mass_payload_joint"].translation, tip, atol=1e-12)
    # capsules are 1 m long (l1 = l2), along the link
    for name, (a, b) in {"link_joint1_joint2": (0, elbow), "link_joint2_tip": (elbow, tip)}.items():
        g = geom.geometryObjects[names.index(name)].geometry
        assert 2 * g.halfLength == pytest.approx(1.0)
        axis = by_name[name].rotation[:, 2]
        np.testing.assert_allclose(abs(axis @ (b - a)), 1.0, atol=1e-12)


def test_end_effector_frames(two_link_robot, scara_robot, ur5_robot):
    assert two_link_robot.model.frames[end_effector_frame(two_link_robot)].name == "payload"
    assert scara_robot.model.frames[end_effector_frame(scara_robot)].name == "link3"
    ur5 = ur5_robot
    assert ur5.model.frames[end_effector_frame(ur5)].name == "tool0"


def test_scara_geometry_has_quill_and_point_mass(scara_robot):
    geom = link_geometry(scara_robot)
    names = [g.name for g in geom.geometryObjects]
    assert "quill_joint3" in names and "mass_joint3" in names


def test_link_geometry_rejects_bad_radius(two_link_robot):
    with pytest.raises(InputError, match="radius"):
        link_geometry(two_link_robot, radius=-1.0)


# -- the exported page -------------------------------------------------------


@pytest.mark.parametrize("speed", [1.0, 2.0])
def test_html_key_frames_follow_closed_form_kinematics(two_link_robot, speed):
    t, q, qd = synthetic(two_link_robot, duration=2.0)
    viewer = Viewer()
    viewer.add(two_link_robot, t, q, qd, label="fsmc")
    viewer.add(two_link_robot, t, q * 0.8, qd, label="smc")
    html = viewer.static_html(fps=25, speed=speed)
    anim = clips(commands(html))
    for label, qa in (("fsmc", q), ("smc", q * 0.8)):
        for part, qq in (("arm", qa), ("ghost", qd)):
            fps, tracks = anim[f"/meshcat/{label}/{part}/visuals/mass_payload_joint"]
            assert fps == 25
            times, pos = tracks[".position"]
            # the animation lasts duration / speed
            assert times[-1] / fps == pytest.approx(2.0 / speed, abs=1e-9)
            t_sim = times / fps * speed
            expected = two_link_tip(
                np.column_stack([np.interp(t_sim, t, qq[:, j]) for j in range(2)])
            )
            np.testing.assert_allclose(pos, expected, atol=1e-5)  # float32 in the page


def test_html_scara_tip_and_paths(scara_robot):
    t, q, qd = synthetic(scara_robot, duration=1.0)
    viewer = Viewer()
    viewer.add(scara_robot, t, q, qd, label="a")
    html = viewer.static_html(fps=20)
    cmds = commands(html)
    fps, tracks = clips(cmds)["/meshcat/a/arm/visuals/mass_joint3"]
    times, pos = tracks[".position"]
    t_sim = times / fps
    expected = scara_tip(np.column_stack([np.interp(t_sim, t, q[:, j]) for j in range(3)]))
    np.testing.assert_allclose(pos, expected, atol=1e-5)
    # end-effector paths: actual and desired lines through the closed-form tips
    lines = {c["path"]: c for c in cmds if c["type"] == "set_object" and "path_" in c["path"]}
    assert set(lines) == {"/meshcat/a/path_actual", "/meshcat/a/path_desired"}
    for path, qq in (("/meshcat/a/path_actual", q), ("/meshcat/a/path_desired", qd)):
        geom = lines[path]["object"]["geometries"][0]
        arr = geom["data"]["attributes"]["position"]["array"]
        pts = np.frombuffer(arr.data, dtype=np.float32).reshape(-1, 3)
        tips = scara_tip(qq)
        # every drawn point lies on the closed-form path (within the 1 kHz sampling)
        dist = np.min(np.linalg.norm(pts[:, None, :] - tips[None, :, :], axis=2), axis=1)
        assert dist.max() < 1e-3
        np.testing.assert_allclose(pts[0], tips[0], atol=1e-5)
        np.testing.assert_allclose(pts[-1], tips[-1], atol=1e-5)


def test_html_is_self_contained(two_link_robot, tmp_path):
    t, q, qd = synthetic(two_link_robot, duration=0.5)
    viewer = Viewer()
    viewer.add(two_link_robot, t, q, qd)
    path = viewer.write_html(tmp_path / "a.html")
    html = path.read_text()
    assert "MeshCat.Viewer" in html and "fsmc-legend" in html
    # No URL the page would fetch: the only http(s) strings are XML namespace names.
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", html))
    assert urls <= {"http://www.w3.org/1999/xhtml"}, urls
    assert not re.search(r"<(script|link|img)[^>]+(src|href)\s*=", html)
    assert not list(tmp_path.glob(".a.html.*"))  # the atomic write left no temporary file


def test_runs_side_by_side_do_not_overlap(two_link_robot):
    t, q, qd = synthetic(two_link_robot, duration=0.5)
    viewer = Viewer()
    for label in ("a", "b", "c"):
        viewer.add(two_link_robot, t, q, qd, label=label)
    cmds = commands(viewer.static_html(fps=10))
    roots = {
        c["path"]: np.array(c["matrix"]).reshape(4, 4, order="F")[:3, 3]
        for c in cmds
        if c["type"] == "set_transform" and c["path"] in ("/meshcat/a", "/meshcat/b", "/meshcat/c")
    }
    xs = sorted(p[0] for p in roots.values())
    # the arm reaches 2 m along x: neighbours at least that far apart, evenly spaced
    assert np.diff(xs).min() > 2.0
    np.testing.assert_allclose(np.diff(xs), np.diff(xs)[0])


@pytest.mark.slow
def test_ur5_meshes_shared_and_size_for_20_s(tmp_path, ur5_robot):
    ur5 = ur5_robot
    t, q, qd = synthetic(ur5, duration=20.0, dt=2e-3)
    viewer = Viewer()
    viewer.add(ur5, t, q, qd, label="fsmc")
    viewer.add(ur5, t, q * 1.02, qd, label="smc")
    path = viewer.write_html(tmp_path / "ur5.html")
    size = path.stat().st_size
    assert size < 5e6, f"{size / 1e6:.1f} MB"  # 9.3 MB before meshes were shared and packed
    html = path.read_text()
    cmds = commands(html)
    visual, _ = ur5.geometry_models()
    for label in ("fsmc", "smc"):
        meshes = {
            c["path"].rsplit("/", 1)[-1]: c
            for c in cmds
            if c["type"] == "set_object" and c["path"].startswith(f"/meshcat/{label}/arm/visuals/")
        }
        assert set(meshes) == {g.name for g in visual.geometryObjects}
        for g in visual.geometryObjects:
            # the full visual mesh, where Pinocchio put it (its meshScale is in the tracks)
            drawn = mesh_vertices(meshes[g.name])
            loaded = np.asarray(g.geometry.vertices()) / np.asarray(g.meshScale)
            assert drawn.shape == loaded.shape and loaded.shape[0] > 500
            tol = 1.01 * (loaded.max(axis=0) - loaded.min(axis=0)) / 65534 + 1e-9
            assert np.all(np.abs(drawn - loaded) <= tol)
            attrs = meshes[g.name]["object"]["geometries"][0]["data"]["attributes"]
            assert "normal" not in attrs  # the page computes them
    # the second run's meshes refer to the first run's arrays: a few bytes each
    sizes = {c["path"]: n for n, c in raw_commands(html) if c["type"] == "set_object"}
    first = sum(n for p, n in sizes.items() if p.startswith("/meshcat/fsmc/arm/visuals/"))
    second = sum(n for p, n in sizes.items() if p.startswith("/meshcat/smc/arm/visuals/"))
    assert first > 1e6 and second < 0.01 * first
    fps, tracks = clips(cmds)["/meshcat/fsmc/arm/visuals/wrist_3_link_0"]
    assert tracks[".position"][0][-1] / fps == pytest.approx(20.0)


def test_write_html_from_results(tmp_path):
    from fsmc_pin.studies.scenarios import load_scenario

    scenario = load_scenario("paper_two_link")
    results = [scenario.run(label, duration=0.3) for label in ("pd", "ctc")]
    path = write_html(results, tmp_path / "r.html", fps=10)
    html = path.read_text()
    anim = clips(commands(html))
    assert {
        "/meshcat/pd/arm/visuals/mass_payload_joint",
        "/meshcat/ctc/ghost/visuals/mass_payload_joint",
    } <= set(anim)
    fps, tracks = anim["/meshcat/pd/arm/visuals/mass_payload_joint"]
    times, pos = tracks[".position"]
    r = results[0]
    q = np.column_stack([np.interp(times / fps, r.t, r.q[:, j]) for j in range(2)])
    np.testing.assert_allclose(pos, two_link_tip(q), atol=1e-5)
    with pytest.raises(InputError, match="2 labels for 1 results"):
        write_html(results[:1], tmp_path / "x.html", labels=["a", "b"])


# -- bad input -----------------------------------------------------------------


def test_add_rejects_bad_arrays(two_link_robot):
    viewer = Viewer()
    t = np.linspace(0, 1, 11)
    with pytest.raises(InputError, match=r"q: expected shape \(11, 2\)"):
        viewer.add(two_link_robot, t, np.zeros((11, 3)))
    q = np.zeros((11, 2))
    q[4, 1] = np.nan
    with pytest.raises(InputError, match="joint2 is nan at sample 4"):
        viewer.add(two_link_robot, t, q)
    with pytest.raises(InputError, match="increase"):
        viewer.add(two_link_robot, t[::-1], np.zeros((11, 2)))
    with pytest.raises(InputError, match="nothing to show"):
        Viewer().static_html()


# -- command line --------------------------------------------------------------


def test_cli_view_scenario_to_html(tmp_path, capsys):
    out = tmp_path / "two_link.html"
    code = main(
        ["view", "paper_two_link", "--controller", "pd", "--controller", "ctc",
         "--duration", "0.5", "--fps", "12", "--html", str(out)]
    )  # fmt: skip
    assert code == 0
    assert "wrote" in capsys.readouterr().out
    anim = clips(commands(out.read_text()))
    fps, tracks = anim["/meshcat/ctc/arm/visuals/mass_payload_joint"]
    assert fps == 12
    assert tracks[".position"][0][-1] / fps == pytest.approx(0.5)


def test_cli_view_result_files(tmp_path):
    from fsmc_pin.studies.scenarios import load_scenario

    r = load_scenario("paper_scara").run("pd", duration=0.2)
    r.save(tmp_path / "a.npz")
    assert main(["view", str(tmp_path / "a.npz"), "--html", str(tmp_path / "a.html")]) == 0
    assert "/meshcat/pd/arm/visuals/mass_joint3" in clips(
        commands((tmp_path / "a.html").read_text())
    )


@pytest.mark.parametrize(
    "argv, message",
    [
        (["view", "nothere.npz", "--html", "x.html"], "nothere.npz: no such result file"),
        (
            ["view", "paper_two_link", "--controller", "nope", "--html", "x.html"],
            "no controller 'nope'",
        ),
        (["view", "paper_two_link", "--fps", "0", "--html", "x.html"], "--fps 0"),
        (["view", "paper_two_link", "--duration", "-1", "--html", "x.html"], "--duration -1"),
    ],
)
def test_cli_view_errors_are_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "x.html").exists()


# -- the live server -----------------------------------------------------------


def _listening(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) listening on ``port``."""
    found = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, state = row.split()[1], row.split()[3]
            addr, p = local.split(":")
            if int(p, 16) == port and state == "0A":  # LISTEN
                found.add(addr)
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net/tcp")
def test_live_server_listens_on_loopback_only():
    proc, zmq_url, web_url = start_server()
    try:
        web_port = int(re.search(r":(\d+)/static/", web_url).group(1))
        zmq_port = int(zmq_url.rsplit(":", 1)[1])
        assert web_url.startswith("http://127.0.0.1:")
        assert zmq_url.startswith("tcp://127.0.0.1:")
        for port in (web_port, zmq_port):
            assert _listening(port) == {"0100007F"}, (port, _listening(port))
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net/tcp6")
def test_live_server_on_ipv6_loopback():
    proc, zmq_url, web_url = start_server("::1")
    try:
        assert web_url.startswith("http://[::1]:")
        assert zmq_url.startswith("tcp://127.0.0.1:")  # this process's client only
        web_port = int(re.search(r":(\d+)/static/", web_url).group(1))
        assert _listening(web_port) == {"00000000000000000000000001000000"}
    finally:
        proc.kill()
        proc.wait()


def test_start_server_rejects_bad_host():
    with pytest.raises(InputError, match="--host"):
        start_server("bad host; rm")


@pytest.mark.parametrize(
    "host, loopback",
    [("127.0.0.1", True), ("::1", True), ("[::1]", True), ("localhost", True),
     ("127.0.0.2", True), ("0.0.0.0", False), ("::", False), ("my-box.lan", False)],
)  # fmt: skip
def test_hosts_and_loopback(host, loopback):
    from fsmc_pin.viz.server import check_host, is_loopback

    assert is_loopback(check_host(host)) is loopback


def test_cli_view_checks_everything_before_simulating(tmp_path, monkeypatch, capsys):
    from fsmc_pin.studies.scenarios import Scenario

    runs = []
    monkeypatch.setattr(Scenario, "run", lambda self, label, **kw: runs.append(label))
    html = tmp_path / "o" / "x.html"
    for argv, message in [
        (["--speed", "1e-9"], "key frames"),
        (["--fps", "inf"], "--fps inf"),
        (["--duration", "inf"], "--duration inf"),
    ]:
        assert main(["view", "paper_two_link", *argv, "--html", str(html)]) == 2
        assert message in capsys.readouterr().err
    assert main(["view", "paper_two_link", "--host", "no way"]) == 2
    assert "--host 'no way'" in capsys.readouterr().err
    assert runs == [] and not html.parent.exists()


# -- the notebook example -------------------------------------------------------


def test_notebook_example_runs_and_shows_the_scene_inline(tmp_path, monkeypatch):
    import json

    from IPython.display import HTML

    nb = json.loads((ROOT / "examples/view_in_notebook.ipynb").read_text())
    code = ["".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code"]
    assert "DURATION = 5.0" in code[0]
    code[0] = code[0].replace("DURATION = 5.0", "DURATION = 0.5")  # keep the test fast
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(code[0], namespace)
    # the cell's value is its last expression: the inline viewer
    *body, last = code[1].strip().splitlines()
    exec("\n".join(body), namespace)
    cell = eval(last, namespace)
    assert isinstance(cell, HTML)
    assert "<iframe srcdoc=" in cell.data and "MeshCat.Viewer" in cell.data
    exec(code[2], namespace)
    assert (tmp_path / "two_link.html").is_file()


def test_a_mesh_in_millimetres_is_drawn_at_its_scale_once(tmp_path):
    # A 100 x 20 x 20 mm box (trimesh's own extents), scaled by 0.001 in the URDF, as
    # arms whose STL files are in millimetres ship. It must be drawn 0.1 m long, not
    # 0.1 mm: the vertices in the file's units, the scale applied once, by the track.
    import trimesh

    trimesh.creation.box(extents=(100.0, 20.0, 20.0)).export(tmp_path / "link.stl")
    mesh = '<mesh filename="link.stl" scale="0.001 0.001 0.001"/>'
    text = urdfs.robot(
        "mm",
        urdfs.link("base"),
        urdfs.link(
            "l1",
            urdfs.inertial(1, "0.05 0 0", diag=(1e-3, 1e-3, 1e-3)),
            f"<visual><geometry>{mesh}</geometry></visual>",
        ),
        urdfs.joint("j1", "base", "l1", axis="0 1 0", lower=-3, upper=3, effort=10, velocity=3),
    )
    urdfs.write(tmp_path, "mm.urdf", text)
    robot = load_robot(tmp_path / "mm.urdf")
    t, q, qd = synthetic(robot, duration=0.2)
    viewer = Viewer()
    viewer.add(robot, t, q, qd, label="a")
    cmds = commands(viewer.static_html())
    vertices = mesh_vertices(node_command(cmds, "arm/visuals/l1_0"))
    _, tracks = clips(cmds)["/meshcat/a/arm/visuals/l1_0"]
    scale = tracks[".scale"][1]
    np.testing.assert_allclose(scale, 0.001, rtol=1e-6)  # every key frame
    drawn = (vertices.max(axis=0) - vertices.min(axis=0)) * scale[0]
    np.testing.assert_allclose(drawn, [0.1, 0.02, 0.02], rtol=1e-4)


def test_key_frame_quaternions_and_constant_tracks(two_link_robot):
    from fsmc_pin.viz.animation import quaternions

    rng = np.random.default_rng(3)
    rotations = [pin.SE3.Random().rotation for _ in range(200)]
    rotations += [
        np.diag([1.0, -1.0, -1.0]),
        np.diag([-1.0, 1.0, -1.0]),
        np.diag([-1.0, -1.0, 1.0]),
    ]
    q = quaternions(np.array(rotations))
    for qi, r in zip(q, rotations):  # Pinocchio's (x, y, z, w), up to the sign
        ref = pin.Quaternion(r).coeffs()
        assert min(np.abs(qi - ref).max(), np.abs(qi + ref).max()) < 1e-12
    # a turn about z sampled densely: consecutive quaternions stay in one hemisphere
    angles = np.linspace(0.0, 4 * np.pi, 400) + rng.normal(0, 1e-3, 400)
    turn = quaternions(np.array([pin.exp3(np.array([0.0, 0.0, a])) for a in angles]))
    assert np.min(np.sum(turn[1:] * turn[:-1], axis=1)) > 0.99
    # the base plate never moves: two keys; the payload moves: every key frame
    t, qa, qd = synthetic(two_link_robot, duration=1.0)
    viewer = Viewer()
    viewer.add(two_link_robot, t, qa, qd, label="a")
    anim = clips(commands(viewer.static_html(fps=20)))
    _, plate = anim["/meshcat/a/arm/visuals/base_plate"]
    times, values = plate[".position"]
    assert times.tolist() == [0.0, 20.0] and np.all(values == values[0])
    _, payload = anim["/meshcat/a/arm/visuals/mass_payload_joint"]
    assert payload[".position"][0].size == 21 and payload[".quaternion"][1].shape == (21, 4)


# -- view: the animation's memory ------------------------------------------------------


def test_animation_memory_guard(monkeypatch):
    import fsmc_pin.viz.scene as scene

    monkeypatch.setattr(scene, "_available_memory", lambda: 1e9)
    frames = 1e9 / FRAME_BYTES / 2
    assert check_animation_size(20.0, 30.0, 1.0, 2) == pytest.approx(601.0)
    with pytest.raises(InputError, match=r"needs about 1\.2 GB, 1 GB available: raise --speed"):
        check_animation_size((frames * 1.2 - 1) / 30.0, 30.0, 1.0, 2)
    monkeypatch.setattr(scene, "_available_memory", lambda: None)  # unknown: no guard
    assert check_animation_size(20.0, 30.0, 1e-9) > 1e11


def test_available_memory_is_positive():
    import fsmc_pin.viz.scene as scene

    avail = scene._available_memory()
    assert avail is None or avail > 0
