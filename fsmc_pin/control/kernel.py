"""The kernel protocol: how any controller runs inside the compiled closed loop.

A controller that can run compiled returns a :class:`Kernel` from its
:meth:`~fsmc_pin.control.base.Controller.kernel` method. The compiled engine
(:mod:`fsmc_pin.sim.compiled`) knows only this protocol, never a controller
class; the built-in controllers use exactly the same one.

The step function
-----------------
A plain Python function decorated with :func:`kernel_step`, compiled by
numba with this fixed signature (all arrays float64, C-contiguous)::

    status = step(t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig)

===========  ============  ==================================================
argument     shape         meaning
===========  ============  ==================================================
t            scalar        time [s] of this sample
q, v         (nv,)         measured joint coordinates [rad or m], velocity
qd, vd, ad   (nv,)         reference position, velocity, acceleration
M, N         (nv, nv)      nominal inertia and Coriolis matrix at (q, v)
G, H         (nv,)         nominal gravity and friction torque at (q, v)
params       (p,)          the kernel's flat parameters (read only)
state        (m,)          the controller's state, read and updated in place
tau          (nv,)         output: the commanded torque [N m or N]
sig          (k, nv)       output: the signals, row r = ``signal_names[r]``
===========  ============  ==================================================

It returns 0, or a non-zero code when an input is unusable (a NaN, say);
the engine then reruns the whole simulation in the Python engine so that the
controller's own exception (raised by its ``_compute``) reaches the user.

M, N, G and H are computed by the engine, on the controller's *nominal*
model (:attr:`Kernel.nominal`, never the plant), and only those named in
:attr:`Kernel.needs`; the others are left unspecified. A model-free kernel
needs none.

The state
---------
The controller's public state (:attr:`~fsmc_pin.control.base.Controller.state_names`,
read by ``get_state()``) is packed into ``state`` in that order, each entry
flattened (:func:`pack_state`); after the run the engine writes the final
state and signals back (``set_state``), so a controller leaves a compiled run
exactly as it leaves a Python one.

Compilation and its cache
-------------------------
Compiled on first use with ``cache=True``: later processes load the machine
code from disk. The cache key includes a hash of the step's own source file
and of every file listed in ``sources`` (:func:`fsmc_pin.jit.cached_njit`),
so an edited kernel, or an edited helper file it names, is recompiled and
never runs stale. numba is imported only when a kernel is compiled.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import KernelError
from ..jit import cached_njit
from .base import Controller

__all__ = [
    "NEEDS",
    "Kernel",
    "KernelStep",
    "kernel_step",
    "step_signature",
    "pack_state",
    "unpack_state",
    "kernel_status",
]

#: The nominal-model terms a kernel may ask the engine for.
NEEDS = "MNGH"

_SIGNATURE = None


def step_signature():
    """The numba signature every step function is compiled with (imports numba)."""
    global _SIGNATURE
    if _SIGNATURE is None:
        from numba import types as nt  # deferred on purpose: numba costs ~0.4 s to import

        v1 = nt.float64[::1]
        m2 = nt.float64[:, ::1]
        _SIGNATURE = nt.int64(nt.float64, v1, v1, v1, v1, v1, m2, m2, v1, v1, v1, v1, v1, m2)
    return _SIGNATURE


class KernelStep:
    """A step function and the files its compiled code depends on (see :func:`kernel_step`).

    Attributes
    ----------
    py_func : function
        The plain Python step (also what a reader reads).
    sources : tuple
        Extra files (paths, modules or functions) hashed into the cache key.
    """

    def __init__(self, fn: Callable, sources: Iterable = ()):
        params = list(inspect.signature(fn).parameters)
        if len(params) != 14:
            raise KernelError(
                f"kernel step '{fn.__qualname__}' takes {len(params)} arguments; the protocol "
                "has 14: (t, q, v, qd, vd, ad, M, N, G, H, params, state, tau, sig)"
            )
        self.py_func = fn
        self.sources = tuple(sources)
        self.__name__ = fn.__name__
        self.__qualname__ = fn.__qualname__
        self.__doc__ = fn.__doc__
        self._dispatcher = None

    def compile(self, owner: str = ""):
        """The numba dispatcher, compiled (or loaded from the disk cache) on the first call.

        Raises
        ------
        KernelError
            Naming ``owner`` (the controller) and the step, with numba's first
            message line, if the step does not compile.
        """
        if self._dispatcher is None:
            try:
                self._dispatcher = cached_njit(self.py_func, step_signature(), sources=self.sources)
            except Exception as exc:  # numba's TypingError and friends
                first = next((ln for ln in str(exc).splitlines() if ln.strip()), repr(exc))
                where = f"controller '{owner}': " if owner else ""
                raise KernelError(
                    f"{where}kernel step '{self.__qualname__}' "
                    f"({inspect.getfile(self.py_func)}) does not compile: {first.strip()}"
                ) from None
        return self._dispatcher

    def __repr__(self) -> str:
        return f"KernelStep({self.__qualname__})"


def kernel_step(fn: Callable | None = None, *, sources: Iterable = ()):
    """Decorator: mark ``fn`` as a step function of the kernel protocol.

    Use as ``@kernel_step`` or ``@kernel_step(sources=[helpers_module])``
    when the step calls jitted helpers from other files (so that editing
    them recompiles the step). Compilation happens on first use.
    """
    if fn is None:
        return lambda f: KernelStep(f, sources)
    return KernelStep(fn, sources)


@dataclass
class Kernel:
    """What a controller hands the compiled engine.

    Attributes
    ----------
    step : KernelStep
        The step function (:func:`kernel_step`).
    params : ndarray
        Flat float64 parameters, laid out as the step reads them.
    nominal : Robot, optional
        The controller's nominal model, for the terms in ``needs``.
    needs : str
        Letters of ``"MNGH"``: the nominal terms the engine computes at the
        measured state before each step.
    """

    step: KernelStep
    params: np.ndarray
    nominal: object = None
    needs: str = ""

    def validated(self, controller) -> Kernel:
        """This kernel, checked against its controller; raises :class:`KernelError` naming it."""
        name = getattr(controller, "name", type(controller).__name__)
        if not isinstance(self.step, KernelStep):
            raise KernelError(
                f"controller '{name}': Kernel.step is a {type(self.step).__name__}, "
                "not a function decorated with @kernel_step"
            )
        try:
            params = np.ascontiguousarray(self.params, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise KernelError(f"controller '{name}': Kernel.params is not numeric") from None
        if not np.all(np.isfinite(params)):
            raise KernelError(f"controller '{name}': Kernel.params {params.tolist()} not finite")
        unknown = set(self.needs) - set(NEEDS)
        if unknown:
            raise KernelError(
                f"controller '{name}': Kernel.needs {self.needs!r} has {sorted(unknown)}; "
                f"use letters of {NEEDS!r}"
            )
        if self.needs and self.nominal is None:
            raise KernelError(
                f"controller '{name}': Kernel.needs {self.needs!r} but no nominal model is given"
            )
        if self.nominal is not None and getattr(self.nominal, "nv", None) != controller.n:
            raise KernelError(
                f"controller '{name}': nominal model has {getattr(self.nominal, 'nv', '?')} "
                f"joints, the controller {controller.n}"
            )
        return Kernel(self.step, params, self.nominal, "".join(sorted(set(self.needs))))


def pack_state(state: Mapping[str, np.ndarray], names: Iterable[str]) -> np.ndarray:
    """The flat float64 state of the kernel protocol: ``names`` in order, each flattened."""
    parts = [np.asarray(state[n], dtype=np.float64).reshape(-1) for n in names]
    return np.concatenate(parts) if parts else np.zeros(0)


def unpack_state(flat: np.ndarray, template: Mapping[str, np.ndarray], names) -> dict:
    """Inverse of :func:`pack_state`, with the shapes of ``template``."""
    out, i = {}, 0
    for n in names:
        shape = np.shape(template[n])
        size = int(np.prod(shape, dtype=int))
        out[n] = np.asarray(flat[i : i + size]).reshape(shape).copy()
        i += size
    return out


def _defining_class(cls: type, attr: str) -> type | None:
    for klass in cls.__mro__:
        if attr in vars(klass):
            return klass
    return None


def kernel_status(cls: type) -> tuple[bool, str | None]:
    """(True, None) if instances of ``cls`` may run compiled, else (False, why).

    A class has a kernel when it (or a base) overrides ``kernel``. A subclass
    that overrides ``_compute`` but inherits ``kernel`` changed the control
    law without changing the kernel: it runs in Python, never the stale law.
    """
    owner = _defining_class(cls, "kernel")
    if owner is None or owner is Controller:
        return False, f"{cls.__name__} has no kernel() (it runs in the Python engine)"
    law = _defining_class(cls, "_compute")
    if law is not None and law is not owner and issubclass(law, owner):
        return False, (
            f"{cls.__name__} overrides _compute (in {law.__name__}) but inherits kernel() "
            f"from {owner.__name__}: the kernel would run the old law"
        )
    return True, None
