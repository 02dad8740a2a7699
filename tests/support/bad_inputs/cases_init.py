"""``fsmc-pin init``: bad robots, options and output targets (docs/arms.md, "fsmc-pin init").

``--out`` never replaces an existing file without ``--force``, never the
URDF it reads even with it, and a refusal leaves the working folder as it
found it (no partial, no temporary file).
"""

from __future__ import annotations

import shutil
from pathlib import Path

from tests.support.paths import ROOT

from .case import Case

__all__ = ["CASES"]

MY_ARM = ROOT / "examples" / "own_urdf" / "my_arm.urdf"


def _existing(work: Path) -> None:
    (work / "s.toml").write_text("keep me\n")


def _urdf(work: Path) -> None:
    shutil.copy(MY_ARM, work / "arm.urdf")


def _folder(work: Path) -> None:
    (work / "d").mkdir()


CASES = [
    Case("init_unknown_robot", ["init", "no_such_arm"], match="unknown robot 'no_such_arm'"),
    Case(
        "init_out_exists",
        ["init", "two_link_payload", "-c", "pd", "--out", "s.toml"],
        setup=_existing,
        match=r"s\.toml: the file exists; give --force",
    ),
    Case(
        "init_out_over_its_urdf",
        ["init", "arm.urdf", "-c", "pd", "--out", "arm.urdf", "--force"],
        setup=_urdf,
        match="--out arm.urdf: is also the ROBOT",
    ),
    Case(
        "init_out_is_a_folder",
        ["init", "two_link_payload", "-c", "pd", "--out", "d"],
        setup=_folder,
        match="is a folder",
        untouched="d",
    ),
    Case("init_unknown_controller", ["init", "ur5", "-c", "no_such_law"], match="no_such_law"),
    Case(
        "init_nan_duration",
        ["init", "ur5", "--duration", "nan"],
        match="--duration nan: must be a finite number",
    ),
    Case(
        "init_bandwidth_above_nyquist",
        ["init", "ur5", "-c", "pd", "--dt", "0.1", "--bandwidth", "10"],
        match="Nyquist",
    ),
    Case(
        "init_lock_unknown_joint",
        ["init", "ur5", "-c", "pd", "--lock", "no_such_joint"],
        match="no_such_joint",
    ),
]
