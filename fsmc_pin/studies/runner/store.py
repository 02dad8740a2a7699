"""Durable records and the exclusive lock of a study's folder: what a long run needs to resume.

:class:`FolderLock` is an exclusive ``flock`` on a file of the folder, held
by this process only (a forked worker closes its copy), so that two commands
never write one folder. :class:`RecordLog` is an append-only JSON-lines file
of records, each with an ``index``: one line per record, flushed and
fsync'd before :meth:`~RecordLog.append` returns, so that a killed run loses
at most the record in progress; a torn last line (a writer killed mid-line)
counts as not written and is cut off by the log's owner. The sweep keeps its
samples in one (:mod:`fsmc_pin.studies.sweep.store`), and the comparison
locks its folder with the other.
"""

from __future__ import annotations

import json
import os
import weakref
from collections.abc import Mapping
from pathlib import Path

from ...errors import InputError
from ...files import os_reason

__all__ = ["FolderLock", "RecordLog"]

#: The locks held and the logs open in this process: a forked child closes the
#: locks and drops the logs' files (:func:`_forget_locks`).
_LOCKS: weakref.WeakSet = weakref.WeakSet()
_LOGS: weakref.WeakSet = weakref.WeakSet()


def _forget_locks() -> None:
    """In a forked child: close the inherited lock fds, so that only the parent holds them.

    An ``flock`` is held as long as any process keeps a descriptor of it
    open: a pool worker that kept one would keep the folder locked after
    its parent was killed.
    """
    for lock in list(_LOCKS):
        if lock._lock_fd is not None:
            try:
                os.close(lock._lock_fd)
            except OSError:  # pragma: no cover - already closed
                pass
            lock._lock_fd = None
    for log in list(_LOGS):
        log._fh = None  # the parent's file object: never flushed or closed here


if hasattr(os, "register_at_fork"):  # POSIX
    os.register_at_fork(after_in_child=_forget_locks)


class RecordLog:
    """An append-only JSON-lines file of records, each with an ``index`` in ``0..n-1``.

    Parameters
    ----------
    path : path
        The file (created by the first :meth:`append`).
    owner : bool
        Whether this process holds the folder's lock: only the owner appends
        or repairs, and a forked child of the owner drops the file object.
    what : str
        What a record is, for the refusal of a damaged line (``sample``).
    """

    def __init__(self, path, *, owner: bool, what: str = "sample"):
        self.path = Path(path)
        self.what = what
        self._fh = None
        if owner:
            _LOGS.add(self)

    def read(self, n: int, *, repair: bool = True) -> dict[int, dict]:
        """The records by index (first occurrence wins).

        A last line without its newline is a write the kill interrupted: that
        record counts as not written, and with ``repair`` (only for the owner)
        it is cut off the file so that the next append starts on a fresh line.

        Raises
        ------
        InputError
            A line that is not a record, or an index outside ``0..n-1``, naming
            the file and the line.
        """
        path = self.path
        if not path.exists():
            return {}
        data = path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end < len(data) and repair:
            with open(path, "r+b") as fh:
                fh.truncate(end)
                fh.flush()
                os.fsync(fh.fileno())
        data = data[:end]
        out: dict[int, dict] = {}
        for lineno, line in enumerate(data.splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                idx = int(rec["index"])
            except (ValueError, KeyError, TypeError):
                raise InputError(
                    f"{path}: line {lineno} is not a {self.what} record; the store is damaged "
                    "(remove the line or the folder)"
                ) from None
            if not 0 <= idx < n:
                raise InputError(f"{path}: line {lineno} has index {idx}, outside 0..{n - 1}")
            out.setdefault(idx, rec)
        return out

    def append(self, record: Mapping) -> None:
        """Append one record as one line and fsync it before returning."""
        if self._fh is None:
            self._fh = open(self.path, "ab")
        self._fh.write((json.dumps(record, sort_keys=True, allow_nan=False) + "\n").encode())
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class FolderLock:
    """An exclusive ``flock`` on ``folder/name``, held by this process (not by its forked workers).

    The folder and the lock file are created if missing; :meth:`release`
    with ``undo=True`` removes what was created, so that a command refused
    after taking the lock leaves the folder as it found it. A second
    process asking for the same lock is refused at once with ``busy``.

    Parameters
    ----------
    folder : path
        The folder to lock (checked writable by the caller).
    name : str
        The lock file's name inside it (hidden, e.g. ``.compare.lock``).
    busy : str
        The refusal when another process holds the lock.
    """

    def __init__(self, folder, name: str, busy: str):
        import fcntl

        self.path = Path(folder)
        self._lock_path = self.path / name
        self._new_dir = not self.path.exists()
        self._new_lock = not self._lock_path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            fd = os.open(self._lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            where = exc.filename or self._lock_path
            raise InputError(f"{where}: {os_reason(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise InputError(busy) from None
        self._lock_fd = fd
        _LOCKS.add(self)  # a forked worker closes its copy (_forget_locks)

    def release(self, *, undo: bool = False) -> None:
        """Release the lock (idempotent); with ``undo``, remove the lock file and folder made."""
        if self._lock_fd is None:
            return
        if undo and self._new_lock:
            self._lock_path.unlink(missing_ok=True)  # while still locked: no one else holds it
        os.close(self._lock_fd)
        self._lock_fd = None
        if undo and self._new_dir:
            try:
                self.path.rmdir()
            except OSError:  # something else appeared in it: keep it
                pass
