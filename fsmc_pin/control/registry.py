"""The registry: every way to name a controller, and the only list of controller names.

A controller *spec* is one of

* a registry name: a built-in (:data:`CONTROLLERS`: ``fsmc``, ``smc``, ...),
  one added with :func:`register_controller`, or one that an installed
  package declares in the entry-point group ``fsmc_pin.controllers``
  (``[project.entry-points."fsmc_pin.controllers"] my_ctrl = "pkg.mod:MyCtrl"``);
* ``package.module:Class``, imported;
* ``path/to/file.py:Class``: the file is loaded as a module (absolute, or
  relative to ``base_dir``: the scenario file's folder when it comes from
  a scenario, else the working directory).

Every controller is built as ``cls(robot, dt=..., **params)``: model-free
ones read only the joint count and names from ``robot``; model-based ones
keep it as their *nominal* model, which must not be the plant's object.

A plugin's own code failing while it is loaded or built (at import, in
``__init__``, in ``params()``; an exception or a ``sys.exit``) is a
:class:`~fsmc_pin.errors.PluginError` naming the controller and the file and
line of the plugin where it happened; so is an ``__init__`` that skips
``super().__init__(robot, dt)`` or a ``params()`` that is not a JSON-ready
dict (:func:`checked_params`). Every file a plugin is loaded from is noted:
:func:`plugin_fault` tells the command line whether an exception or a
``sys.exit`` raised later (during a run) came from a plugin's code.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import (
    ControllerError,
    FsmcError,
    GainError,
    PluginError,
    code_kind,
    note_plugin_code,
    shown_file,
    user_code_failure,
    user_code_location,
)
from ..files import check_regular_file
from .base import Controller, as_gain
from .binding import law_status
from .classic import PD, ComputedTorque, PDGravity
from .fsmc import AdaptiveFSMC, FuzzySMC
from .fsmc_i import IntegralFSMC
from .ismc import IntegralSMC
from .kernel import (
    PROTOCOL_VERSION,
    ControlLaw,
    control_law,
    controller_name,
    lazy_law,
)
from .slotine_li import SlotineLi
from .smc import BoundaryLayerSMC, SlidingModeController
from .sta import SuperTwistingController
from .tdc import TimeDelayController

__all__ = [
    "Controller",
    "ControlLaw",
    "control_law",
    "lazy_law",
    "PROTOCOL_VERSION",
    "as_gain",
    "AdaptiveFSMC",
    "FuzzySMC",
    "SlidingModeController",
    "BoundaryLayerSMC",
    "PD",
    "PDGravity",
    "ComputedTorque",
    "SuperTwistingController",
    "TimeDelayController",
    "IntegralSMC",
    "IntegralFSMC",
    "SlotineLi",
    "CONTROLLERS",
    "ENTRY_POINT_GROUP",
    "ControllerInfo",
    "register_controller",
    "resolve_controller",
    "available_controllers",
    "controller_parameters",
    "law_status",
    "make_controller",
]

#: The entry-point group installed packages register controllers in.
ENTRY_POINT_GROUP = "fsmc_pin.controllers"

#: Registry name -> class: the built-ins, then any :func:`register_controller` adds.
CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        AdaptiveFSMC,
        FuzzySMC,
        SlidingModeController,
        BoundaryLayerSMC,
        PD,
        PDGravity,
        ComputedTorque,
        SuperTwistingController,
        TimeDelayController,
        IntegralSMC,
        IntegralFSMC,
        SlotineLi,
    )
}
_BUILTIN = frozenset(CONTROLLERS)


@dataclass(frozen=True)
class ControllerInfo:
    """A resolved controller spec.

    Attributes
    ----------
    name : str
        Its registry name, or the spec it was asked for by.
    cls : type
        The controller class.
    origin : str
        ``"built-in"``, ``"registered"``, ``"entry point"``, ``"module"`` or ``"path"``.
    source : str
        Where it comes from: the module, the file, or the entry point's
        distribution.
    """

    name: str
    cls: type = field(compare=False)
    origin: str
    source: str

    def describe(self) -> dict:
        """JSON-ready: name, origin, source, model_based, compiled, doc, parameters.

        ``compiled`` is True only if this exact law (its source files as they
        are now) has compiled on this machine, False if it cannot run compiled
        (no law, or it failed to compile: ``compiled_why_not`` says which), and
        None if it has a law that has not been compiled yet.
        """
        compiled, why = law_status(self.cls)
        doc = inspect.getdoc(self.cls) or ""
        return {
            "name": self.name,
            "origin": self.origin,
            "source": self.source,
            "class": f"{self.cls.__module__}:{self.cls.__qualname__}",
            "model_based": bool(getattr(self.cls, "model_based", False)),
            "compiled": compiled,
            "compiled_why_not": why,
            "doc": doc.splitlines()[0] if doc else "",
            "parameters": controller_parameters(self.cls),
        }


def register_controller(cls: type, name: str | None = None) -> type:
    """Add ``cls`` to the registry under ``name`` (default ``cls.name``); returns ``cls``.

    Usable as a class decorator. A built-in name cannot be taken over.
    """
    name = name or getattr(cls, "name", None)
    if not isinstance(name, str) or not name or ":" in name:
        raise ControllerError(f"register_controller: {name!r} is not a usable name")
    if name in _BUILTIN and CONTROLLERS[name] is not cls:
        raise ControllerError(f"register_controller: '{name}' is a built-in controller")
    _check_class(cls, name)
    CONTROLLERS[name] = cls
    return cls


def _check_class(cls, spec: str) -> None:
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        what = cls.__name__ if isinstance(cls, type) else type(cls).__name__
        raise ControllerError(
            f"controller '{spec}': {what} is not a subclass of fsmc_pin.control.Controller"
        )


# -- a plugin's own code: which files are its, where it failed ----------------


def _note_plugin(name: str, cls, new_modules=(), files=()) -> None:
    """Note as plugin ``name``'s code: ``files``, ``cls``'s module, its package, ``new_modules``.

    Of the modules first imported while the plugin was (``new_modules``),
    only those that are neither fsmc_pin's nor a library's are noted.
    """
    files = list(files)
    for module in new_modules:
        file = getattr(sys.modules.get(module), "__file__", None)
        if file and code_kind(file) == "other":
            files.append(file)
    module = sys.modules.get(cls.__module__) if cls is not None else None
    files.append(getattr(module, "__file__", None))
    for file in files:
        if file:
            note_plugin_code(name, file)
    top = sys.modules.get(cls.__module__.partition(".")[0]) if cls is not None else None
    if top is not None and top is not module:  # a module of a package: the whole package
        for folder in getattr(top, "__path__", None) or ():
            note_plugin_code(name, folder, folder=True)


def _note_importing(name: str, module: str, exc: BaseException) -> None:
    """Note as plugin ``name``'s the files in ``exc``'s traceback of ``module``'s package.

    An import of ``module`` (a ``module:Class`` spec, an entry point) failed:
    its frames are the plugin's, even installed among the libraries.
    """
    top = module.partition(".")[0]
    tb = exc.__traceback__
    while tb is not None:
        frame_module = str(tb.tb_frame.f_globals.get("__name__", ""))
        if frame_module == top or frame_module.startswith(top + "."):
            note_plugin_code(name, tb.tb_frame.f_code.co_filename)
        tb = tb.tb_next


def _defined_at(func) -> str | None:
    """``"file.py:LINE"`` where ``func`` is defined (None for a built-in)."""
    code = getattr(func, "__code__", None) or getattr(
        getattr(func, "__func__", None), "__code__", None
    )
    return f"{shown_file(code.co_filename)}:{code.co_firstlineno}" if code else None


_MISSING = object()
#: What ``Controller.__init__`` sets, that the engines and the results read.
_BASE_ATTRIBUTES = ("n", "joint_names", "dt", "signals")


def check_constructed(controller, label: str | None = None) -> None:
    """Refuse a controller whose ``__init__`` skipped ``super().__init__(robot, dt)``.

    Raises
    ------
    PluginError
        Naming the controller and where its ``__init__`` is defined.
    """
    missing = [
        a for a in _BASE_ATTRIBUTES if inspect.getattr_static(controller, a, _MISSING) is _MISSING
    ]
    if missing:
        cls = type(controller)
        label = label or controller_name(controller)
        where = _defined_at(cls.__init__)
        at = f" ({where})" if where else ""
        raise PluginError(
            f"controller '{label}'{at}: __init__ did not call super().__init__(robot, dt) "
            f"(no {', '.join(missing)})"
        )


def _not_json(value, key: str, depth: int = 0) -> tuple[str, str] | None:
    """(where, type) of the first part of ``value`` that ``json.dumps`` refuses, else None."""
    if value is None or isinstance(value, (str, bool, int, float)):
        return None
    if depth > 50:
        return key, "a structure nested too deep (or containing itself)"
    if isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            found = _not_json(item, f"{key}[{i}]", depth + 1)
            if found:
                return found
        return None
    if isinstance(value, dict):
        for k, item in value.items():
            if not isinstance(k, str):
                return f"{key} key {k!r}", type(k).__name__
            found = _not_json(item, f"{key}[{k!r}]", depth + 1)
            if found:
                return found
        return None
    return key, type(value).__name__


def checked_params(controller, label: str | None = None) -> dict:
    """``controller.params()``, checked to be what results store: a JSON-ready dict.

    String keys, values that :func:`json.dumps` writes (numbers, strings,
    booleans, None, lists and dicts of them; ``ndarray.tolist()``, not the array).

    Raises
    ------
    PluginError
        Naming the controller, where its ``params`` is defined, and the key
        and type at fault; or where ``params()`` raised (or called ``sys.exit``).
    """
    cls = type(controller)
    label = label or controller_name(controller)
    where = _defined_at(getattr(cls, "params", None))
    at = f" ({where})" if where else ""
    try:
        params = controller.params()
    except (Exception, SystemExit) as exc:
        raise user_code_failure("controller", label, exc, "params()") from exc
    if not isinstance(params, dict):
        raise PluginError(
            f"controller '{label}'{at}: params() returned {type(params).__name__}, not a dict"
        )
    for key, value in params.items():
        if not isinstance(key, str):
            raise PluginError(
                f"controller '{label}'{at}: params() has the key {key!r} "
                f"({type(key).__name__}), not a string"
            )
        found = _not_json(value, f"'{key}'")
        if found:
            raise PluginError(
                f"controller '{label}'{at}: params() gives {found[0]} as {found[1]}, "
                "which is not JSON (give numbers, strings, lists: ndarray.tolist())"
            )
    try:
        json.dumps(params, sort_keys=True)
    except (TypeError, ValueError) as exc:  # pragma: no cover - _not_json found it first
        raise PluginError(f"controller '{label}'{at}: params() is not JSON: {exc}") from None
    return params


def _entry_points() -> dict:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _load_entry_point(ep) -> ControllerInfo:
    dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
    before = set(sys.modules)
    try:
        cls = ep.load()
    except (Exception, SystemExit) as exc:
        _note_importing(ep.name, getattr(ep, "module", None) or ep.value.partition(":")[0], exc)
        if user_code_location(exc) is None and not isinstance(exc, SystemExit):
            raise ControllerError(
                f"controller '{ep.name}' (entry point {ep.value} of {dist}) cannot be loaded: "
                f"{type(exc).__name__}: {exc}"
            ) from None
        raise user_code_failure(
            "controller", ep.name, exc, f"entry point {ep.value} of {dist} cannot be loaded"
        ) from exc
    _check_class(cls, ep.name)
    _note_plugin(ep.name, cls, set(sys.modules) - before)
    return ControllerInfo(ep.name, cls, "entry point", f"{ep.value} ({dist})")


_FILE_MODULES: dict[Path, tuple] = {}


def _load_file(path: Path, spec: str):
    """Import ``path`` as a module (re-executed if the file changed since)."""
    try:
        stat = path.stat()
    except OSError:
        raise ControllerError(f"controller '{spec}': file {path} does not exist") from None
    # Before anything opens it: reading a FIFO would block until a writer comes.
    check_regular_file(path, f"controller '{spec}': file", error=ControllerError)
    stamp = (stat.st_mtime_ns, stat.st_size)
    cached = _FILE_MODULES.get(path)
    if cached and cached[0] == stamp:
        return cached[1]
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:10]
    stem = re.sub(r"\W", "_", path.stem)
    mod_name = f"fsmc_pin_plugin_{stem}_{digest}"
    mspec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(mspec)
    sys.modules[mod_name] = module  # before exec: dataclasses and pickle look it up
    before = set(sys.modules)
    try:
        mspec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:  # a sys.exit() at import is no success
        sys.modules.pop(mod_name, None)
        raise user_code_failure("controller", spec, exc, "cannot be imported") from exc
    _note_plugin(spec, None, set(sys.modules) - before, [str(path)])
    _FILE_MODULES[path] = (stamp, module)
    return module


def _resolve_qualified(spec: str, base_dir) -> ControllerInfo:
    where, _, attr = spec.rpartition(":")
    if not where or not attr:
        raise ControllerError(f"controller '{spec}': expected 'module:Class' or 'file.py:Class'")
    if where.endswith(".py"):
        path = Path(where).expanduser()
        if not path.is_absolute():
            path = Path(base_dir or Path.cwd()) / path
        path = path.resolve()
        module, origin, source = _load_file(path, spec), "path", str(path)
    else:
        before = set(sys.modules)
        try:
            module = importlib.import_module(where)
        except (Exception, SystemExit) as exc:
            _note_importing(spec, where, exc)
            raise user_code_failure(
                "controller", spec, exc, f"module '{where}' cannot be imported"
            ) from exc
        _note_plugin(spec, None, set(sys.modules) - before)
        origin, source = "module", where
    cls = getattr(module, attr, None)
    if cls is None:
        raise ControllerError(f"controller '{spec}': {source} has no attribute '{attr}'")
    _check_class(cls, spec)
    _note_plugin(spec, cls)
    return ControllerInfo(spec, cls, origin, source)


def resolve_controller(spec, *, base_dir=None) -> ControllerInfo:
    """The :class:`ControllerInfo` of a spec (a name, ``module:Class`` or ``file.py:Class``).

    A :class:`Controller` subclass itself is accepted too.

    Raises
    ------
    ControllerError
        If the name is unknown (the message lists the known ones), the module
        or file cannot be imported, or the object is not a Controller class.
    """
    if isinstance(spec, type):
        _check_class(spec, spec.__name__)
        return ControllerInfo(getattr(spec, "name", spec.__name__), spec, "class", spec.__module__)
    if not isinstance(spec, str) or not spec:
        raise ControllerError(f"controller spec {spec!r} is not a non-empty string")
    if ":" in spec:
        return _resolve_qualified(spec, base_dir)
    if spec in CONTROLLERS:
        cls = CONTROLLERS[spec]
        origin = "built-in" if spec in _BUILTIN else "registered"
        return ControllerInfo(spec, cls, origin, cls.__module__)
    eps = _entry_points()
    if spec in eps:
        return _load_entry_point(eps[spec])
    known = sorted(set(CONTROLLERS) | set(eps))
    raise ControllerError(
        f"unknown controller '{spec}': known are {', '.join(known)} "
        "(or give 'module:Class' or 'file.py:Class')"
    )


def available_controllers() -> list[ControllerInfo]:
    """The built-in and registered controllers, then every entry point (loaded)."""
    out = [resolve_controller(name) for name in CONTROLLERS]
    for name, ep in sorted(_entry_points().items()):
        if name not in CONTROLLERS:
            out.append(_load_entry_point(ep))
    return out


_UNIT = re.compile(r"\[([^\]]+)\]")


def _doc_units(cls) -> dict:
    """Parameter -> unit: the first ``[...]`` of its numpydoc entry, along the MRO."""
    units = {}
    for klass in reversed(cls.__mro__):
        doc = inspect.getdoc(klass) or ""
        if "Parameters\n----------" not in doc:
            continue
        section = doc.split("Parameters\n----------", 1)[1]
        section = re.split(r"\n\s*\n(?=[A-Z][a-z]+\n-{3,})", section, maxsplit=1)[0]
        entries = re.split(r"\n(?=\S)", section.strip("\n"))
        for entry in entries:
            head, _, body = entry.partition("\n")
            names = [n.strip() for n in head.split(":")[0].split(",")]
            found = _UNIT.search(body)
            for n in names:
                if found and n:
                    units[n] = found.group(1)
        units.update(getattr(klass, "parameter_units", {}) or {})
    return units


def _json_default(value):
    if value is inspect.Parameter.empty:
        return None
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def controller_parameters(cls) -> list[dict]:
    """The constructor's parameters (robot excluded): name, required, default, unit."""
    units = _doc_units(cls)
    out = []
    for p in inspect.signature(cls.__init__).parameters.values():
        if p.name in ("self", "robot") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        out.append(
            {
                "name": p.name,
                "required": p.default is p.empty,
                "default": _json_default(p.default),
                "unit": "s" if p.name == "dt" else units.get(p.name),
            }
        )
    return out


def _check_params(info: ControllerInfo, label: str, params: dict) -> None:
    sig = inspect.signature(info.cls.__init__)
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return
    accepted = [p for p in sig.parameters if p not in ("self", "robot")]
    for key in params:
        if key not in accepted:
            raise GainError(
                f"controller '{label}': unknown parameter '{key}' "
                f"({info.name} takes {', '.join(accepted)})"
            )
    for p in sig.parameters.values():
        if p.name in ("self", "robot") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if p.default is p.empty and p.name not in params:
            raise GainError(f"controller '{label}': missing parameter '{p.name}' ({info.name})")


def make_controller(spec, robot, *, label: str | None = None, base_dir=None, **params):
    """Build the controller ``spec`` (a registry name, ``module:Class`` or ``file.py:Class``).

    Parameters
    ----------
    spec : str or type
        See the module docstring; registry names are listed by
        :func:`available_controllers` (``fsmc-pin controllers``).
    robot : Robot
        The joint count and names (model-free) or the nominal model (model-based).
    label : str, optional
        The name errors use (a scenario's ``[controllers.LABEL]``); default ``spec``.
    base_dir : path, optional
        Where a relative ``file.py`` resolves (default: the working directory).
    **params
        The constructor's parameters (``dt`` included).

    Raises
    ------
    ControllerError
        If the spec cannot be resolved.
    GainError
        If a parameter is unknown, missing or rejected, naming the label and parameter.
    """
    info = resolve_controller(spec, base_dir=base_dir)
    label = label or info.name
    _check_params(info, label, params)
    try:
        controller = info.cls(robot, **params)
    except FsmcError as exc:
        if str(exc).startswith(f"controller '{label}'"):
            raise
        raise type(exc)(f"controller '{label}': {exc}") from None
    except (Exception, SystemExit) as exc:  # a plugin's own check or bug: where, in its file
        if user_code_location(exc) is not None or isinstance(exc, SystemExit):
            raise user_code_failure("controller", label, exc) from exc
        if isinstance(exc, TypeError):  # the call itself: the parameters do not fit
            raise GainError(f"controller '{label}': {exc}") from None
        raise GainError(f"controller '{label}': {type(exc).__name__}: {exc}") from None
    if info.origin in ("path", "module", "entry point"):  # its label, for later messages
        note_plugin_code(info.name, None, label=label)
    check_constructed(controller, label)
    checked_params(controller, label)
    return controller


# The built-ins' names, for `help(make_controller)`.
make_controller.__doc__ += "\n    Built-in controllers: " + ", ".join(sorted(_BUILTIN)) + ".\n"
