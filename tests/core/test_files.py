"""Files (fsmc_pin.files): atomic writes, failures that keep the old file, stale temporary files.

The catalogue (tests/support/bad_inputs/cases_outputs.py) proves the one-line
refusals; this file checks what it cannot: a write replaces the whole file
with the usual permissions, the old content survives a failed write, and a
writer killed mid-save leaves a recognizable temporary file that the next
write removes. The names ``run`` writes are checked in tests/cli/test_run.py.
"""

from __future__ import annotations

import errno
import os
import signal
import stat
import subprocess
import sys
import textwrap

import pytest

import fsmc_pin.files as fio
from fsmc_pin.cli import main
from fsmc_pin.errors import InputError
from fsmc_pin.files import TEMP_MARKER, remove_stale_temps, write_atomic, write_json
from fsmc_pin.studies.scenarios import load_scenario
from tests.support.paths import ROOT


def _failing(err):
    def write(*_args):
        raise OSError(err, os.strerror(err))

    return write


# -- write_atomic ----------------------------------------------------------------


def test_write_atomic_replaces_whole_file_with_umask_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        path = write_atomic(tmp_path / "sub" / "a.txt", "first")
        write_atomic(path, b"second")
    finally:
        os.umask(old)
    assert path.read_bytes() == b"second"
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert [p.name for p in path.parent.iterdir()] == ["a.txt"]


def test_write_atomic_failure_keeps_old_content_and_no_temp_file(tmp_path):
    path = write_atomic(tmp_path / "a.txt", "old")
    with pytest.raises(TypeError):
        write_atomic(path, 123)  # not str/bytes: fails while writing
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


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
