"""Exceptions of fsmc_pin.

Every error a user can cause derives from :class:`FsmcError` and carries a
one-line message that names the file, joint, parameter or value at fault.
The command-line tool prints that line and exits non-zero; it never shows a
traceback for these.

Code a user wrote (a controller plugin) may fail in any way, not only with
these: :func:`code_kind` tells whose a traceback's file is (fsmc_pin's, a
library's, a plugin's that :func:`note_plugin_code` noted), so that such a
failure is refused naming the user's file and line (:func:`user_code_location`,
:func:`plugin_fault`, :func:`plugin_label`) and only fsmc_pin's own are called
its bugs.
"""

from __future__ import annotations

import os
import re
import sysconfig

__all__ = [
    "user_code_failure",
    "FsmcError",
    "RobotModelError",
    "InputError",
    "GainError",
    "ScenarioError",
    "ControllerError",
    "PluginError",
    "KernelError",
    "SimulationDiverged",
    "code_kind",
    "note_plugin_code",
    "user_code_location",
    "plugin_fault",
    "plugin_label",
    "exit_call",
    "shown_file",
]


class FsmcError(Exception):
    """Base class of every error fsmc_pin raises on bad input."""


class RobotModelError(FsmcError, ValueError):
    """A robot description (URDF file, robot name, locked joint) is unusable."""


class InputError(FsmcError, ValueError):
    """A numeric argument (state vector, option value) is malformed."""


class GainError(FsmcError, ValueError):
    """A controller gain has the wrong length, sign or is not finite."""


class ScenarioError(FsmcError, ValueError):
    """A scenario file has an unknown key, a missing value or a wrong type."""


class ControllerError(GainError):
    """A controller spec (a name, ``module:Class``, ``file.py:Class``) cannot be resolved."""


class PluginError(ControllerError):
    """A controller plugin's own code failed while fsmc_pin loaded, built or asked it.

    It raised, called ``sys.exit``, or broke the controller protocol (an
    ``__init__`` that skips ``super().__init__``, a ``params()`` that is not
    JSON): at import, in ``__init__``, in ``params()`` (also when
    ``simulate`` records it) or in ``suggest_params``. The message names the
    controller and, where there is one, the file and line of the plugin at
    fault: ``controller 'mine' (mine.py:42): ZeroDivisionError: division by
    zero``, ``controller 'mine' (mine.py:7) called sys.exit(0)``. The command
    line prints it as one line and exits with status 2. (A failure during a
    run is a :class:`ControllerError` naming the time the same way.)
    """


class KernelError(FsmcError, RuntimeError):
    """A controller's compiled kernel is malformed or does not compile (names the controller)."""


class SimulationDiverged(FsmcError, RuntimeError):
    """A closed-loop simulation left the region where its numbers mean anything.

    Attributes
    ----------
    time : float
        Simulated time [s] at which divergence was detected.
    joint : str
        Name of the first joint whose state is non-finite or out of range.
    """

    def __init__(self, message: str, *, time: float, joint: str):
        super().__init__(message)
        self.time = float(time)
        self.joint = joint


# -- whose code a traceback's frame runs: fsmc_pin's, a library's, a plugin's --

#: fsmc_pin's own folder (with a trailing separator).
_PACKAGE_DIR = os.path.dirname(os.path.realpath(__file__)) + os.sep
#: The real path of every noted file of a plugin -> the controller's name (spec or label).
_PLUGIN_FILES: dict[str, str] = {}
#: The folder (trailing separator) of every noted plugin package -> the controller's name.
_PLUGIN_DIRS: dict[str, str] = {}
#: A plugin's spec -> the label it was last built under.
_PLUGIN_LABELS: dict[str, str] = {}
_REAL: dict[str, str] = {}


def _library_dirs() -> tuple[str, ...]:
    """The standard library's and the installed packages' folders (trailing separator)."""
    paths = sysconfig.get_paths()
    dirs = {paths.get(k) for k in ("stdlib", "platstdlib", "purelib", "platlib")}
    return tuple(sorted({os.path.realpath(d) + os.sep for d in dirs if d}))


_LIBRARY_DIRS = _library_dirs()


def _real(filename: str) -> str:
    path = _REAL.get(filename)
    if path is None:
        path = _REAL[filename] = os.path.realpath(filename)
    return path


def note_plugin_code(spec: str, path, *, folder: bool = False, label: str | None = None) -> None:
    """Note the file (or with ``folder``, every file under) ``path`` as plugin ``spec``'s code.

    fsmc_pin's own files and the libraries' folders are never noted; a file
    stays the first spec's. ``label``: the name messages give the plugin
    (a scenario's ``[controllers.LABEL]``), the last one given; else the spec.
    """
    if label is not None:
        _PLUGIN_LABELS[spec] = label
    if path is None:
        return
    path = _real(os.fspath(path)) + (os.sep if folder else "")
    if not path.startswith(_PACKAGE_DIR) and path not in _LIBRARY_DIRS:
        (_PLUGIN_DIRS if folder else _PLUGIN_FILES).setdefault(path, spec)


def _plugin_name(filename: str) -> str | None:
    path = _real(filename)
    spec = _PLUGIN_FILES.get(path)
    if spec is None:
        spec = next((s for d, s in _PLUGIN_DIRS.items() if path.startswith(d)), None)
    return _PLUGIN_LABELS.get(spec, spec)


def code_kind(filename: str) -> str:
    """``"fsmc_pin"``, ``"plugin"`` (noted), ``"library"`` or ``"other"``: whose file it is.

    Library: the standard library, anything installed (``site-packages``,
    ``dist-packages``: numpy, numba, pinocchio) and code of no file
    (``<frozen importlib._bootstrap>``, ``<string>``). A noted plugin is a
    plugin wherever it is installed.
    """
    if not filename or filename.startswith("<"):
        return "library"
    path = _real(filename)
    if path.startswith(_PACKAGE_DIR):
        return "fsmc_pin"
    if path in _PLUGIN_FILES or path.startswith(tuple(_PLUGIN_DIRS)):
        return "plugin"
    parts = path.split(os.sep)
    if path.startswith(_LIBRARY_DIRS) or "site-packages" in parts or "dist-packages" in parts:
        return "library"
    return "other"


def shown_file(filename: str) -> str:
    """A file as a message shows it, never by its absolute path.

    An installed one relative to its ``site-packages`` (``pkg/mod.py``),
    else relative to the working directory if it is in it, else by its name.
    """
    path = _real(filename)
    parts = path.split(os.sep)
    installed = [i for i, part in enumerate(parts) if part in ("site-packages", "dist-packages")]
    if installed:
        return "/".join(parts[installed[-1] + 1 :])
    try:
        if path.startswith(os.path.join(os.getcwd(), "")):
            return os.path.relpath(path)
    except OSError:  # pragma: no cover - the working directory was removed
        pass
    return os.path.basename(path)


_REMOTE_FRAME = re.compile(r'^ *File "(.+)", line (\d+)', re.MULTILINE)


def _frames(exc: BaseException) -> list[tuple[str, int, str]]:
    """(file, line, kind) of each frame of ``exc``'s traceback, outermost first.

    An exception a worker process raised (re-raised by ``concurrent.futures``
    or ``multiprocessing``, its traceback as text in its cause) continues
    with the worker's frames, read from that text.
    """
    out = []
    tb = exc.__traceback__
    while tb is not None:
        file = tb.tb_frame.f_code.co_filename
        out.append((file, tb.tb_lineno, code_kind(file)))
        tb = tb.tb_next
    remote = getattr(exc.__cause__, "tb", None)
    if type(exc.__cause__).__name__ in ("_RemoteTraceback", "RemoteTraceback") and isinstance(
        remote, str
    ):
        last = remote.rpartition("Traceback (most recent call last):")[2]
        for file, line in _REMOTE_FRAME.findall(last):
            out.append((file, int(line), code_kind(file)))
    if isinstance(exc, SyntaxError) and exc.filename and exc.lineno:  # the file compiled
        out.append((exc.filename, exc.lineno, code_kind(exc.filename)))
    return out


def _at(frame) -> str:
    return f"{shown_file(frame[0])}:{frame[1]}"


def user_code_location(exc: BaseException) -> str | None:
    """``"file.py:LINE"``: the innermost frame of ``exc`` in user code (None: there is none).

    For the exceptions of the code fsmc_pin calls while it loads or builds a
    plugin, where every file neither fsmc_pin's nor a library's is the user's.
    """
    user = [f for f in _frames(exc) if f[2] in ("plugin", "other")]
    return _at(user[-1]) if user else None


def plugin_label(exc: BaseException) -> str | None:
    """The name of the plugin whose noted code ``exc``'s traceback passed through last.

    The label it was last built under (:func:`note_plugin_code`), else its
    spec; None when the traceback passes through no noted plugin file.
    """
    names = [_plugin_name(f[0]) for f in _frames(exc) if f[2] == "plugin"]
    return names[-1] if names else None


def exit_call(exc: SystemExit) -> str:
    """``sys.exit(CODE)``, as the code that raised ``exc`` called it."""
    return "sys.exit()" if exc.code is None else f"sys.exit({exc.code!r})"


def user_code_failure(
    kind: str, name: str, exc: BaseException, what: str = "", *, error=None, exit_says_what=False
) -> FsmcError:
    """The one-line error of a plugin's own code raising ``exc`` while doing ``what``.

    ``KIND 'NAME' (file.py:LINE): WHAT: Type: message``, or for a ``sys.exit``
    ``KIND 'NAME' (file.py:LINE) called sys.exit(CODE)`` (with ``: WHAT``
    before ``called`` if ``exit_says_what``). ``kind`` is what the plugin is
    (``controller``, ``viewer``, ``robot source``); ``error`` the class of the
    error (default :class:`PluginError`).
    """
    error = PluginError if error is None else error
    where = user_code_location(exc)
    at = f" ({where})" if where else ""
    if isinstance(exc, SystemExit):
        doing = f": {what}" if exit_says_what and what else ""
        return error(f"{kind} '{name}'{at}{doing} called {exit_call(exc)}")
    lead = f"{what}: " if what else ""
    text = f": {exc}" if str(exc) else ""
    return error(f"{kind} '{name}'{at}: {lead}{type(exc).__name__}{text}")


def plugin_fault(exc: BaseException) -> str | None:
    """The one-line refusal of ``exc`` if a noted plugin's code raised it, else None.

    For the command line's last resort. An exception is the plugin's when
    its traceback passes through a noted plugin file and its innermost frame
    outside the libraries (numpy, numba, pinocchio, the standard library) is
    not fsmc_pin's: ``controller 'mine' (mine.py:42): KeyError: 'x'``. A
    ``SystemExit`` is when its traceback passes through a noted plugin file:
    ``controller 'mine' (mine.py:7) called sys.exit(0)``.
    """
    frames = _frames(exc)
    names = [_plugin_name(f[0]) for f in frames if f[2] == "plugin"]
    relevant = [f for f in frames if f[2] != "library"]
    if not names or not relevant:
        return None
    if not isinstance(exc, SystemExit):
        relevant = relevant[-1:]
    user = [f for f in relevant if f[2] in ("plugin", "other")]
    if not user:
        return None
    if isinstance(exc, SystemExit):
        return f"controller '{names[-1]}' ({_at(user[-1])}) called {exit_call(exc)}"
    text = f": {exc}" if str(exc) else ""
    return f"controller '{names[-1]}' ({_at(user[-1])}): {type(exc).__name__}{text}"
