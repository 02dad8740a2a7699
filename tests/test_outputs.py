"""Outputs (issue 11): atomic writes on failure, stale temporary files, flat names, checks first.

The catalogue (tests/bad_inputs/cases_outputs.py) proves the one-line
refusals; this file checks what it cannot: the old content survives a
failed write, a writer killed mid-save leaves a recognizable temporary file
that the next write removes, the names ``run`` writes, and that nothing is
simulated before every controller is built.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import fsmc_pin.files as fio
from fsmc_pin.cli import main
from fsmc_pin.cli.run import output_names
from fsmc_pin.errors import InputError
from fsmc_pin.files import TEMP_MARKER, remove_stale_temps, write_atomic, write_json
from fsmc_pin.sim.result import Result
from fsmc_pin.studies.scenarios import Scenario, load_scenario
from fsmc_pin.viz import check_animation_size
from fsmc_pin.viz.scene import FRAME_BYTES

ROOT = Path(__file__).resolve().parents[1]


def _failing(err):
    def write(*_args):
        raise OSError(err, os.strerror(err))

    return write


# -- write_atomic ----------------------------------------------------------------


@pytest.mark.parametrize(
    "err, reason",
    [
        (errno.ENOSPC, "no space left on device"),
        (errno.EACCES, "permission denied"),
        (errno.EROFS, "read-only file system"),
    ],
)
def test_a_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path, monkeypatch, err, reason):
    path = write_atomic(tmp_path / "x.npz", b"old")
    monkeypatch.setattr(fio, "_write_all", _failing(err))
    with pytest.raises(InputError) as info:
        write_atomic(path, b"new" * 1000)
    assert str(info.value) == f"{path}: {reason}"
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.npz"]


def test_a_failed_rename_leaves_no_temp(tmp_path, monkeypatch):
    def replace(*_args):
        raise OSError(errno.EXDEV, os.strerror(errno.EXDEV))

    monkeypatch.setattr(fio.os, "replace", replace)
    with pytest.raises(InputError, match="x.json: invalid cross-device link"):
        write_json(tmp_path / "x.json", {"a": 1})
    assert list(tmp_path.iterdir()) == []


def test_write_under_a_file_is_an_input_error(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(InputError, match=r"f/x.txt: (not a directory|file exists)"):
        write_atomic(tmp_path / "f" / "x.txt", "x")


def test_result_save_on_a_full_disk_leaves_nothing(tmp_path, monkeypatch):
    result = load_scenario("paper_two_link").run("pd", duration=0.02)
    monkeypatch.setattr(fio, "_write_all", _failing(errno.ENOSPC))
    with pytest.raises(InputError, match=r"r\.npz: no space left on device$"):
        result.save(tmp_path / "r.npz")
    assert list(tmp_path.iterdir()) == []


def test_run_on_a_full_disk_is_one_line_and_leaves_no_partial_file(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(fio, "_write_all", _failing(errno.ENOSPC))
    out = tmp_path / "o"
    code = main(["run", "paper_two_link", "--controller", "pd", "--duration", "0.02",
                 "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip().splitlines() == [
        f"fsmc-pin run: error: {out}/paper_two_link_pd.npz: no space left on device"
    ]
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]


# -- temporary files of killed writers -----------------------------------------------


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_temp_names_are_recognizable_and_carry_the_pid(tmp_path, monkeypatch):
    seen = []

    def spy(fd, data):
        seen.extend(p.name for p in tmp_path.iterdir())
        os.write(fd, data)

    monkeypatch.setattr(fio, "_write_all", spy)
    write_atomic(tmp_path / "a.npz", b"x")
    (name,) = seen
    assert name.startswith(f".a.npz{TEMP_MARKER}{os.getpid()}-")


@pytest.mark.subprocess
def test_stale_temps_of_the_same_target_are_removed(tmp_path):
    dead = tmp_path / f".a.npz{TEMP_MARKER}{_dead_pid()}-abc123"
    mine = tmp_path / f".a.npz{TEMP_MARKER}{os.getpid()}-live42"  # a writer still at work
    reused = tmp_path / f".a.npz{TEMP_MARKER}1-old999"  # PID 1 started after the file
    other = tmp_path / f".b.npz{TEMP_MARKER}{_dead_pid()}-abc123"  # another target's
    unrelated = tmp_path / ".a.npz.backup"
    for p in (dead, mine, reused, other, unrelated):
        p.write_bytes(b"partial")
    os.utime(reused, (1.0, 1.0))  # made in 1970, long before PID 1 started
    write_atomic(tmp_path / "a.npz", b"whole")
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["a.npz", mine.name, other.name, unrelated.name])
    assert remove_stale_temps(tmp_path / "b.npz") == [other]


_WRITER = """
import os, sys, time
import fsmc_pin.files as fio

def slow(fd, data):
    os.write(fd, data[: len(data) // 2])
    print("writing", flush=True)
    time.sleep(60)

fio._write_all = slow
fio.write_atomic(sys.argv[1], b"x" * 100000)
"""


@pytest.mark.subprocess
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_writer_killed_mid_save_leaves_a_temp_the_next_write_removes(tmp_path, sig):
    target = tmp_path / "r.npz"
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(_WRITER), str(target)],
        stdout=subprocess.PIPE,
        cwd=ROOT,
    )
    assert proc.stdout.readline().strip() == b"writing"
    proc.send_signal(sig)
    proc.wait(timeout=30)
    temps = [p.name for p in tmp_path.iterdir()]
    if sig == signal.SIGTERM and not temps:  # the writer cleaned up after itself
        return
    assert temps == [f".r.npz{TEMP_MARKER}{proc.pid}-{temps[0].rsplit('-', 1)[1]}"]
    write_atomic(target, b"whole")
    assert [p.name for p in tmp_path.iterdir()] == ["r.npz"]
    assert target.read_bytes() == b"whole"


# -- the names run writes ----------------------------------------------------------


def _scenario(tmp_path: Path, name: str, labels=("pd",)) -> Path:
    text = (ROOT / "fsmc_pin/studies/scenarios/paper_two_link.toml").read_text()
    text = text.replace('name = "paper_two_link"', f"name = {json.dumps(name)}", 1)
    for label in labels:
        text += f'\n[controllers."{label}"]\ncontroller = "pd"\nkp = 10.0\nkd = 5.0\n'
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "name, label, stem, summary_name",
    [
        ("../../../x", "../up/pd", "x_up_pd", "x_summary.json"),
        ("/tmp/fsmc-abs", "a/b", "tmp_fsmc-abs_a_b", "tmp_fsmc-abs_summary.json"),
        ("ok", ".hidden", "ok_hidden", "ok_summary.json"),
    ],
)
def test_run_writes_flat_files_inside_out(
    tmp_path, capsys, monkeypatch, name, label, stem, summary_name
):
    work = tmp_path / "a" / "b" / "c" / "work"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    scenario = _scenario(work, name, labels=[label])
    assert main(["run", str(scenario), "--controller", label, "--duration", "0.02",
                 "--out", "o", "--json"]) == 0  # fmt: skip
    captured = capsys.readouterr()
    assert "warning: names changed" in captured.err
    summary = json.loads(captured.out)
    files = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file())
    assert [f for f in files if not f.startswith("a/b/c/work/")] == []
    written = sorted(p.name for p in (work / "o").iterdir())
    assert written == sorted([f"{stem}.npz", summary_name])
    assert [p.is_file() for p in (work / "o").iterdir()] == [True, True]
    assert summary["controllers"][label]["result_file"] == f"o/{stem}.npz"
    assert Result.load(work / "o" / f"{stem}.npz").t[-1] == pytest.approx(0.02)


def test_output_names_refuse_collisions():
    assert output_names("s", ["pd", "a/b"]) == (
        "s_summary.json",
        {"pd": "s_pd.npz", "a/b": "s_a_b.npz"},
    )
    with pytest.raises(InputError, match="'a/b' and 'a_b' both give the result file s_a_b.npz"):
        output_names("s", ["a/b", "a_b"])
    with pytest.raises(InputError, match="controller label '/': not usable"):
        output_names("s", ["/"])


def test_every_controller_is_built_before_the_first_runs(tmp_path, monkeypatch, capsys):
    text = (ROOT / "fsmc_pin/studies/scenarios/paper_two_link.toml").read_text()
    text += '\n[controllers.bad]\ncontroller = "pd"\nkp = -1.0\nkd = 5.0\n'
    (tmp_path / "s.toml").write_text(text)
    runs = []
    monkeypatch.setattr(Scenario, "run", lambda self, label, **kw: runs.append(label))
    out = tmp_path / "o"
    argv = ["--controller", "pd", "--controller", "bad", "--duration", "0.02"]
    assert main(["run", str(tmp_path / "s.toml"), *argv, "--out", str(out)]) == 2
    assert main(["view", str(tmp_path / "s.toml"), *argv, "--html", str(out / "x.html")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all("controllers.bad" in line for line in err)
    assert runs == [] and not out.exists()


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
