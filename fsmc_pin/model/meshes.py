"""Where Pinocchio looks for a URDF's mesh files, for the viewer and the mass-property repair."""

from __future__ import annotations

import os

__all__ = ["mesh_file", "mesh_search_dirs"]


def mesh_search_dirs(package_dirs) -> list[str]:
    """The folders Pinocchio searches: the package folders, then ROS' and ament's."""
    dirs = [os.fspath(d) for d in package_dirs or ()]
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            dirs += [entry, os.path.join(entry, "..")]
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if entry:
            dirs.append(os.path.join(entry, "share"))
    return dirs


def mesh_file(filename: str, dirs) -> str | None:
    """The file Pinocchio would load for a URDF mesh ``filename``, or None if it cannot.

    ``dirs`` are the folders searched (:func:`mesh_search_dirs`). As in
    Pinocchio, the first folder where the path exists wins, even if it is
    not a file (a folder there fails to load: None).
    """
    scheme, sep, rest = filename.partition("://")
    if sep and scheme in ("package", "model"):
        candidates = [os.path.join(d, rest) for d in dirs]
    elif sep and scheme == "file":
        candidates = [rest]
    elif sep:
        return None  # Pinocchio refuses any other scheme (http://, ...)
    elif os.path.isabs(filename):
        candidates = [filename]
    else:
        candidates = [os.path.join(d, filename) for d in dirs]
    for path in candidates:
        if os.path.exists(path):
            return path if os.path.isfile(path) else None
    return None
