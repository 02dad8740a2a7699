"""The robot-source registry (fsmc_pin.model.sources): built-ins as before, user sources, order."""

from __future__ import annotations

import importlib.metadata
import os
import shutil
from pathlib import Path

import pytest

from fsmc_pin import load_robot
from fsmc_pin.errors import RobotModelError
from fsmc_pin.files import check_regular_file
from fsmc_pin.model import sources
from fsmc_pin.model.example_robot_data import ROBOTS, example_robot_data_dir
from fsmc_pin.model.sources import (
    BUNDLED,
    ROBOT_SOURCES,
    RobotFile,
    RobotSource,
    available_robot_sources,
    known_robot_names,
    register_robot_source,
    resolve_robot_source,
    resolve_spec,
)
from tests.support.paths import ROOT

MY_ARM = ROOT / "examples" / "own_urdf" / "my_arm.urdf"


def _old_resolve_spec(spec):
    """resolve_spec as it was before the registry: one if-chain (the reference)."""
    text = os.fspath(spec)
    if text in BUNDLED:
        path = sources._bundled_dir() / BUNDLED[text]
        return text, path, [str(path.parent)]
    if text in ROBOTS:
        robots = example_robot_data_dir()
        path = robots / ROBOTS[text]
        if not path.is_file():
            raise RobotModelError(
                f"robot '{text}': {path.name} is missing from example-robot-data at {robots}"
            )
        return text, path, [str(robots.parent.parent)]
    looks_like_path = (
        text.endswith((".urdf", ".xml")) or os.sep in text or "/" in text or Path(text).exists()
    )
    if not looks_like_path:
        names = sorted(BUNDLED) + sorted(ROBOTS)
        raise RobotModelError(
            f"unknown robot '{text}': give a path to a .urdf file or one of " + ", ".join(names)
        )
    path = Path(text).expanduser()
    if not path.exists():
        raise RobotModelError(f"{path}: no such file")
    check_regular_file(path, "URDF file", error=RobotModelError)
    path = path.resolve()
    dirs = [str(p) for p in (path.parent, path.parent.parent, path.parent.parent.parent)]
    return path.stem, path, dirs


def _outcome(resolve, spec):
    try:
        return tuple(resolve(spec))
    except RobotModelError as exc:
        return ("error", str(exc))


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A folder with a URDF, a file without suffix, a folder and a FIFO; the working directory."""
    shutil.copy(MY_ARM, tmp_path / "my_arm.urdf")
    shutil.copy(MY_ARM, tmp_path / "noext")
    (tmp_path / "folder").mkdir()
    os.mkfifo(tmp_path / "fifo.urdf")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def registered():
    """Sources registered in a test are removed after it."""
    before = dict(ROBOT_SOURCES)
    yield
    ROBOT_SOURCES.clear()
    ROBOT_SOURCES.update(before)


SPECS = [
    *sorted(BUNDLED),
    *sorted(ROBOTS),
    "my_arm.urdf",
    "./my_arm.urdf",
    "noext",
    "folder",
    "fifo.urdf",
    "missing.urdf",
    "missing.xml",
    "a/b",
    "ur55",
    "Two_link_payload",
    "",
    "mylab:arm7",
    "package://x/y.urdf",
    "~/surely_not_here.urdf",
]


def test_every_built_in_spec_form_resolves_as_before(workdir):
    for spec in [*SPECS, str(workdir / "my_arm.urdf"), workdir / "my_arm.urdf"]:
        assert _outcome(resolve_spec, spec) == _outcome(_old_resolve_spec, spec), spec
    name, urdf, dirs = resolve_spec("ur5")
    assert (name, urdf.name, dirs) == ("ur5", "ur5_robot.urdf", [str(urdf.parents[4])])
    name, urdf, dirs = resolve_spec("scara3")
    assert (name, urdf.name, dirs) == ("scara3", "scara3.urdf", [str(urdf.parent)])
    assert isinstance(resolve_spec("my_arm.urdf"), RobotFile)


def test_load_robot_gives_the_same_robots(workdir):
    for spec, nv in [("two_link_payload", 2), ("scara3", 3), ("ur5", 6), ("my_arm.urdf", 3)]:
        robot = load_robot(spec)
        name, urdf, dirs = _old_resolve_spec(spec)
        assert (robot.name, robot.nv, Path(robot.urdf_path)) == (name, nv, urdf)
        assert robot.package_dirs[: len(dirs)] == dirs


def test_errors_are_today_s_one_lines(workdir, monkeypatch):
    names = ", ".join(sorted(BUNDLED) + sorted(ROBOTS))
    with pytest.raises(RobotModelError) as info:
        resolve_spec("ur55")
    assert str(info.value) == f"unknown robot 'ur55': give a path to a .urdf file or one of {names}"
    monkeypatch.setenv("EXAMPLE_ROBOT_DATA_MODEL_DIR", str(workdir / "folder"))
    assert _outcome(resolve_spec, "ur5") == _outcome(_old_resolve_spec, "ur5")
    assert "ur5_robot.urdf is missing from example-robot-data" in _outcome(resolve_spec, "ur5")[1]
    monkeypatch.setenv("EXAMPLE_ROBOT_DATA_MODEL_DIR", str(workdir / "nope"))
    assert _outcome(resolve_spec, "ur5") == _outcome(_old_resolve_spec, "ur5")
    assert _outcome(resolve_spec, "ur5")[1].endswith("nope: no such folder")


def test_built_ins_listed_in_order():
    rows = available_robot_sources()
    assert [s.name for s in rows] == ["bundled", "example-robot-data", "urdf"]
    assert all(s.origin == "built-in" for s in rows)
    assert known_robot_names() == sorted(BUNDLED) + sorted(ROBOTS)
    assert sources.ENTRY_POINT_GROUP == "fsmc_pin.robot_sources"
    assert resolve_robot_source("scara3").name == "bundled"
    assert resolve_robot_source("panda").name == "example-robot-data"
    assert resolve_robot_source("any/where.urdf").name == "urdf"


def test_a_registered_source_is_used(workdir, registered, cli):
    asked = []

    def mylab(spec):
        asked.append(spec)
        return workdir / f"{spec.partition(':')[2]}.urdf"

    shutil.copy(MY_ARM, workdir / "arm7.urdf")
    source = register_robot_source("mylab", mylab, names=lambda: ["mylab:arm7"])
    assert isinstance(source, RobotSource) and source.origin == "registered"
    assert resolve_robot_source("mylab:arm7") is source
    name, urdf, dirs = resolve_spec("mylab:arm7")
    assert (name, urdf) == ("arm7", (workdir / "arm7.urdf").resolve())
    assert dirs == [str(workdir), str(workdir.parent), str(workdir.parent.parent)]
    robot = load_robot("mylab:arm7")
    assert robot.nv == 3 and asked == ["mylab:arm7"] * 2
    assert known_robot_names()[-1] == "mylab:arm7"
    code, out, err = cli("info", "mylab:arm7")
    assert code == 0 and "arm7" in out, err
    with pytest.raises(RobotModelError) as info:
        resolve_spec("nolab:arm7")
    assert str(info.value).endswith(", ur5_limited, xarm7, z1, mylab:arm7, or mylab:...")
    code, _, err = cli("info", "mylab:arm8")
    assert code == 2
    assert err == (
        "fsmc-pin info: error: robot 'mylab:arm8' (source 'mylab'): "
        f"{workdir / 'arm8.urdf'}: no such file\n"
    )


def test_a_source_may_give_a_robot_file(workdir, registered):
    shared = workdir / "share"
    shared.mkdir()
    register_robot_source(
        "lab",
        lambda spec: RobotFile("lab_arm", workdir / "my_arm.urdf", [shared]),
        claims=lambda spec: spec.startswith("lab/"),
    )
    # a spec with a separator: the registered source is asked before the path
    assert resolve_spec("lab/arm") == RobotFile(
        "lab_arm", (workdir / "my_arm.urdf").resolve(), [str(shared)]
    )
    robot = load_robot("lab/arm")
    assert robot.name == "lab_arm" and robot.package_dirs[0] == str(shared)


def test_the_order_is_respected(workdir, registered):
    calls = []

    def greedy(spec):
        calls.append(("greedy", spec))
        return workdir / "my_arm.urdf"

    def second(spec):
        calls.append(("second", spec))
        return workdir / "noext"

    register_robot_source("greedy", greedy, claims=lambda spec: True)
    register_robot_source("second", second, claims=lambda spec: True)
    # built-in names first: never taken over
    assert resolve_spec("scara3") == _old_resolve_spec("scara3")
    assert resolve_spec("ur5") == _old_resolve_spec("ur5")
    # then the registered ones, in the order added, before a path
    assert resolve_spec("noext").name == "my_arm"
    assert resolve_spec("whatever").name == "my_arm"
    assert calls == [("greedy", "noext"), ("greedy", "whatever")]
    # registering again keeps the place
    register_robot_source("greedy", greedy, claims=lambda spec: spec == "only_this")
    assert [s.name for s in available_robot_sources()] == [
        "bundled",
        "example-robot-data",
        "greedy",
        "second",
        "urdf",
    ]
    assert resolve_spec("only_this").name == "my_arm" and resolve_spec("noext").name == "noext"


def test_register_refuses_built_in_and_bad_names(registered):
    for name in ("bundled", "example-robot-data", "urdf"):
        with pytest.raises(RobotModelError, match=f"'{name}' is a built-in robot source"):
            register_robot_source(name, lambda spec: spec)
    for name in ("", "a:b", " x", 3):
        with pytest.raises(RobotModelError, match="not a usable name"):
            register_robot_source(name, lambda spec: spec)
    with pytest.raises(RobotModelError, match="'x': load is not callable"):
        register_robot_source("x", "not a function")
    assert [s.name for s in available_robot_sources()] == ["bundled", "example-robot-data", "urdf"]


def test_a_source_s_own_failures_are_one_line(workdir, registered):
    def broken(spec):
        return {}[spec]

    register_robot_source("broken", broken)
    register_robot_source("badclaim", lambda spec: spec, claims=lambda spec: 1 / 0)
    with pytest.raises(RobotModelError) as info:
        resolve_spec("broken:x")
    text = str(info.value)
    assert text.startswith("robot source 'broken' (test_source_registry.py:")
    assert text.endswith("): load('broken:x'): KeyError: 'broken:x'")
    with pytest.raises(RobotModelError, match="'badclaim' .*claims\\('y'\\): ZeroDivisionError"):
        resolve_spec("y")
    ROBOT_SOURCES.pop("badclaim")
    register_robot_source("odd", lambda spec: 42)
    with pytest.raises(RobotModelError, match="load\\('odd:1'\\) returned int, not a path"):
        resolve_spec("odd:1")
    register_robot_source("dir", lambda spec: workdir / "folder")
    with pytest.raises(RobotModelError, match="source 'dir'\\): URDF file .* is a folder"):
        resolve_spec("dir:1")


PLUGIN = """
from pathlib import Path
from fsmc_pin.model.sources import RobotSource

HERE = Path(__file__).parent


def load(spec):
    return HERE / "my_arm.urdf"


listed = RobotSource("ignored", load)


def broken(spec):
    raise RuntimeError("no network")
"""


@pytest.fixture
def entry_points(workdir, monkeypatch):
    """Entry points of the group fsmc_pin.robot_sources, declared by a fake installed package."""
    (workdir / "ep_source_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(workdir))
    group = sources.ENTRY_POINT_GROUP
    eps = {
        name: importlib.metadata.EntryPoint(name, f"ep_source_plugin:{attr}", group)
        for name, attr in [("eplab", "load"), ("listed", "listed"), ("eperr", "broken")]
    }
    eps["missing"] = importlib.metadata.EntryPoint("missing", "no_such_module:load", group)
    eps["mylab"] = importlib.metadata.EntryPoint("mylab", "no_such_module:load", group)
    monkeypatch.setattr(sources, "_entry_points", lambda: eps)
    monkeypatch.setattr(sources, "_LOADED", {})
    return eps


def test_entry_point_sources(entry_points, workdir, registered):
    source = resolve_robot_source("eplab:arm")
    assert (source.name, source.origin) == ("eplab", "entry point")
    assert source.source == "ep_source_plugin:load (?)"
    assert resolve_spec("eplab:arm").urdf == (workdir / "my_arm.urdf").resolve()
    assert load_robot("listed:x").nv == 3  # a RobotSource, under its entry point's name
    # an entry point is loaded only for its own prefix: the broken ones were not
    assert set(sources._LOADED) == {
        ("eplab", "ep_source_plugin:load"),
        ("listed", "ep_source_plugin:listed"),
    }
    # a registered source of the same name is asked first
    register_robot_source("mylab", lambda spec: workdir / "noext")
    assert resolve_spec("mylab:arm").name == "noext"
    with pytest.raises(
        RobotModelError, match="'eperr' .*load\\('eperr:a'\\): RuntimeError: no net"
    ):
        resolve_spec("eperr:a")
    with pytest.raises(RobotModelError, match="entry point no_such_module:load of \\? cannot be"):
        resolve_spec("missing:a")
    with pytest.raises(RobotModelError) as info:
        resolve_spec("nowhere")
    assert str(info.value).endswith(
        "z1, or mylab:..., eperr:..., eplab:..., listed:..., missing:..."
    )


def test_init_keeps_a_registered_sources_spec_as_given(workdir, registered, cli):
    # A source that does not list its names: init must not take "mylab:arm7" for a
    # relative path and rewrite it against the --out folder.
    register_robot_source("mylab", lambda spec: workdir / "my_arm.urdf")
    out = workdir / "elsewhere" / "arm7.toml"
    (workdir / "elsewhere").mkdir()
    code, _, err = cli("init", "mylab:arm7", "--out", out)
    assert code == 0, err
    text = out.read_text()
    assert 'spec = "mylab:arm7"' in text and "robot source 'mylab'" in text
