"""The control-law protocol (version 2): a controller's law written once, for both engines.

A controller states its law as one plain Python function decorated with
:func:`control_law` and names it in its class (``law = my_law``). The same
function runs in both engines: compiled by numba inside the compiled
closed loop (:mod:`fsmc_pin.sim.compiled`), compiled and bounds-checked
when the Python engine calls the controller, or as plain Python under
``engine="debug"`` (pdb and ``print`` work there). There is no second copy
of the law and no hand-computed offset: the law's arguments are *named*, and
each name says where its value comes from.

The law's arguments
-------------------
===========================  ==========  ============================================
name                         shape       meaning
===========================  ==========  ============================================
``t``                        scalar      time [s] of this sample
``q``, ``v``                 (nv,)       measured joint coordinates [rad or m], velocity
``qd``, ``vd``, ``ad``       (nv,)       reference position, velocity, acceleration
``M``, ``N``                 (nv, nv)    nominal inertia and Coriolis matrix at (q, v)
``G``, ``H``                 (nv,)       nominal gravity and friction torque at (q, v)
``tau_prev``                 (nv,)       the torque last applied (after saturation) [N m or N]
``tau``                      (nv,)       output: the commanded torque [N m or N] (required)
``scratch``                  any         work array (:meth:`~.base.Controller.scratch_shape`)
a name in ``signal_names``   (nv,)       output: that signal, written every sample
a name in ``state_names``    its shape   that state, read and updated in place
any other name               its value   a *constant*: the controller's attribute of
                                         that name when the run starts (a float array,
                                         a float, an int or a bool, typed as such)
===========================  ==========  ============================================

The protocol inputs (``t`` ... ``tau_prev``) appear in the order of
:data:`INPUTS` (a law with ``qd`` before ``q`` is refused, as pluggy refuses a
misspelt hook argument); after them come the law's own names in any order.
The nominal terms M, N, G and H are computed, on the controller's nominal
model (its ``robot`` attribute; never the plant), only if the law names
them. A law may ``return`` a status: 0 for success, anything else stops the
run with an error naming the controller.

A scalar state (a sample counter, say) reaches the law as a one-element
array (``samples[0] += 1``) and comes back to its attribute with its type.

Compilation and its cache
-------------------------
The framework generates, once per (law, layout), a small adapter with the
engine's fixed signature that slices the law's arguments out of one flat
buffer (:mod:`.binding`); it is compiled with ``cache=True`` from a file
in the cache directory, keyed by the contents of the law's file and of
every file in ``sources``, so an edited law is recompiled and never runs
stale. numba is imported only when a law is compiled.
"""

from __future__ import annotations

import ast
import inspect
import textwrap
from collections.abc import Callable, Iterable

from ..errors import KernelError

__all__ = [
    "PROTOCOL_VERSION",
    "INPUTS",
    "NOMINAL_TERMS",
    "ControlLaw",
    "control_law",
    "lazy_law",
    "kernel_status",
    "controller_name",
]

#: The version of the law protocol this fsmc_pin runs.
PROTOCOL_VERSION = 2
#: The protocol's inputs, in the order a law must list the ones it uses.
INPUTS = ("t", "q", "v", "qd", "vd", "ad", "M", "N", "G", "H", "tau_prev")
#: The nominal-model terms the engine computes for a law that names them.
NOMINAL_TERMS = "MNGH"
#: The names the protocol gives the law besides its inputs.
OUTPUTS = ("tau", "scratch")

_VERSION_1_STEP = ("t", "q", "v", "qd", "vd", "ad", "M", "N", "G", "H", "params", "state")


def _returns_value(fn: Callable) -> bool:
    """True if ``fn``'s body has a ``return <value>`` (its status)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError):
        return True
    body = tree.body[0]
    for node in ast.walk(body):
        if isinstance(node, (ast.FunctionDef, ast.Lambda)) and node is not body:
            continue
        if isinstance(node, ast.Return) and node.value is not None:
            return True
    return False


class ControlLaw:
    """A control law of the protocol (see the module docstring), made by :func:`control_law`.

    Attributes
    ----------
    py_func : function
        The plain Python law (what a reader reads, and what ``engine="debug"`` runs).
    args : tuple of str
        Its argument names, in order.
    inputs : tuple of str
        The protocol inputs it names (a subsequence of :data:`INPUTS`).
    needs : str
        The nominal terms it names (letters of ``"MNGH"``).
    sources : tuple
        Extra files (paths, modules or functions) hashed into the cache key.
    protocol : int
        The protocol version it is written for.
    returns_status : bool
        True if the law returns a status (else the adapter returns 0).
    """

    def __init__(self, fn: Callable, sources: Iterable = (), protocol: int = PROTOCOL_VERSION):
        where = f"control law '{getattr(fn, '__qualname__', fn)}'"
        if not inspect.isfunction(fn):
            raise KernelError(f"{where}: is a {type(fn).__name__}, not a plain Python function")
        if protocol != PROTOCOL_VERSION:
            raise KernelError(
                f"{where} is written for law protocol {protocol!r}; this fsmc_pin runs "
                f"protocol {PROTOCOL_VERSION} (docs/api.md, 'Writing a controller')"
            )
        sig = inspect.signature(fn)
        args = tuple(sig.parameters)
        for p in sig.parameters.values():
            if p.kind not in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) or (
                p.default is not p.empty
            ):
                raise KernelError(
                    f"{where}: argument '{p.name}' must be a plain positional argument "
                    "(no default, *args, **kwargs or keyword-only)"
                )
        if args[: len(_VERSION_1_STEP)] == _VERSION_1_STEP:
            raise KernelError(
                f"{where} has the protocol-1 step signature (t, q, v, ..., params, state, tau, "
                f"sig); this fsmc_pin runs protocol {PROTOCOL_VERSION}: name the law's "
                "arguments instead (docs/api.md, 'Writing a controller')"
            )
        if "tau" not in args:
            raise KernelError(f"{where}: has no argument 'tau' (the torque it writes)")
        inputs = tuple(a for a in args if a in INPUTS)
        expected = tuple(a for a in INPUTS if a in inputs)
        if inputs != expected:
            raise KernelError(
                f"{where}: the protocol inputs {', '.join(inputs)} are out of order; the "
                f"protocol's order is {', '.join(expected)} (of {', '.join(INPUTS)})"
            )
        self.py_func = fn
        self.args = args
        self.inputs = inputs
        self.needs = "".join(c for c in NOMINAL_TERMS if c in args)
        self.sources = tuple(sources)
        self.protocol = protocol
        self.returns_status = _returns_value(fn)
        self.__name__ = fn.__name__
        self.__qualname__ = fn.__qualname__
        self.__doc__ = fn.__doc__
        self.__module__ = fn.__module__

    @property
    def file(self) -> str:
        """The file that defines the law."""
        return inspect.getfile(self.py_func)

    def __call__(self, *args):
        """Run the plain Python law (for tests and pdb)."""
        return self.py_func(*args)

    def __repr__(self) -> str:
        return f"ControlLaw({self.__qualname__})"


def control_law(fn: Callable | None = None, *, sources: Iterable = (), protocol=PROTOCOL_VERSION):
    """Decorator: mark ``fn`` as a control law of the protocol (see the module docstring).

    Use as ``@control_law`` or ``@control_law(sources=[helpers_module])``
    when the law calls jitted helpers from other files (so that editing
    them recompiles it). ``protocol`` is the version the law is written
    for; another version than :data:`PROTOCOL_VERSION` is refused.

    Raises
    ------
    KernelError
        On a malformed law (one line naming it and the rule).
    """
    if fn is None:
        return lambda f: ControlLaw(f, sources, protocol)
    return ControlLaw(fn, sources, protocol)


class lazy_law:  # noqa: N801 - used like a decorator-made attribute
    """A class attribute naming a law by ``"module:name"``, imported when first read.

    For laws whose module imports numba at import time (jitted helpers):
    ``law = lazy_law("my_pkg.my_kernels:my_law")`` keeps ``import my_pkg``
    free of numba's ~0.4 s import until the law is needed.
    """

    def __init__(self, path: str):
        self.path = path
        self._law = None

    def __get__(self, obj, owner=None):
        if self._law is None:
            import importlib

            module, _, name = self.path.partition(":")
            self._law = getattr(importlib.import_module(module), name)
        return self._law


def controller_name(controller) -> str:
    """The name messages use: the class's ``name``, else (not set) the class's own name."""
    cls = type(controller)
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name or name == "controller":  # Controller's default
        return cls.__name__
    return name


_BASE = __name__.rsplit(".", 1)[0] + ".base"  # the Controller base class's module


def _defining_class(cls: type, attr: str) -> type | None:
    for klass in cls.__mro__:
        if attr in vars(klass):
            return klass
    return None


def kernel_status(cls: type) -> tuple[bool, str | None]:
    """(True, None) if instances of ``cls`` may run compiled, else (False, why).

    A class runs compiled when it (or a base) names a :class:`ControlLaw` in
    ``law``. A subclass that overrides ``_compute`` but inherits ``law``
    changed the control law in Python only: it runs in Python, never the
    stale law. A class with a protocol-1 ``kernel()`` method is told so.
    """
    base = next(
        (k for k in cls.__mro__ if k.__module__ == _BASE and k.__name__ == "Controller"), None
    )
    law_owner = _defining_class(cls, "law")
    law = getattr(cls, "law", None)
    kernel_owner = _defining_class(cls, "kernel")
    if kernel_owner is not None and kernel_owner is not base:
        return False, (
            f"{cls.__name__} defines kernel(), the law protocol 1; fsmc_pin runs protocol "
            f"{PROTOCOL_VERSION}: set law = <a @control_law function> (docs/api.md)"
        )
    if law is None or law_owner is None:
        return False, f"{cls.__name__} has no law (it runs in the Python engine)"
    if not isinstance(law, ControlLaw):
        return False, (
            f"{cls.__name__}.law is a {type(law).__name__}, not a function decorated with "
            "@control_law"
        )
    compute = _defining_class(cls, "_compute")
    if compute is not None and compute is not base and issubclass(compute, law_owner):
        return False, (
            f"{cls.__name__} overrides _compute (in {compute.__name__}) but inherits law "
            f"from {law_owner.__name__}: the compiled law would be the old one"
        )
    return True, None
