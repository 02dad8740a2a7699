"""numba compilation that is cached on disk and never stale (bottom layer, used by control and sim).

numba's on-disk cache (``cache=True``) keys a compiled function by its own
source file's modification time and size only. A function that calls
jitted helpers defined in *another* file keeps its cached machine code when
that other file changes, and would run stale. :func:`cached_njit` closes
that hole: it compiles a renamed copy of the function whose name carries a
hash of the *contents* of every source file the compiled code depends on
(the function's own file plus the ones listed), so a changed file means a
new cache entry and a fresh compile, while an unchanged tree loads from
the cache in a new process.

numba is imported on first use only (it takes ~0.4 s to import).
"""

from __future__ import annotations

import hashlib
import inspect
import types
from collections.abc import Callable, Iterable
from pathlib import Path

__all__ = ["source_hash", "cached_njit"]


def _source_path(item) -> Path:
    if isinstance(item, types.ModuleType):
        return Path(inspect.getfile(item))
    if callable(item) and not isinstance(item, (str, Path)):
        return Path(inspect.getfile(getattr(item, "py_func", item)))
    return Path(item)


def source_hash(sources: Iterable) -> str:
    """12 hex digits of the SHA-256 of the contents of ``sources`` (paths, modules or functions).

    Order matters only through the set of files (duplicates are dropped);
    a missing file hashes as its name, so the error surfaces when compiling.
    """
    digest = hashlib.sha256()
    for path in sorted({_source_path(s).resolve() for s in sources}):
        digest.update(str(path.name).encode())
        try:
            digest.update(path.read_bytes())
        except OSError:
            digest.update(b"<missing>")
    return digest.hexdigest()[:12]


def _renamed(fn: Callable, tag: str) -> Callable:
    """A copy of ``fn`` (same code, globals, defaults) whose qualified name ends in ``tag``."""
    copy = types.FunctionType(
        fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__
    )
    copy.__qualname__ = f"{fn.__qualname__}__src{tag}"
    copy.__module__ = fn.__module__
    copy.__doc__ = fn.__doc__
    copy.__kwdefaults__ = fn.__kwdefaults__
    return copy


def cached_njit(fn: Callable, signature=None, *, sources: Iterable = ()) -> Callable:
    """``numba.njit(signature, cache=True, nogil=True)`` of ``fn``, keyed by its sources' contents.

    Parameters
    ----------
    fn : function
        A plain Python function numba can compile.
    signature : numba signature, optional
        Explicit signature (then compiled now, or loaded from the cache).
    sources : iterable of path, module or function
        Files whose contents the compiled code depends on besides ``fn``'s
        own file (e.g. the file of a jitted helper it calls).
    """
    import numba  # deferred on purpose: importing numba costs ~0.4 s

    tag = source_hash([fn, *sources])
    copy = _renamed(fn, tag)
    if signature is None:
        return numba.njit(cache=True, nogil=True)(copy)
    return numba.njit(signature, cache=True, nogil=True)(copy)
