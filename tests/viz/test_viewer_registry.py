"""The viewer registry (fsmc_pin.viz.registry): built-ins, registered backends, entry points."""

from __future__ import annotations

import importlib.metadata
import itertools
import uuid
from pathlib import Path

import pytest

from fsmc_pin.errors import InputError
from fsmc_pin.viz import (
    VIEWERS,
    BaseViewer,
    HtmlViewer,
    Viewer,
    available_viewers,
    make_viewer,
    register_viewer,
    registry,
    resolve_viewer,
)


class Dummy(BaseViewer):
    """A backend that keeps what it is given: the runs, the play and write calls."""

    live = True
    made: list = []
    url = None

    def __init__(self, *, max_frames=1800, spacing=None):
        super().__init__(max_frames=max_frames, spacing=spacing)
        self.max_frames = max_frames
        self.played = None
        self.closed = False
        Dummy.made.append(self)

    def play(self, *, fps=30.0, speed=1.0, host=None, port=None):
        self.played = {"fps": fps, "speed": speed, "host": host, "port": port}
        return self.url

    def write_html(self, path, *, fps=30.0, speed=1.0):
        path = Path(path)
        path.write_text(f"dummy: {', '.join(r.label for r in self.runs)} at {fps:g} fps\n")
        return path

    def close(self):
        self.closed = True


@pytest.fixture
def dummy():
    """``Dummy`` registered as ``dummy`` for one test."""
    Dummy.made = []
    register_viewer("dummy", Dummy)
    yield Dummy
    VIEWERS.pop("dummy", None)
    Dummy.url = None


@pytest.fixture(scope="module")
def result_file(tmp_path_factory):
    from fsmc_pin.studies.scenarios import load_scenario

    path = tmp_path_factory.mktemp("results") / "pd.npz"
    load_scenario("paper_two_link").run("pd", duration=0.1).save(path)
    return path


def test_built_ins_are_listed():
    rows = {b.name: b for b in available_viewers()}
    assert list(rows)[:2] == ["meshcat", "html"]
    assert rows["meshcat"].factory is Viewer and rows["meshcat"].origin == "built-in"
    assert rows["html"].factory is HtmlViewer and rows["html"].origin == "built-in"
    assert all(rows[n].doc for n in ("meshcat", "html"))
    assert registry.DEFAULT_VIEWER == "meshcat"
    assert registry.ENTRY_POINT_GROUP == "fsmc_pin.viewers"
    assert isinstance(make_viewer(), Viewer) and Viewer.live
    page = make_viewer("html", max_frames=10)
    assert type(page) is HtmlViewer and not page.live and page._max_frames == 10


def test_a_registered_viewer_is_made_by_the_api(dummy):
    assert resolve_viewer("dummy").origin == "registered"
    assert "dummy" in [b.name for b in available_viewers()]
    viewer = make_viewer("dummy", max_frames=7)
    assert isinstance(viewer, Dummy) and viewer.max_frames == 7


def test_the_cli_gives_the_run_to_a_registered_viewer(dummy, result_file, tmp_path, cli):
    out = tmp_path / "x.dummy"
    code, stdout, err = cli("view", result_file, "--viewer", "dummy", "--html", out, "--fps", 12)
    assert code == 0, err
    (viewer,) = dummy.made
    assert viewer.labels == ["pd"] and viewer.max_frames == 1800
    (run,) = viewer.runs
    assert run.robot.name == "two_link_payload" and run.q.shape == (101, 2) and run.ghost
    assert out.read_text() == "dummy: pd at 12 fps\n"
    assert stdout.startswith(f"wrote {out} (0.0 MB, 0.1 s at 12 fps)")


def test_a_live_registered_viewer_that_shows_the_runs_itself(dummy, result_file, cli):
    code, stdout, err = cli("view", result_file, "--viewer", "dummy", "--no-ghost", "--speed", 2)
    assert code == 0, err
    (viewer,) = dummy.made
    assert viewer.played == {"fps": 30.0, "speed": 2.0, "host": "127.0.0.1", "port": None}
    assert not viewer.runs[0].ghost and viewer.closed
    assert stdout == "dummy viewer: showed pd (0.1 s)\n"


def test_a_live_registered_viewer_with_a_url_is_served_until_ctrl_c(
    dummy, result_file, cli, monkeypatch
):
    from fsmc_pin.cli import view

    def interrupt(seconds):
        raise KeyboardInterrupt

    monkeypatch.setattr(view.time, "sleep", interrupt)
    dummy.url = "http://127.0.0.1:9/dummy"
    code, stdout, err = cli("view", result_file, "--viewer", "dummy", "--port", 7999)
    assert code == 0, err
    (viewer,) = dummy.made
    assert viewer.played["port"] == 7999 and viewer.closed
    assert stdout.splitlines() == [
        "dummy viewer: http://127.0.0.1:9/dummy",
        "runs: pd (ghost and dark line: desired); 0.1 s at 30 fps",
        "press Ctrl-C to stop the server",
    ]


@pytest.mark.slow
def test_html_backend_writes_the_same_page_as_the_default(result_file, tmp_path, cli, monkeypatch):
    pages = []
    for extra in ([], [], ["--viewer", "meshcat"], ["--viewer", "html"]):
        counter = itertools.count()  # meshcat names objects by uuid1: the same names each time
        monkeypatch.setattr(uuid, "uuid1", lambda *a, c=counter: uuid.UUID(int=next(c)))
        out = tmp_path / f"page{len(pages)}.html"
        code, stdout, err = cli("view", result_file, "--html", out, *extra)
        assert code == 0, err
        assert stdout == f"wrote {out} (0.9 MB, 0.1 s at 30 fps)\n"
        pages.append(out.read_bytes())
    # The first page of a process names the robot's geometry, which later pages reuse.
    assert pages[1] == pages[2] == pages[3]


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["--viewer", "nope", "--html", "x.html"],
            "unknown viewer 'nope': known are html, meshcat",
        ),
        (["--viewer", "html"], "viewer 'html' has no live view: give --html FILE"),
        (["--viewer", ""], "viewer name '' is not a non-empty string"),
    ],
)
def test_bad_viewer_refused_in_one_line_before_simulating(
    argv, message, cli, tmp_path, monkeypatch
):
    from fsmc_pin.studies.scenarios import Scenario

    runs = []
    monkeypatch.setattr(Scenario, "run", lambda self, label, **kw: runs.append(label))
    monkeypatch.chdir(tmp_path)
    code, out, err = cli("view", "paper_two_link", *argv)
    assert code == 2  # as every other bad input of the command line
    assert err == f"fsmc-pin view: error: {message}\n"
    assert runs == [] and out == "" and not (tmp_path / "x.html").exists()


def test_a_viewer_that_writes_no_html_is_refused_for_html(cli, tmp_path):
    class LiveOnly(BaseViewer):
        live = True

        def play(self, **kwargs):
            return None

    register_viewer("live_only", LiveOnly)
    try:
        code, _, err = cli("view", "paper_two_link", "--viewer", "live_only", "--html", "x.html")
    finally:
        VIEWERS.pop("live_only")
    assert code == 2
    assert err == "fsmc-pin view: error: --html: viewer 'live_only' does not write HTML files\n"


def test_register_viewer_refuses_bad_names_and_built_ins():
    with pytest.raises(InputError, match="'meshcat' is a built-in viewer"):
        register_viewer("meshcat", Dummy)
    with pytest.raises(InputError, match="not a usable name"):
        register_viewer("a:b", Dummy)
    with pytest.raises(InputError, match="not callable"):
        register_viewer("x", 3)
    assert register_viewer("meshcat", Viewer) is Viewer  # the built-in itself: no change
    assert "x" not in VIEWERS and "a:b" not in VIEWERS


def test_register_viewer_as_a_decorator():
    @register_viewer("decorated")
    def factory(*, max_frames):
        return Dummy(max_frames=max_frames)

    try:
        assert VIEWERS["decorated"] is factory
        assert isinstance(make_viewer("decorated", max_frames=None), Dummy)
    finally:
        VIEWERS.pop("decorated")


PLUGIN = '''
from fsmc_pin.viz import HtmlViewer


class EpViewer(HtmlViewer):
    """A page with a note."""


def broken(*, max_frames):
    raise RuntimeError("no display")


def not_a_viewer(*, max_frames):
    return 42
'''


@pytest.fixture
def entry_points(tmp_path, monkeypatch):
    """Entry points of the group fsmc_pin.viewers, declared by a fake installed package."""
    (tmp_path / "ep_viewer_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    group = registry.ENTRY_POINT_GROUP
    eps = {
        name: importlib.metadata.EntryPoint(name, f"ep_viewer_plugin:{attr}", group)
        for name, attr in [("ep", "EpViewer"), ("broken", "broken"), ("notviewer", "not_a_viewer")]
    }
    eps["missing"] = importlib.metadata.EntryPoint("missing", "no_such_module:X", group)
    monkeypatch.setattr(registry, "_entry_points", lambda: eps)
    return eps


def test_an_entry_point_viewer_is_found_by_name(entry_points, result_file, tmp_path, cli):
    backend = resolve_viewer("ep")
    assert backend.origin == "entry point" and backend.source == "ep_viewer_plugin:EpViewer (?)"
    assert backend.doc == "A page with a note."
    out = tmp_path / "ep.html"
    code, stdout, err = cli("view", result_file, "--viewer", "ep", "--html", out)
    assert code == 0, err
    assert out.read_text().startswith("<!DOCTYPE html>")
    with pytest.raises(InputError, match="known are broken, ep, html, meshcat, missing, notviewer"):
        resolve_viewer("nope")


def test_an_entry_point_viewer_s_failures_are_one_line(entry_points, cli):
    code, _, err = cli("view", "paper_two_link", "--viewer", "broken", "--html", "x.html")
    assert code == 2
    assert err.startswith("fsmc-pin view: error: viewer 'broken' (ep_viewer_plugin.py:")
    assert err.endswith("): factory: RuntimeError: no display\n")
    with pytest.raises(InputError, match="returned int, not a fsmc_pin.viz.base.BaseViewer"):
        make_viewer("notviewer")
    with pytest.raises(InputError, match="entry point no_such_module:X of \\? cannot be loaded"):
        resolve_viewer("missing")


def test_a_registered_viewer_s_own_failure_names_its_file_and_line(
    dummy, result_file, cli, monkeypatch
):
    def fail(self, **kwargs):
        raise ValueError("boom")

    monkeypatch.setattr(dummy, "play", fail)
    code, _, err = cli("view", result_file, "--viewer", "dummy")
    assert code == 2 and err.count("\n") == 1
    where = "tests/viz/test_viewer_registry.py:"
    assert err.startswith(f"fsmc-pin view: error: viewer 'dummy' ({where}")
    assert err.endswith("): play: ValueError: boom\n")
    assert dummy.made[0].closed
