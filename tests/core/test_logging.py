"""The library talks through `logging`; -v / -q / --progress decide what reaches stderr."""

from __future__ import annotations

import ast
import logging
import re
from pathlib import Path

import pytest

import fsmc_pin
from fsmc_pin.cli import main
from fsmc_pin.log import PROGRESS, ElapsedLog, progress_wanted

PACKAGE = Path(fsmc_pin.__file__).parent
# The command line may write to its own streams; the meshcat server is a
# script run in a child process whose stdout is its protocol.
WRITERS_ALLOWED = ("cli/", "viz/server.py")
LINE = re.compile(r"^\[\s*\d+\.\d s\] ")


def _prints(path: Path) -> list[int]:
    tree = ast.parse(path.read_text(), filename=str(path))
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "print"
    ]


def test_the_library_never_prints():
    offenders = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel.startswith(WRITERS_ALLOWED):
            continue
        lines = _prints(path)
        if lines:
            offenders[rel] = lines
    assert offenders == {}, f"print() in the library (use logging, fsmc_pin.log): {offenders}"


def test_progress_wanted_follows_the_terminal():
    class Stream:
        def __init__(self, tty):
            self.tty = tty

        def isatty(self):
            return self.tty

    assert progress_wanted(None, Stream(True)) is True
    assert progress_wanted(None, Stream(False)) is False
    assert progress_wanted(True, Stream(False)) is True
    assert progress_wanted(False, Stream(True)) is False
    assert progress_wanted(None, object()) is False


def test_elapsed_log_goes_to_the_progress_logger(caplog):
    with caplog.at_level(logging.INFO, logger=PROGRESS.name):
        ElapsedLog().say("hello")
    (rec,) = [r for r in caplog.records if r.name == PROGRESS.name]
    assert LINE.match(rec.getMessage()) and rec.getMessage().endswith("hello")


def _reproduce(tmp_path, capsys, *flags):
    out = tmp_path / "r"
    argv = [*flags, "reproduce", "--quick", "--duration", "0.3", "--workers", "1", "--no-html"]
    rc = main([*argv, "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    return cap


@pytest.fixture(scope="module")
def _warm():
    """Compile once, so that the three reproductions below are quick."""
    from fsmc_pin.sim import compiled

    compiled.warm_up()


@pytest.mark.slow
def test_progress_is_off_when_stderr_is_not_a_terminal(tmp_path, capsys, _warm):
    cap = _reproduce(tmp_path, capsys)  # pytest's captured stderr is not a terminal
    assert cap.err == ""
    assert "| IAE FSMC |" in cap.out  # the results went to stdout


@pytest.mark.slow
def test_progress_when_asked_reaches_stderr_line_by_line(tmp_path, capsys, _warm):
    cap = _reproduce(tmp_path, capsys, "--progress")
    lines = cap.err.splitlines()
    assert any("compiling the closed loop" in ln for ln in lines)
    assert any(re.search(r"\d+/\d+ two_link", ln) for ln in lines)
    assert lines[-1].endswith(tuple("0123456789")) or "done in" in lines[-1]
    assert all(LINE.match(ln) for ln in lines), lines[:3]


@pytest.mark.slow
def test_quiet_silences_progress_even_when_asked(tmp_path, capsys, _warm):
    cap = _reproduce(tmp_path, capsys, "-q", "--progress")
    assert cap.err == ""


def test_quiet_info_prints_only_its_answer(capsys):
    assert main(["-q", "info", "two_link_payload"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and "two_link_payload" in cap.out


@pytest.mark.parametrize("flag", ["-q", "-v", "-vv"])
def test_a_refusal_stays_one_line_whatever_the_verbosity(capsys, flag):
    assert main([flag, "info", "no_such_robot_xyz"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("fsmc-pin info: error: "), err


def test_quiet_and_verbose_exclude_each_other(capsys):
    assert main(["-q", "-v", "info", "two_link_payload"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "not allowed with" in err[0]


def test_verbose_shows_library_notes_and_logging_is_restored(capsys):
    root = logging.getLogger("fsmc_pin")
    before = (root.level, list(root.handlers), root.propagate, PROGRESS.level)
    assert main(["-v", "info", "two_link_payload"]) == 0
    capsys.readouterr()
    assert (root.level, list(root.handlers), root.propagate, PROGRESS.level) == before


def test_warnings_are_one_prefixed_line(tmp_path, capsys):
    from tests.support.two_link_scenario import two_link_scenario

    path = tmp_path / "s.toml"
    text = two_link_scenario(
        name="s",
        description="d",
        duration=0.05,
        controllers='[controllers."p d"]\ncontroller = "pd"\nkp = 5.0\nkd = 1.0\n',
    )
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == ["fsmc-pin run: warning: names changed to stay flat in --out: 'p d' -> 'p_d'"]
    assert main(["-q", "run", str(path), "--out", str(tmp_path / "o2")]) == 0
    assert capsys.readouterr().err == ""
