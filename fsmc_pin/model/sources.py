"""Where robots come from: a robot *spec* resolved to a URDF file and its package folders.

A *robot source* claims some specs and resolves each to a :class:`RobotFile`
(the robot's name, its URDF file, the folders its ``package://`` URIs resolve
against). The sources are asked in this order, and the first that claims a
spec resolves it:

1. ``bundled``: the paper's arms shipped with fsmc_pin (``"two_link_payload"``,
   ``"scara3"``: :data:`BUNDLED`);
2. ``example-robot-data``: a fixed-base arm of example-robot-data by its
   loader name (``"ur5"``, ``"panda"``, see :mod:`.example_robot_data`);
3. the sources added with :func:`register_robot_source`, in the order added;
4. the source an installed package declares in the entry-point group
   ``fsmc_pin.robot_sources``
   (``[project.entry-points."fsmc_pin.robot_sources"] mylab = "pkg.mod:load"``),
   asked for the specs ``NAME:...`` of its entry point's name only, and
   loaded when such a spec is first resolved;
5. ``urdf``: a path to a ``.urdf`` file (a spec ending in ``.urdf`` or
   ``.xml``, holding a path separator, or naming something that exists).

A spec no source claims is refused in one line naming the known names
(``unknown robot 'x': give a path to a .urdf file or one of ...``). The
built-ins come first and in this order, so a bundled or example-robot-data
name is never taken over by another source.

A source is a name, a ``load(spec)`` function and a rule saying which specs
it claims: ``claims(spec) -> bool``, by default ``spec.startswith(NAME + ":")``.
``load`` returns a path to the URDF file (then the ``urdf`` source's rules
apply: the robot is named after the file, its folder and the two above it
are searched for packages) or a :class:`RobotFile`. A source's own code
failing (an exception, a ``sys.exit``) is a :class:`~fsmc_pin.errors.RobotModelError`
naming the source and the file and line of its code.
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import NamedTuple

from ..errors import FsmcError, RobotModelError, user_code_failure
from ..files import check_regular_file
from .example_robot_data import ROBOTS, example_robot_data_dir, example_robot_data_names

__all__ = [
    "BUNDLED",
    "ENTRY_POINT_GROUP",
    "ROBOT_SOURCES",
    "RobotFile",
    "RobotSource",
    "available_robot_sources",
    "bundled_robot_names",
    "known_robot_names",
    "register_robot_source",
    "resolve_robot_source",
    "resolve_spec",
    "search_dirs",
]

#: The entry-point group installed packages register robot sources in.
ENTRY_POINT_GROUP = "fsmc_pin.robot_sources"

#: The paper's arms, shipped with fsmc_pin: name -> file in the bundled urdf/ folder.
BUNDLED = {
    "two_link_payload": "two_link_payload.urdf",
    "scara3": "scara3.urdf",
}


class RobotFile(NamedTuple):
    """What a robot spec resolves to (a tuple: ``name, urdf, package_dirs = ...``).

    Attributes
    ----------
    name : str
        The robot's name (:attr:`Robot.name <fsmc_pin.model.robot.Robot.name>`).
    urdf : pathlib.Path
        The URDF file.
    package_dirs : list of str
        Folders in which its ``package://`` URIs resolve (before those the
        caller adds, see :func:`search_dirs`).
    """

    name: str
    urdf: Path
    package_dirs: list


def bundled_robot_names() -> list[str]:
    """Names of the paper's arms shipped with fsmc_pin."""
    return sorted(BUNDLED)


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


# -- the built-in sources ------------------------------------------------------


def _load_bundled(text: str) -> RobotFile:
    path = _bundled_dir() / BUNDLED[text]
    return RobotFile(text, path, [str(path.parent)])


def _load_example_robot_data(text: str) -> RobotFile:
    robots = example_robot_data_dir()
    path = robots / ROBOTS[text]
    if not path.is_file():
        raise RobotModelError(
            f"robot '{text}': {path.name} is missing from example-robot-data at {robots}"
        )
    # package://example-robot-data/robots/... resolves against share/.
    return RobotFile(text, path, [str(robots.parent.parent)])


def _looks_like_path(text: str) -> bool:
    return text.endswith((".urdf", ".xml")) or os.sep in text or "/" in text or Path(text).exists()


def _load_urdf(text: str) -> RobotFile:
    path = Path(text).expanduser()
    if not path.exists():
        raise RobotModelError(f"{path}: no such file")
    # A FIFO would block the parser that opens it; a folder or a device is no URDF either.
    check_regular_file(path, "URDF file", error=RobotModelError)
    path = path.resolve()
    dirs = [str(p) for p in (path.parent, path.parent.parent, path.parent.parent.parent)]
    return RobotFile(path.stem, path, dirs)


# -- a source ------------------------------------------------------------------


def _failure(name: str, exc: BaseException, what: str) -> RobotModelError:
    """The one-line error of source ``name``'s own code raising ``exc`` in ``what``."""
    return user_code_failure(
        "robot source", name, exc, what, error=RobotModelError, exit_says_what=True
    )


class RobotSource:
    """One way to name robots: which specs it claims, and how it resolves them.

    Parameters
    ----------
    name : str
        The source's name (no ``:``); by default it claims the specs ``NAME:...``.
    load : callable
        ``load(spec)`` returns the URDF's path (named after the file, its
        folder and the two above it searched for packages) or a
        :class:`RobotFile` (or a tuple ``(name, urdf, package_dirs)``);
        it raises :class:`~fsmc_pin.errors.RobotModelError` for a spec it
        cannot resolve.
    claims : callable, optional
        ``claims(spec) -> bool``: whether this source resolves ``spec``
        (default: ``spec.startswith(NAME + ":")``).
    names : callable, optional
        ``names() -> list of str``: the specs it resolves, listed by
        :func:`known_robot_names` and in the message of an unknown name.

    Attributes
    ----------
    origin : str
        ``"built-in"``, ``"registered"`` or ``"entry point"``.
    source : str
        Where it comes from: the module of ``load``, or the entry point and
        its distribution.
    """

    def __init__(self, name, load, *, claims=None, names=None, origin="registered", source=None):
        if not isinstance(name, str) or not name or ":" in name or name != name.strip():
            raise RobotModelError(f"robot source {name!r}: not a usable name (no ':')")
        if load is None:
            raise RobotModelError(f"robot source '{name}': no load function")
        for what, f in (("load", load), ("claims", claims), ("names", names)):
            if f is not None and not callable(f):
                raise RobotModelError(f"robot source '{name}': {what} is not callable")
        self.name = name
        self._load = load
        self._claims = claims
        self._names = names
        self.origin = origin
        self.source = source or getattr(load, "__module__", None) or "?"

    @property
    def prefix(self) -> str | None:
        """``"NAME:"`` if it claims the specs ``NAME:...`` (no rule of its own), else None."""
        return f"{self.name}:" if self._claims is None else None

    def _guarded(self, what: str, func, *args):
        if self.origin == "built-in":
            return func(*args)
        try:
            return func(*args)
        except FsmcError:
            raise
        except (Exception, SystemExit) as exc:
            raise _failure(self.name, exc, what) from exc

    def claims(self, spec: str) -> bool:
        """Whether this source resolves ``spec``."""
        if self._claims is None:
            return spec.startswith(f"{self.name}:")
        return bool(self._guarded(f"claims({spec!r})", self._claims, spec))

    def names(self) -> list[str]:
        """The specs this source lists (none unless it was given ``names``)."""
        if self._names is None:
            return []
        return [str(n) for n in self._guarded("names()", self._names)]

    def load(self, spec: str) -> RobotFile:
        """The :class:`RobotFile` of ``spec`` (which this source claims)."""
        value = self._guarded(f"load({spec!r})", self._load, spec)
        if self.origin == "built-in":
            return value
        return self._checked(spec, value)

    def _checked(self, spec: str, value) -> RobotFile:
        """A third-party ``load``'s answer as a RobotFile whose URDF is a regular file."""
        if isinstance(value, (str, os.PathLike)):
            try:
                return _load_urdf(os.fspath(value))
            except RobotModelError as exc:
                raise RobotModelError(f"robot '{spec}' (source '{self.name}'): {exc}") from None
        if not (isinstance(value, tuple) and len(value) == 3):
            raise RobotModelError(
                f"robot source '{self.name}': load({spec!r}) returned {type(value).__name__}, "
                "not a path or (name, urdf, package_dirs)"
            )
        name, urdf, dirs = value
        path = Path(urdf).expanduser()
        if not path.exists():
            raise RobotModelError(f"robot '{spec}' (source '{self.name}'): {path}: no such file")
        what = f"robot '{spec}' (source '{self.name}'): URDF file"
        check_regular_file(path, what, error=RobotModelError)
        dirs = [dirs] if isinstance(dirs, (str, os.PathLike)) else list(dirs or ())
        return RobotFile(str(name), path.resolve(), [os.fspath(d) for d in dirs])

    def __repr__(self) -> str:
        return f"RobotSource({self.name!r}, origin={self.origin!r}, source={self.source!r})"


_BUILT_IN = "built-in"
#: Source name -> source, in the order asked; ``urdf`` (a path) is always asked last.
ROBOT_SOURCES: dict[str, RobotSource] = {
    "bundled": RobotSource(
        "bundled",
        _load_bundled,
        claims=lambda text: text in BUNDLED,
        names=bundled_robot_names,
        origin=_BUILT_IN,
    ),
    "example-robot-data": RobotSource(
        "example-robot-data",
        _load_example_robot_data,
        claims=lambda text: text in ROBOTS,
        names=example_robot_data_names,
        origin=_BUILT_IN,
    ),
    "urdf": RobotSource("urdf", _load_urdf, claims=_looks_like_path, origin=_BUILT_IN),
}
_BUILTIN_NAMES = frozenset(ROBOT_SOURCES)


def register_robot_source(name: str, load, *, claims=None, names=None) -> RobotSource:
    """Add a source (asked after the built-in names, before paths); returns it.

    The arguments are :class:`RobotSource`'s. A source registered again under
    the same name replaces the first, in its place; a built-in's name
    (``bundled``, ``example-robot-data``, ``urdf``) cannot be taken.

    Examples
    --------
    >>> register_robot_source("mylab", lambda spec: LAB / spec.split(":")[1] / "robot.urdf")
    >>> load_robot("mylab:arm7")
    """
    if name in _BUILTIN_NAMES:
        raise RobotModelError(f"register_robot_source: '{name}' is a built-in robot source")
    source = RobotSource(name, load, claims=claims, names=names)
    ROBOT_SOURCES[name] = source
    return source


# -- entry points ----------------------------------------------------------------


def _entry_points() -> dict:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


_LOADED: dict[tuple[str, str], RobotSource] = {}


def _entry_point_source(ep) -> RobotSource:
    """The source entry point ``ep`` declares: a RobotSource, or a ``load(spec)`` function."""
    key = (ep.name, ep.value)
    if key in _LOADED:
        return _LOADED[key]
    dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
    where = f"{ep.value} ({dist})"
    try:
        obj = ep.load()
    except (Exception, SystemExit) as exc:
        raise _failure(ep.name, exc, f"entry point {ep.value} of {dist} cannot be loaded") from exc
    if isinstance(obj, RobotSource):
        source = RobotSource(
            ep.name, obj._load, claims=obj._claims, names=obj._names, origin="entry point"
        )
    elif callable(obj):
        source = RobotSource(ep.name, obj, origin="entry point")
    else:
        raise RobotModelError(
            f"robot source '{ep.name}' (entry point {where}): {type(obj).__name__} is "
            "neither a RobotSource nor a load(spec) function"
        )
    source.source = where
    _LOADED[key] = source
    return source


def _sources_for(text: str) -> Iterator[RobotSource]:
    """The sources asked for ``text``, in order (the module docstring)."""
    for name, source in list(ROBOT_SOURCES.items()):
        if name != "urdf":
            yield source
    prefix, colon, _ = text.partition(":")
    if colon and prefix and prefix not in ROBOT_SOURCES:
        ep = _entry_points().get(prefix)
        if ep is not None:
            yield _entry_point_source(ep)
    yield ROBOT_SOURCES["urdf"]


def available_robot_sources() -> list[RobotSource]:
    """Every source in the order asked: built-in names, registered, entry points (loaded), urdf."""
    out = [s for name, s in ROBOT_SOURCES.items() if name != "urdf"]
    for name, ep in sorted(_entry_points().items()):
        if name not in ROBOT_SOURCES:
            out.append(_entry_point_source(ep))
    return out + [ROBOT_SOURCES["urdf"]]


def known_robot_names() -> list[str]:
    """Every name :func:`~fsmc_pin.model.robot.load_robot` accepts (besides a path).

    The bundled names, example-robot-data's, then those registered sources list.
    """
    out = []
    for name, source in list(ROBOT_SOURCES.items()):
        if name != "urdf":
            out += [n for n in source.names() if n not in out]
    return out


def _unknown(text: str) -> RobotModelError:
    prefixes = [s.prefix for s in ROBOT_SOURCES.values() if s.prefix]
    prefixes += [f"{n}:" for n in sorted(_entry_points()) if n not in ROBOT_SOURCES]
    tail = (", or " + ", ".join(f"{p}..." for p in prefixes)) if prefixes else ""
    return RobotModelError(
        f"unknown robot '{text}': give a path to a .urdf file or one of "
        + ", ".join(known_robot_names())
        + tail
    )


def resolve_robot_source(spec: str | os.PathLike) -> RobotSource:
    """The source that resolves ``spec``: the first in order that claims it.

    Raises
    ------
    RobotModelError
        If no source claims it (the one line lists the known names), or a
        source's own code failed.
    """
    text = os.fspath(spec)
    for source in _sources_for(text):
        if source.claims(text):
            return source
    raise _unknown(text)


def resolve_spec(spec: str | os.PathLike) -> RobotFile:
    """Return (name, urdf path, package dirs) for a robot spec, as a :class:`RobotFile`.

    Raises
    ------
    RobotModelError
        For an unknown name, a missing file or a missing example-robot-data.
    """
    text = os.fspath(spec)
    return resolve_robot_source(text).load(text)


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
