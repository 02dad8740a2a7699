"""Files the library writes: atomic writes, JSON, safe names, output targets (bottom layer).

Everything a command writes goes through here, so that the rules hold
everywhere: a file appears whole or not at all (:func:`write_atomic`); a file
name built from user text (a scenario's ``name``, a controller label) stays
flat inside the output folder (:func:`safe_name`); an output target is
checked before any work starts (:func:`check_output_dir`,
:func:`check_output_file`), so that a refused command leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import stat
import tempfile
from pathlib import Path

import numpy as np

from .errors import InputError

__all__ = [
    "write_atomic",
    "write_json",
    "json_ready",
    "remove_stale_temps",
    "safe_name",
    "check_output_dir",
    "check_output_file",
    "check_regular_file",
    "escape_undecodable",
    "os_reason",
    "toml_string",
    "toml_key",
    "TEMP_MARKER",
]

_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")


def safe_name(text: str, what: str = "name") -> str:
    """``text`` as one flat file-name component: other characters become ``_``.

    Path separators, ``..``, leading dots and control characters can never
    reach the file system, so a name cannot point outside its folder.

    Raises
    ------
    InputError
        If nothing usable is left (an empty name, only dots or separators).
    """
    name = _UNSAFE.sub("_", str(text)).strip("._")[:120]
    if not name or set(name) <= {"_"}:
        raise InputError(f"{what} {text!r}: not usable in a file name")
    return name


def _existing_ancestor(path: Path, what: str) -> Path:
    """The nearest existing ancestor of ``path``; refuses a file in the way."""
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{what} {path}: {parent} is a file, not a folder")
            return parent
    return Path.cwd()  # pragma: no cover - the root always exists


def _check_writable(folder: Path, path: Path, what: str) -> None:
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{what} {path}: {folder} is not writable")


def _refuse_dangling(path: Path, what: str) -> None:
    """Refuse a symbolic link to nothing: writing through it would fail only after the work."""
    if path.is_symlink() and not path.exists():
        raise InputError(f"{what} {path}: is a symbolic link to nothing ({os.readlink(path)})")
    for parent in path.parents:
        if parent.is_symlink() and not parent.exists():
            raise InputError(f"{what} {path}: {parent} is a symbolic link to nothing")


def check_output_dir(path, what: str = "--out") -> Path:
    """``path`` as an output folder that can be created or written; nothing is created.

    Raises
    ------
    InputError
        Naming ``what`` and the path: it is a file, sits under a file, or is
        not writable.
    """
    path = Path(path)
    _refuse_dangling(path, what)
    if path.exists():
        if not path.is_dir():
            raise InputError(f"{what} {path}: is a file, not a folder")
        _check_writable(path, path, what)
        return path
    _check_writable(_existing_ancestor(path, what), path, what)
    return path


def check_output_file(path, what: str) -> Path:
    """``path`` as an output file that can be (re)written; nothing is created.

    Raises
    ------
    InputError
        Naming ``what`` and the path: it is a folder, sits under a file, or
        its folder is not writable.
    """
    path = Path(path)
    _refuse_dangling(path, what)
    if path.is_dir():
        raise InputError(f"{what} {path}: is a folder, not a file")
    if path.parent.exists():
        if not path.parent.is_dir():
            raise InputError(f"{what} {path}: {path.parent} is a file, not a folder")
        _check_writable(path.parent, path, what)
    else:
        _check_writable(_existing_ancestor(path, what), path, what)
    return path


#: Marker in the names of :func:`write_atomic`'s temporary files:
#: ``.<name>.fsmc-tmp-<pid>-<random>``, hidden, recognizable, with the writer's PID.
TEMP_MARKER = ".fsmc-tmp-"
_TEMP = re.compile(re.escape(TEMP_MARKER) + r"(\d+)-[A-Za-z0-9_]+$")


def os_reason(exc: OSError) -> str:
    """The OS's reason for ``exc`` in lower case, e.g. ``no space left on device``."""
    text = os.strerror(exc.errno) if exc.errno else str(exc)
    return text[:1].lower() + text[1:]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # it exists, owned by someone else
        return True
    return True


def _started(pid: int) -> float | None:
    """When process ``pid`` started [s since the epoch], where /proc tells it, else None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        ticks = int(stat.rsplit(")", 1)[1].split()[19])  # field 22: starttime
        boot = next(
            float(line.split()[1])
            for line in Path("/proc/stat").read_text().splitlines()
            if line.startswith("btime ")
        )
        return boot + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def _stale(tmp: Path, pid: int) -> bool:
    """True if the writer of ``tmp`` is gone: its PID is dead or started after ``tmp``."""
    if not _pid_alive(pid):
        return True
    started = _started(pid)
    try:
        made = tmp.stat().st_mtime
    except OSError:
        return False
    # btime is whole seconds: allow one second.
    return started is not None and made < started - 1.0


def remove_stale_temps(path) -> list[Path]:
    """Remove the temporary files of ``path`` left by writers that died (killed mid-save).

    Only files named like :func:`write_atomic`'s temporaries of this very
    target (``.<name>.fsmc-tmp-<pid>-...``) are considered, and only those
    whose writer is gone: its PID is dead, or the process now holding that
    PID started after the file was made. Returns the files removed.
    """
    path = Path(path)
    removed = []
    prefix = f".{path.name}{TEMP_MARKER}"
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return removed
    for tmp in entries:
        if not tmp.name.startswith(prefix):
            continue
        m = _TEMP.match(tmp.name[len(path.name) + 1 :])
        if m is None or not _stale(tmp, int(m.group(1))):
            continue
        try:
            tmp.unlink()
        except OSError:
            continue
        removed.append(tmp)
    return removed


def _write_all(fd: int, data: bytes) -> None:
    """Write all of ``data`` to the file descriptor ``fd`` (the one place bytes hit the disk)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def write_atomic(path, data: bytes | str) -> Path:
    """Write a file so that readers see either the old or the whole new content.

    The data go to a hidden temporary file next to ``path``, named
    ``.<name>.fsmc-tmp-<pid>-<random>``, which is then renamed over
    ``path``. On any failure the temporary file is removed and ``path`` is
    left as it was. Temporary files of the same target left by a writer that
    was killed are removed first (:func:`remove_stale_temps`). A ``str`` is
    written as UTF-8.

    Parameters
    ----------
    path : path
        The file to write; missing folders are created.
    data : bytes or str
        The whole new content.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InputError
        On any OS failure (disk full, permission, read-only file system, a
        file where a folder should be): one line, ``<path>: <reason>``.
    TypeError
        If ``data`` is neither bytes nor str.
    """
    path = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    elif not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"write_atomic: data must be bytes or str, got {type(data).__name__}")
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(path)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{path.name}{TEMP_MARKER}{os.getpid()}-", dir=path.parent
        )
        try:
            # mkstemp creates the file 0600; give it the mode a plain open() would.
            umask = os.umask(0)
            os.umask(umask)
            os.fchmod(fd, 0o666 & ~umask)
            _write_all(fd, bytes(data))
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise InputError(f"{path}: {os_reason(exc)}") from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return path


def json_ready(obj):
    """``obj`` with every non-finite float (inf, -inf, nan) replaced by None.

    JSON has no Infinity or NaN: every ``--json`` output writes ``null`` for
    them (e.g. an unlimited velocity or effort).
    """
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path, obj) -> Path:
    """:func:`write_atomic` of ``obj`` as indented JSON (non-finite numbers as null)."""
    text = json.dumps(json_ready(obj), indent=2, sort_keys=False, allow_nan=False)
    return write_atomic(path, text + "\n")


#: What a file that is not a regular file is, by its type bits (for the refusal).
_KINDS = (
    (stat.S_ISDIR, "folder"),
    (stat.S_ISFIFO, "FIFO"),
    (stat.S_ISSOCK, "socket"),
    (stat.S_ISCHR, "character device"),
    (stat.S_ISBLK, "block device"),
)


def check_regular_file(path, what: str, *, error: type[InputError] = InputError) -> Path:
    """``path`` as an input file to read: it exists and is a regular file; nothing is opened.

    Only ``os.stat`` looks at it (following symbolic links), because opening
    a FIFO for reading blocks until a writer comes, and a device or a
    socket is no input either.

    Parameters
    ----------
    path : path
        The file to read.
    what : str
        What it is, for the message (e.g. ``"scenario"``, ``"URDF file"``).
    error : type, optional
        The :class:`~fsmc_pin.errors.FsmcError` subclass to raise (default
        :class:`~fsmc_pin.errors.InputError`).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FsmcError
        Of type ``error``, one line naming ``what`` and the path: it does not
        exist, cannot be looked at, or is a folder, a FIFO, a socket or a
        device (``... is a FIFO, not a regular file``).
    """
    path = Path(path)
    name = f"{what} {path}" if what else str(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise error(f"{name} does not exist") from None
    except OSError as exc:  # permission, a loop of links, a name too long, ...
        raise error(f"{name} cannot be read ({os_reason(exc)})") from None
    except ValueError as exc:  # an embedded NUL byte
        raise error(f"{name} is not a usable path ({exc})") from None
    if not stat.S_ISREG(mode):
        kind = next((k for test, k in _KINDS if test(mode)), "special file")
        raise error(f"{name} is a {kind}, not a regular file")
    return path


#: TOML's short escapes; every other control character is written ``\uXXXX``.
_TOML_ESCAPES = {"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}
_TOML_SPECIAL = re.compile(r'["\\\x00-\x1f\x7f]')
_SURROGATE = re.compile("[\ud800-\udfff]")
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_escape(match: re.Match) -> str:
    char = match.group()
    if char in '"\\':
        return "\\" + char
    return _TOML_ESCAPES.get(char) or f"\\u{ord(char):04X}"


def escape_undecodable(text: str) -> str:
    """``text`` printable as UTF-8: the bytes of a file name that is not UTF-8 as ``\\xNN``.

    Python decodes such a name with lone surrogates (``surrogateescape``);
    they are shown as the bytes they stand for, and any other lone
    surrogate as ``\\udNNN``.
    """
    try:
        return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    except UnicodeEncodeError:  # a surrogate that is no escaped byte
        return text.encode("utf-8", "backslashreplace").decode("utf-8")


def toml_string(text: str, what: str = "text") -> str:
    """``text`` as a TOML basic string, quotes included: ``"a \\"b\\""``.

    Quotes, backslashes and control characters are escaped; every other
    character is written as itself (the file is UTF-8). A lone surrogate
    (what Python makes of a file name that is not valid UTF-8) is refused:
    no TOML file can hold it, and a replacement would name another file.

    Parameters
    ----------
    text : str
        The string to write.
    what : str, optional
        What it is, for the message.

    Raises
    ------
    InputError
        If ``text`` holds a lone surrogate, naming ``what`` and the text
        (undecodable bytes shown as ``\\xNN``).
    """
    text = str(text)
    if _SURROGATE.search(text):
        raise InputError(
            f"{what} '{escape_undecodable(text)}' is not valid UTF-8 (a file name in another "
            "encoding?): a TOML file cannot hold it"
        )
    return '"' + _TOML_SPECIAL.sub(_toml_escape, text) + '"'


def toml_key(key: str, what: str = "key") -> str:
    """``key`` as a TOML key: bare (``kp``) when it can be, else a quoted :func:`toml_string`."""
    key = str(key)
    return key if _BARE_KEY.fullmatch(key) else toml_string(key, what)
