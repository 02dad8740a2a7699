"""No file a compare, run, sweep or reproduce reads or writes is overwritten by another.

Every output is checked, before any work, against every input the command
reads and every other output of the same run (same path or same inode); all
scenarios' folders are checked before the first sample runs; the compare
folder is locked while a compare runs; a scenario path is compared resolved.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fsmc_pin.cli import main
from fsmc_pin.errors import InputError
from fsmc_pin.targets import Targets, same_file
from tests.support.paths import ROOT
from tests.support.two_link_scenario import two_link_scenario

PD = "[controllers.pd]\nkp = 55.0\nkd = 22.0\n"
QUICK = ["-c", "pd", "--samples", "2", "--duration", "0.1", "--workers", "1", "--no-progress"]


def _write(path: Path, *, name: str = "outputs_test", duration: float = 0.5) -> Path:
    path.write_text(
        two_link_scenario(name=name, description="two-link", duration=duration, controllers=PD)
    )
    return path


def _snapshot(root: Path) -> dict:
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return out


def _one_error(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1, err
    return err[0]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A folder with a scenario, a plugin file and a finished compare of both."""
    root = tmp_path_factory.mktemp("finished")
    _write(root / "s.toml")
    (root / "my_pd.py").write_text(
        "from fsmc_pin.control import PD\n\nclass MyPD(PD):\n    name = 'my_pd'\n"
    )
    cwd = os.getcwd()
    os.chdir(root)
    try:
        argv = ["compare", "s.toml", *QUICK, "-c", "my_pd.py:MyPD", "--out", "cmp"]
        assert main(argv) == 0
    finally:
        os.chdir(cwd)
    return root


TARGETS = [
    ("s.toml", "the scenario file"),
    ("my_pd.py", "code of controller"),
    ("cmp/leaderboard.md", "leaderboard.md"),
    ("cmp/leaderboard.json", "leaderboard.json"),
    ("cmp/compare.json", "compare.json"),
    ("cmp/iae_boxplots.png", "iae_boxplots.png"),
    ("cmp/iae_vs_chattering.png", "iae_vs_chattering.png"),
    ("cmp/outputs_test/summary.md", "summary.md"),
    ("cmp/outputs_test/summary.json", "summary.json"),
    ("cmp/outputs_test/manifest.json", "manifest.json"),
    ("cmp/outputs_test/samples.jsonl", "samples.jsonl"),
    ("cmp/outputs_test", "folder"),
    ("cmp/.compare.lock", ".compare.lock"),
    ("cmp/outputs_test/.lock", "outputs_test/.lock"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("doc", "what"), TARGETS, ids=[t[0] for t in TARGETS])
def test_a_doc_at_any_input_or_output_is_refused_and_changes_nothing(
    finished, doc, what, capsys, monkeypatch
):
    monkeypatch.chdir(finished)
    before = _snapshot(finished)
    capsys.readouterr()
    argv = ["compare", "s.toml", *QUICK, "-c", "my_pd.py:MyPD", "--out", "cmp", "--doc", doc]
    assert main(argv) == 2
    line = _one_error(capsys)
    assert line.startswith(f"fsmc-pin compare: error: --doc {doc}: is "), line
    assert what in line
    assert _snapshot(finished) == before


def test_a_hard_link_to_an_input_is_the_same_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "s.toml")
    os.link("s.toml", "linked.md")
    before = _snapshot(tmp_path)
    assert main(["compare", "s.toml", *QUICK, "--doc", "linked.md"]) == 2
    assert "scenario file" in _one_error(capsys)
    assert _snapshot(tmp_path) == before


def test_same_file_follows_links_and_spellings(tmp_path):
    (tmp_path / "a").write_text("x")
    os.symlink(tmp_path / "a", tmp_path / "b")
    assert same_file(tmp_path / "a", tmp_path / "b")
    assert same_file(tmp_path / "a", tmp_path / "sub" / ".." / "a")
    assert not same_file(tmp_path / "a", tmp_path / "c")
    targets = Targets()
    targets.read("input", tmp_path / "a")
    targets.write("out", tmp_path / "c")
    targets.check()  # no clash
    targets.write("other", tmp_path / "b")
    with pytest.raises(InputError, match="is also the input"):
        targets.check()


@pytest.mark.slow
def test_every_scenario_folder_is_checked_before_the_first_sample(tmp_path, capsys):
    out = tmp_path / "cmp"
    # The second scenario's folder holds a sweep of other controllers.
    assert main(["compare", "paper_scara", *QUICK, "--out", str(out)]) == 0
    before = _snapshot(tmp_path)
    capsys.readouterr()
    argv = ["compare", "paper_two_link", "paper_scara", *QUICK, "-c", "smc", "--out", str(out)]
    assert main(argv) == 2
    line = _one_error(capsys)
    assert "paper_scara holds a different sweep" in line, line
    # The first scenario did not run: its folder was never made.
    assert _snapshot(tmp_path) == before
    assert not (out / "paper_two_link").exists()


@pytest.mark.slow
def test_a_scenario_named_like_a_report_file_completes(tmp_path):
    scen = _write(tmp_path / "lj.toml", name="leaderboard.json")
    out = tmp_path / "cmp"
    assert main(["compare", str(scen), *QUICK, "--out", str(out)]) == 0
    rows = json.loads((out / "leaderboard.json").read_text())
    assert rows[0]["scenario"] == "leaderboard.json"
    assert (out / "leaderboard.json_scenario" / "manifest.json").is_file()


@pytest.mark.slow
def test_a_scenario_path_is_compared_resolved_on_resume(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "a.toml")
    (tmp_path / "sub").mkdir()
    assert main(["compare", "./a.toml", *QUICK, "--out", "cmp"]) == 0
    samples = tmp_path / "cmp" / "outputs_test" / "samples.jsonl"
    before = samples.read_bytes()
    for spelling in ("a.toml", "sub/../a.toml", str(tmp_path / "a.toml")):
        assert main(["compare", spelling, *QUICK, "--out", "cmp"]) == 0, capsys.readouterr().err
        assert samples.read_bytes() == before  # resumed: nothing ran again


@pytest.mark.slow
@pytest.mark.subprocess
def test_two_compares_at_once_one_is_refused_the_other_completes(tmp_path):
    for name in ("a", "b"):
        _write(tmp_path / f"{name}.toml", name=f"scen_{name}", duration=2.0)
    base = [sys.executable, "-m", "fsmc_pin.cli", "compare"]
    opts = ["-c", "pd", "-c", "smc", "--samples", "40", "--workers", "1", "--no-progress"]
    opts += ["--no-figures", "--out", "cmp"]
    first = subprocess.Popen(
        [*base, "a.toml", *opts], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        manifest = tmp_path / "cmp" / "scen_a" / "manifest.json"
        deadline = time.monotonic() + 120
        while not manifest.exists():  # the first compare holds the folder's lock by then
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < deadline, "the first compare never started"
            time.sleep(0.02)
        second = subprocess.run(
            [*base, "b.toml", *opts], cwd=tmp_path, capture_output=True, text=True, timeout=120
        )
        out, err = first.communicate(timeout=300)
    finally:
        first.kill()
        first.wait()
    assert first.returncode == 0, err
    assert second.returncode == 2, second.stderr
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "another compare is writing to this folder" in lines[0], lines
    assert not (tmp_path / "cmp" / "scen_b").exists()
    rows = json.loads((tmp_path / "cmp" / "leaderboard.json").read_text())
    assert {r["scenario"] for r in rows} == {"scen_a"}
    assert all(r["samples"] == 40 for r in rows)


@pytest.mark.parametrize("doc", ["arm.urdf", "box.stl"])
def test_a_doc_at_the_urdf_or_a_mesh_is_refused_and_changes_nothing(
    tmp_path, doc, capsys, monkeypatch
):
    import trimesh

    monkeypatch.chdir(tmp_path)
    urdf = (ROOT / "urdf" / "two_link_payload.urdf").read_text()
    visual = '<visual><geometry><mesh filename="box.stl"/></geometry></visual>'
    urdf = urdf.replace('<link name="base"/>', f'<link name="base">{visual}</link>', 1)
    assert visual in urdf
    (tmp_path / "arm.urdf").write_text(urdf)
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).export(tmp_path / "box.stl")
    scen = two_link_scenario(
        name="meshed", description="two-link", duration=0.5, controllers=PD, robot="arm.urdf"
    )
    (tmp_path / "s.toml").write_text(scen)
    before = _snapshot(tmp_path)
    assert main(["compare", "s.toml", *QUICK, "--out", "cmp", "--doc", doc]) == 2
    line = _one_error(capsys)
    assert line.startswith(f"fsmc-pin compare: error: --doc {doc}: is also "), line
    assert _snapshot(tmp_path) == before


def test_run_refuses_a_result_over_its_scenario_before_simulating(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # The summary file run writes is <name>_summary.json: here the scenario itself.
    _write(tmp_path / "x_summary.json", name="x")
    before = _snapshot(tmp_path)
    assert main(["run", "x_summary.json", "--controller", "pd", "--out", "."]) == 2
    assert "is also the scenario file" in _one_error(capsys)
    assert _snapshot(tmp_path) == before


def test_an_output_through_a_dangling_link_is_refused_before_work(tmp_path, capsys):
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling")
    for argv in (
        ["run", "paper_two_link", "--controller", "pd", "--out", str(tmp_path / "dangling")],
        ["run", "paper_two_link", "--out", str(tmp_path / "dangling" / "sub")],
        ["sweep", "paper_two_link", "-n", "1", "--out", str(tmp_path / "dangling")],
    ):
        assert main(argv) == 2
        assert "symbolic link to nothing" in _one_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dangling"]


def test_sweep_refuses_a_report_over_its_scenario(tmp_path, capsys):
    (tmp_path / "sw").mkdir()
    scen = _write(tmp_path / "sw" / "summary.md", name="x")
    before = _snapshot(tmp_path)
    argv = ["sweep", str(scen), "-n", "1", "--duration", "0.1", "--out", str(tmp_path / "sw")]
    assert main(argv) == 2
    assert "is also the scenario file" in _one_error(capsys)
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize(
    "doc", ["table3.json", "claims.md", "runs/x.md", "fig_iae.svg", "two_link_animation.html"]
)
def test_reproduce_refuses_a_doc_over_its_own_files(tmp_path, capsys, doc):
    out = tmp_path / "repro"
    assert main(["reproduce", "--quick", "--out", str(out), "--doc", str(out / doc)]) == 2
    assert "own files" in _one_error(capsys)
    assert not out.exists()
