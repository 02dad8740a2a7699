"""Outputs that would overwrite an input or another output of the same run (issue 22).

Every case is refused before any work, in one line naming both files, and
leaves the folder it names (``untouched``) as it found it: a ``--doc`` at
the scenario, a plugin's file, the leaderboard, a sweep's summary or
manifest; a result over the scenario; an ``--out`` through a dangling link;
a second compare of the same folder; a second scenario whose folder holds
another sweep (refused before the first scenario runs).
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from fsmc_pin.cli import main
from tests.support.two_link_scenario import two_link_scenario

from .case import Case

__all__ = ["CASES"]

_PD = "[controllers.pd]\nkp = 55.0\nkd = 22.0\n"
_QUICK = ["-c", "pd", "--samples", "1", "--duration", "0.05", "--workers", "1", "--no-progress"]
_PLUGIN = "from fsmc_pin.control import PD\n\nclass MyPD(PD):\n    name = 'my_pd'\n"

# Lock fds held for the "another compare is writing" case (closed at exit).
_HELD: list[int] = []


def _inputs(name: str = "clash") -> callable:
    """``in/s.toml`` (scenario ``name``) and ``in/p.py`` (a plugin) under ``work``."""

    def setup(work: Path) -> None:
        (work / "in").mkdir()
        text = two_link_scenario(name=name, description="clash", duration=0.05, controllers=_PD)
        (work / "in" / "s.toml").write_text(text)
        (work / "in" / "p.py").write_text(_PLUGIN)

    return setup


def _succeeds_in(work: Path, argv: list[str]) -> None:
    """Run ``fsmc-pin -q ARGV`` in the folder ``work``; it must succeed."""
    cwd = os.getcwd()
    os.chdir(work)
    try:
        assert main(["-q", *argv]) == 0
    finally:
        os.chdir(cwd)


def _compared(*more: str):
    """``in/`` as :func:`_inputs`, then a finished compare of in/s.toml into ``o``."""

    def setup(work: Path) -> None:
        _inputs()(work)
        _succeeds_in(work, ["compare", "in/s.toml", *_QUICK, *more, "--out", "o"])

    return setup


def _locked(work: Path) -> None:
    """``in/`` and a compare lock on ``o`` held by 'another process' (an fd of this one)."""
    _inputs()(work)
    (work / "o").mkdir()
    fd = os.open(work / "o" / ".compare.lock", os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    _HELD.append(fd)


def _scara_swept(work: Path) -> None:
    """``o/paper_scara`` holds a compare's sweep of pd only."""
    _succeeds_in(work, ["compare", "paper_scara", *_QUICK, "--out", "o"])


def _dangling(work: Path) -> None:
    os.symlink(work / "nowhere", work / "link")


def _run_over_scenario(work: Path) -> None:
    (work / "in").mkdir()
    text = two_link_scenario(name="x", description="clash", duration=0.05, controllers=_PD)
    (work / "in" / "x_summary.json").write_text(text)


def _compare(*extra: str) -> list[str]:
    return ["compare", "in/s.toml", *_QUICK, *extra]


CASES = [
    Case(
        "clash_compare_doc_is_the_scenario",
        _compare("--out", "o", "--doc", "in/s.toml"),
        setup=_inputs(),
        match=r"--doc in/s\.toml: is also the scenario file",
        untouched="in",
    ),
    Case(
        "clash_compare_doc_is_a_plugin_file",
        _compare("-c", "in/p.py:MyPD", "--out", "o", "--doc", "in/p.py"),
        setup=_inputs(),
        match=r"--doc in/p\.py: is also the code of controller 'in/p\.py:MyPD'",
        untouched="in",
    ),
    Case(
        "clash_compare_doc_is_the_leaderboard",
        _compare("--out", "o", "--doc", "o/leaderboard.md"),
        setup=_compared(),
        match=r"--doc o/leaderboard\.md: is also where leaderboard\.md is written",
        untouched="o",
    ),
    Case(
        "clash_compare_doc_is_compare_json_not_yet_written",
        _compare("--out", "o", "--doc", "o/compare.json"),
        setup=_inputs(),
        match=r"is also where compare\.json is written",
        untouched="o",
    ),
    Case(
        "clash_compare_doc_is_a_sweep_summary",
        _compare("--out", "o", "--doc", "o/clash/summary.md"),
        setup=_compared(),
        match=r"is also where clash/summary\.md is written",
        untouched="o",
    ),
    Case(
        "clash_compare_doc_is_a_sweep_manifest",
        _compare("--out", "o", "--doc", "o/clash/manifest.json"),
        setup=_compared(),
        match=r"is also where clash/manifest\.json is written",
        untouched="o",
    ),
    Case(
        "clash_compare_doc_is_a_future_sweep_folder",
        _compare("--out", "o", "--doc", "o/clash"),
        setup=_inputs(),
        match=r"--doc o/clash: is also the sweep folder of 'clash'",
        untouched="o",
    ),
    Case(
        "clash_compare_scenario_folder_is_an_input",
        ["compare", "o/clash", *_QUICK, "--out", "o"],
        setup=lambda work: (
            (work / "o").mkdir(),
            (work / "o" / "clash").write_text(
                two_link_scenario(name="clash", description="c", duration=0.05, controllers=_PD)
            ),
        ),
        match=r"o/clash: is a file, not a folder",
        untouched="o",
    ),
    Case(
        "clash_compare_folder_locked_by_another_compare",
        _compare("--out", "o"),
        setup=_locked,
        match=r"--out o: another compare is writing to this folder",
        untouched="o",
    ),
    Case(
        "clash_compare_second_scenario_folder_holds_another_sweep",
        ["compare", "paper_two_link", "paper_scara", *_QUICK, "-c", "smc", "--out", "o"],
        setup=_scara_swept,
        match=r"--out o/paper_scara holds a different sweep \(controllers",
        untouched="o",
    ),
    Case(
        "clash_run_result_is_the_scenario",
        ["run", "in/x_summary.json", "--controller", "pd", "--out", "in"],
        setup=_run_over_scenario,
        match=r"--out in/x_summary\.json: is also the scenario file of 'x'",
        untouched="in",
    ),
    Case(
        "clash_run_out_is_a_dangling_link",
        ["run", "paper_two_link", "--controller", "pd", "--duration", "0.05", "--out", "link"],
        setup=_dangling,
        match=r"--out link: is a symbolic link to nothing",
    ),
    Case(
        "clash_compare_out_under_a_dangling_link",
        ["compare", "paper_two_link", *_QUICK, "--out", "link/o"],
        setup=_dangling,
        match=r"--out link/o: link is a symbolic link to nothing",
    ),
    Case(
        "clash_sweep_report_is_the_scenario",
        ["sweep", "in/summary.md", "-n", "1", "--duration", "0.05", "--out", "in"],
        setup=lambda work: (
            (work / "in").mkdir(),
            (work / "in" / "summary.md").write_text(
                two_link_scenario(name="x", description="c", duration=0.05, controllers=_PD)
            ),
        ),
        match=r"--out in/summary\.md: is also the scenario file",
        untouched="in",
    ),
    Case(
        "clash_reproduce_doc_is_its_own_json",
        ["reproduce", "--quick", "--out", "r", "--doc", "r/table3.json"],
        match=r"--doc r/table3\.json: is where the study writes one of its own files",
        untouched="r",
    ),
]
