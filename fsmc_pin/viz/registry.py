"""The viewer registry: every way to name a viewer backend, and the only list of their names.

A viewer backend is a name and a *factory*, called as

    factory(max_frames=N) -> BaseViewer

(``N`` the most key frames per run, a whole number >= 2, or None for no cap)
that returns a new, empty :class:`~fsmc_pin.viz.base.BaseViewer`; a
``BaseViewer`` subclass is its own factory. The names are

* the built-ins (:data:`VIEWERS`): ``meshcat``, the default
  (:class:`~fsmc_pin.viz.viewer.Viewer`: a live meshcat server, and static
  HTML files), and ``html`` (:class:`~fsmc_pin.viz.static.HtmlViewer`:
  static, self-contained HTML files only);
* one added with :func:`register_viewer`;
* one that an installed package declares in the entry-point group
  ``fsmc_pin.viewers``
  (``[project.entry-points."fsmc_pin.viewers"] mine = "pkg.mod:MyViewer"``),
  loaded when it is first named.

What ``fsmc-pin view --viewer NAME`` does with the viewer the factory made:
``add_result(result, robot=..., ghost=...)`` for each run; then, with
``--html FILE``, ``write_html(FILE, fps=..., speed=...)`` (a backend without
``write_html`` is refused before anything is simulated); without it, for a
backend whose class sets ``live = True``, ``play(fps=..., speed=..., host=...,
port=...)`` inside ``with viewer:``: a URL returned is printed and served
until Ctrl-C, None means the backend has shown the runs already (a window,
another program) and the command ends. A backend that draws without meshcat
reads :attr:`BaseViewer.runs <fsmc_pin.viz.base.BaseViewer.runs>`.

An unknown name is refused in one line naming the known ones. A third-party
backend's own code failing (its factory, ``add_result``, ``play``,
``write_html``: an exception or a ``sys.exit``) is an
:class:`~fsmc_pin.errors.InputError` naming the backend and the file and line
of its code where it happened.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field

from ..errors import FsmcError, InputError, user_code_failure, user_code_location
from .base import BaseViewer
from .scene import DEFAULT_MAX_FRAMES
from .static import HtmlViewer
from .viewer import Viewer

__all__ = [
    "DEFAULT_VIEWER",
    "ENTRY_POINT_GROUP",
    "VIEWERS",
    "ViewerBackend",
    "available_viewers",
    "make_viewer",
    "register_viewer",
    "resolve_viewer",
]

#: The entry-point group installed packages register viewer backends in.
ENTRY_POINT_GROUP = "fsmc_pin.viewers"

#: The backend ``fsmc-pin view`` uses unless ``--viewer`` names another.
DEFAULT_VIEWER = "meshcat"

#: Registry name -> factory: the built-ins, then any :func:`register_viewer` adds.
VIEWERS: dict[str, Callable[..., BaseViewer]] = {"meshcat": Viewer, "html": HtmlViewer}
_BUILTIN = frozenset(VIEWERS)


@dataclass(frozen=True)
class ViewerBackend:
    """A resolved viewer name.

    Attributes
    ----------
    name : str
        Its registry name.
    factory : callable
        ``factory(max_frames=N)`` returns a new :class:`~fsmc_pin.viz.base.BaseViewer`.
    origin : str
        ``"built-in"``, ``"registered"`` or ``"entry point"``.
    source : str
        Where it comes from: the factory's module, or the entry point and its
        distribution.
    """

    name: str
    factory: Callable = field(compare=False)
    origin: str
    source: str

    @property
    def doc(self) -> str:
        """The first line of the factory's docstring ("" if it has none)."""
        doc = inspect.getdoc(self.factory) or ""
        return doc.splitlines()[0] if doc else ""

    def create(self, *, max_frames=DEFAULT_MAX_FRAMES) -> BaseViewer:
        """A new viewer of this backend: ``factory(max_frames=max_frames)``, checked.

        Raises
        ------
        InputError
            If the factory fails (naming the backend and where) or returns
            something that is not a BaseViewer.
        """
        with self.guarded("factory"):
            viewer = self.factory(max_frames=max_frames)
        if not isinstance(viewer, BaseViewer):
            raise InputError(
                f"viewer '{self.name}': its factory returned {type(viewer).__name__}, "
                "not a fsmc_pin.viz.base.BaseViewer"
            )
        return viewer

    @contextlib.contextmanager
    def guarded(self, what: str = ""):
        """Run a third-party backend's code: its failure becomes one :class:`InputError` line.

        fsmc_pin's own errors pass unchanged; so does anything a built-in
        backend raises, and an exception no user code is in.
        """
        try:
            yield
        except FsmcError:
            raise
        except (Exception, SystemExit) as exc:
            if self.origin == "built-in":
                raise
            if isinstance(exc, SystemExit) or user_code_location(exc) is not None:
                raise user_code_failure("viewer", self.name, exc, what, error=InputError) from exc
            raise


def register_viewer(name: str, factory: Callable | None = None):
    """Add ``factory`` to the registry under ``name``; returns ``factory``.

    Without ``factory``, a decorator: ``@register_viewer("mine")`` above a
    :class:`~fsmc_pin.viz.base.BaseViewer` subclass (or a factory function).
    A built-in name cannot be taken over.
    """
    if factory is None:
        return lambda f: register_viewer(name, f)
    if not isinstance(name, str) or not name or ":" in name or name != name.strip():
        raise InputError(f"register_viewer: {name!r} is not a usable name")
    if name in _BUILTIN and VIEWERS[name] is not factory:
        raise InputError(f"register_viewer: '{name}' is a built-in viewer")
    if not callable(factory):
        raise InputError(f"register_viewer: the factory of '{name}' is not callable")
    VIEWERS[name] = factory
    return factory


def _entry_points() -> dict:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _load_entry_point(ep) -> ViewerBackend:
    dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
    try:
        factory = ep.load()
    except (Exception, SystemExit) as exc:
        what = f"entry point {ep.value} of {dist} cannot be loaded"
        raise user_code_failure("viewer", ep.name, exc, what, error=InputError) from exc
    if not callable(factory):
        raise InputError(
            f"viewer '{ep.name}' (entry point {ep.value} of {dist}): "
            f"{type(factory).__name__} is not a factory (a callable)"
        )
    return ViewerBackend(ep.name, factory, "entry point", f"{ep.value} ({dist})")


def resolve_viewer(name: str) -> ViewerBackend:
    """The :class:`ViewerBackend` of a registry name (built-in, registered or entry point).

    Raises
    ------
    InputError
        If the name is unknown (the one line lists the known ones) or its
        entry point cannot be loaded.
    """
    if not isinstance(name, str) or not name:
        raise InputError(f"viewer name {name!r} is not a non-empty string")
    if name in VIEWERS:
        factory = VIEWERS[name]
        origin = "built-in" if name in _BUILTIN else "registered"
        return ViewerBackend(name, factory, origin, getattr(factory, "__module__", "?"))
    eps = _entry_points()
    if name in eps:
        return _load_entry_point(eps[name])
    known = sorted(set(VIEWERS) | set(eps))
    raise InputError(f"unknown viewer '{name}': known are {', '.join(known)}")


def available_viewers() -> list[ViewerBackend]:
    """The built-in and registered backends, then every entry point (loaded)."""
    out = [resolve_viewer(name) for name in VIEWERS]
    for name, ep in sorted(_entry_points().items()):
        if name not in VIEWERS:
            out.append(_load_entry_point(ep))
    return out


def make_viewer(name: str = DEFAULT_VIEWER, *, max_frames=DEFAULT_MAX_FRAMES) -> BaseViewer:
    """A new, empty viewer of the backend ``name`` (see the module docstring).

    Parameters
    ----------
    name : str
        A registry name: ``"meshcat"`` (default), ``"html"``, or one
        registered (:func:`register_viewer`, the ``fsmc_pin.viewers`` entry points).
    max_frames : int or None
        Most key frames per run (default 1800); None for no cap.

    Raises
    ------
    InputError
        If the name is unknown or the backend cannot make a viewer.
    """
    return resolve_viewer(name).create(max_frames=max_frames)
