"""A command's outputs, checked against its inputs and against each other before any work.

A command that writes several files (``compare``: the leaderboard, its
figures, one sweep folder per scenario, an optional ``--doc`` report) must
never write one of them over a file it reads (the scenario, the URDF, a
plugin file) or over another of its own outputs: the user's file would be
lost and the run's own report replaced without a word. :class:`Targets`
collects what a command reads and writes, by path, and :meth:`Targets.check`
refuses a clash in one line, before the first sample runs, so that a refused
command leaves every file as it found it.

Two paths are the same file when they resolve to the same path (symbolic
links, ``..`` and ``./`` followed) or, when both exist, when they are the
same inode (hard links). A folder the command creates (a sweep folder) is
registered too: no file of the run, read or written, may be that folder.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError

__all__ = ["Targets", "same_file"]


def _resolved(path) -> Path:
    try:
        return Path(path).expanduser().resolve()
    except (OSError, RuntimeError):  # a symlink loop: compare as written
        return Path(os.path.abspath(Path(path).expanduser()))


def _identity(path) -> frozenset:
    """What names ``path``'s file: its resolved path, and its inode when it exists.

    Two paths name the same file when their identities share a member; each
    path is looked at once (:meth:`Targets.check` compares every pair).
    """
    keys = {("path", _resolved(path))}
    try:
        st = os.stat(path)
    except (OSError, ValueError):  # it does not exist (yet): then only the path counts
        return frozenset(keys)
    keys.add(("inode", st.st_dev, st.st_ino))
    return frozenset(keys)


def same_file(a, b) -> bool:
    """True if ``a`` and ``b`` name the same file: the same resolved path, or the same inode."""
    return not _identity(a).isdisjoint(_identity(b))


@dataclass
class Targets:
    """What one command reads and writes; :meth:`check` refuses any clash.

    Each entry is ``(what, path)``, ``what`` naming it for the message
    (``"--doc"``, ``"the scenario file"``, ``"leaderboard.md"``).
    """

    inputs: list[tuple[str, Path]] = field(default_factory=list)
    outputs: list[tuple[str, Path]] = field(default_factory=list)
    trees: list[tuple[str, Path]] = field(default_factory=list)

    def read(self, what: str, path) -> None:
        """A file the command reads."""
        if path is not None:
            self.inputs.append((what, Path(path)))

    def write(self, what: str, path) -> None:
        """A file the command writes."""
        self.outputs.append((what, Path(path)))

    def own(self, what: str, folder) -> None:
        """A folder the command creates or fills: no input or output may be that path itself.

        Its files are registered with :meth:`write` one by one: a file of
        another name inside it is no clash.
        """
        self.trees.append((what, Path(folder)))

    def check(self) -> None:
        """Refuse the first clash: an output that is an input or another output, or a folder.

        Raises
        ------
        InputError
            One line naming both sides, e.g. ``--doc s.toml: is also the
            scenario file s.toml (an input); nothing was written``.
        """

        def named(entries):
            return [(what, path, _identity(path)) for what, path in entries]

        inputs, outputs, trees = named(self.inputs), named(self.outputs), named(self.trees)
        for i, (what, path, ident) in enumerate(outputs):
            for other, src, src_ident in inputs:
                if not ident.isdisjoint(src_ident):
                    _refuse(what, path, f"is also the {other} {src} (an input)")
            for other, _, dst_ident in outputs[:i]:
                if not ident.isdisjoint(dst_ident):
                    _refuse(what, path, f"is also where {other} is written")
            for other, _, tree_ident in trees:
                if not ident.isdisjoint(tree_ident):
                    _refuse(what, path, f"is also {other}, which this run creates")
        for what, tree, tree_ident in trees:
            for other, src, src_ident in inputs:
                if not src_ident.isdisjoint(tree_ident):
                    _refuse(what, tree, f"is also the {other} {src} (an input)")


def _refuse(what: str, path: Path, clash: str) -> None:
    raise InputError(f"{what} {path}: {clash}; nothing was written")
