"""Where robots come from: a robot *spec* resolved to a URDF file and its package folders.

A spec is a bundled name (``"two_link_payload"``, ``"scara3"``), the name of
a fixed-base arm shipped by example-robot-data (``"ur5"``, ``"panda"``, see
:mod:`.example_robot_data`), or a path to a ``.urdf`` file.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..errors import RobotModelError
from ..files import check_regular_file
from .example_robot_data import ROBOTS, example_robot_data_dir, example_robot_data_names

__all__ = [
    "BUNDLED",
    "bundled_robot_names",
    "known_robot_names",
    "resolve_spec",
    "search_dirs",
]

#: The paper's arms, shipped with fsmc_pin: name -> file in the bundled urdf/ folder.
BUNDLED = {
    "two_link_payload": "two_link_payload.urdf",
    "scara3": "scara3.urdf",
}


def bundled_robot_names() -> list[str]:
    """Names of the paper's arms shipped with fsmc_pin."""
    return sorted(BUNDLED)


def known_robot_names() -> list[str]:
    """Every name :func:`~fsmc_pin.model.robot.load_robot` accepts (besides a path)."""
    return bundled_robot_names() + example_robot_data_names()


def _bundled_dir() -> Path:
    # This module is fsmc_pin/model/sources.py: parents[1] is the package folder.
    package = Path(__file__).resolve().parents[1]  # .../fsmc_pin
    # A regular install (wheel) puts the repository's urdf/ folder at fsmc_pin/urdf;
    # a source checkout or editable install has it beside the package.
    for candidate in (package / "urdf", package.parent / "urdf"):
        if (candidate / "two_link_payload.urdf").is_file():
            return candidate
    raise RobotModelError(
        f"the bundled URDF folder is missing (looked in {package / 'urdf'} and "
        f"{package.parent / 'urdf'}): reinstall fsmc-pin"
    )


def resolve_spec(spec: str | os.PathLike) -> tuple[str, Path, list[str]]:
    """Return (name, urdf path, package dirs) for a robot spec.

    Raises
    ------
    RobotModelError
        For an unknown name, a missing file or a missing example-robot-data.
    """
    text = os.fspath(spec)
    if text in BUNDLED:
        path = _bundled_dir() / BUNDLED[text]
        return text, path, [str(path.parent)]
    if text in ROBOTS:
        robots = example_robot_data_dir()
        path = robots / ROBOTS[text]
        if not path.is_file():
            raise RobotModelError(
                f"robot '{text}': {path.name} is missing from example-robot-data at {robots}"
            )
        # package://example-robot-data/robots/... resolves against share/.
        return text, path, [str(robots.parent.parent)]
    looks_like_path = (
        text.endswith((".urdf", ".xml")) or os.sep in text or "/" in text or Path(text).exists()
    )
    if not looks_like_path:
        raise RobotModelError(
            f"unknown robot '{text}': give a path to a .urdf file or one of "
            + ", ".join(known_robot_names())
        )
    path = Path(text).expanduser()
    if not path.exists():
        raise RobotModelError(f"{path}: no such file")
    # A FIFO would block the parser that opens it; a folder or a device is no URDF either.
    check_regular_file(path, "URDF file", error=RobotModelError)
    path = path.resolve()
    dirs = [str(p) for p in (path.parent, path.parent.parent, path.parent.parent.parent)]
    return path.stem, path, dirs


def search_dirs(spec_dirs: list[str], extra: Sequence[str] | None) -> list[str]:
    """Folders in which ``package://`` URIs resolve, in lookup order.

    ``extra`` (the caller's) come first, then the spec's own folders, then
    example-robot-data's share/ folder when it is installed, so that a user
    URDF may reference its meshes too.
    """
    dirs = list(spec_dirs)
    if extra:
        dirs = [os.fspath(p) for p in extra] + dirs
    try:
        erd_share = str(example_robot_data_dir().parent.parent)
        if erd_share not in dirs:
            dirs.append(erd_share)
    except RobotModelError:
        pass
    return dirs
