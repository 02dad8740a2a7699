"""A controller's law bound to its data: one flat buffer, guard cells, the generated adapter.

:class:`LawBinding` lays out everything a law reads or writes besides the
protocol inputs (its constants, state, signals, torque and scratch) in one
float64 buffer, each entry between *guard cells* that hold a sentinel: a law
that writes past one of its arrays changes a guard, and the run stops with
an error naming the controller and the array (never a corrupted heap or a
crash). It generates the adapter: a function with the engine's fixed
signature ``status = step(t, q, v, qd, vd, ad, M, N, G, H, tau_prev, mem)``
that slices the law's named arguments out of ``mem`` and calls the law.
Three forms of the same adapter exist:

* ``"compiled"``: numba, inside the compiled closed loop (the law inlined
  into the adapter), bounds-checked too (:data:`LOOP_BOUNDS_CHECK`): an index
  outside an array, at any sample, raises ``IndexError`` out of the loop,
  and the run is redone in the Python engine, where the same sample raises
  the one-line error below (``benchmarks/bench_guard.py`` measures the cost);
* ``"checked"``: numba with bounds checking, called from Python (the
  Python engine, and the first sample of every compiled run, as a probe):
  an index outside an array is an ``IndexError``, reported in one line;
* ``"python"``: the plain Python law (``engine="debug"``).

The guard cells catch what bounds checks cannot: a write into a constant,
and a write past an array by a jitted helper the law calls (helpers are
compiled with their own options; compile yours with ``boundscheck=True``
to have their indices checked too).

The adapters are written to files in :func:`law_cache_dir`, named by a hash
of the law's source files and of the adapter itself, so numba's disk cache
reuses them in every later process and an edited law is never stale.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
import tempfile
import types
from pathlib import Path

import numpy as np

from ..errors import ControllerError, InputError, KernelError
from ..jit import source_hash
from .kernel import INPUTS, ControlLaw, controller_name, kernel_status

__all__ = [
    "LawBinding",
    "law_cache_dir",
    "SENTINEL",
    "adapter_signature",
    "compile_record",
    "record_compile",
]

#: The value every guard cell holds (no law writes exactly this by accident).
SENTINEL = -1.2345678912345678e300
#: Whether the compiled loop's law is bounds-checked (every index, every sample). Its
#: cost is measured by benchmarks/bench_guard.py, which turns it off for its baseline.
LOOP_BOUNDS_CHECK = True
_GUARD = 16  # cells between two entries
_EDGE = 64  # cells before the first and after the last entry

_SIGNATURE = None
_MODULES: dict[str, types.ModuleType] = {}
_DISPATCHERS: dict[tuple[str, str], object] = {}


def adapter_signature():
    """The numba signature of every adapter (imports numba)."""
    global _SIGNATURE
    if _SIGNATURE is None:
        from numba import types as nt  # deferred on purpose: numba costs ~0.4 s to import

        v1, m2 = nt.float64[::1], nt.float64[:, ::1]
        _SIGNATURE = nt.int64(nt.float64, v1, v1, v1, v1, v1, m2, m2, v1, v1, v1, v1)
    return _SIGNATURE


def law_cache_dir() -> Path:
    """Where generated adapters live: ``$FSMC_PIN_CACHE_DIR``, else the user's cache folder."""
    env = os.environ.get("FSMC_PIN_CACHE_DIR")
    if env:
        base = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "fsmc_pin"
    for folder in (base / "laws", Path(tempfile.gettempdir()) / f"fsmc_pin-laws-{os.getuid()}"):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if os.access(folder, os.W_OK):
                return folder
        except OSError:
            continue
    raise KernelError(f"no writable folder for compiled laws (tried {base / 'laws'})")


def _record_path(law: ControlLaw) -> Path:
    name = f"{law.__module__}.{law.__qualname__}".replace("<", "").replace(">", "")
    return law_cache_dir() / "status" / f"{name}-{source_hash([law.py_func, *law.sources])}.json"


def compile_record(law: ControlLaw) -> dict | None:
    """What the last compilation of this exact law did, or None if it was never compiled.

    ``{"compiled": True}`` or ``{"compiled": False, "error": "<one line>"}``;
    written by :meth:`LawBinding.adapter`, keyed by the law's source files
    (an edited law has no record until it compiles again).
    """
    try:
        data = json.loads(_record_path(law).read_text())
    except (OSError, ValueError, KernelError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("compiled"), bool) else None


def law_status(cls: type) -> tuple[bool | None, str | None]:
    """(compiled, why not) of ``cls``'s law, from its compile record (see describe())."""
    compiled, why = kernel_status(cls)
    if not compiled:
        return False, why
    try:
        record = compile_record(cls.law)
    except Exception as exc:  # a lazy law that cannot be imported
        return False, f"its law cannot be imported: {type(exc).__name__}: {exc}"
    if record is None:
        return None, (
            "it has a law that has not been compiled yet (fsmc-pin controllers --compile, "
            "or fsmc-pin check-controller SPEC, compiles it)"
        )
    if not record["compiled"]:
        return False, f"its law does not compile: {record.get('error', '')}"
    return True, None


def record_compile(law: ControlLaw, compiled: bool, error: str = "") -> None:
    """Write :func:`compile_record`'s record of ``law``: it compiled, or why not."""
    try:
        path = _record_path(law)
        path.parent.mkdir(exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"compiled": compiled, **({"error": error} if error else {})}))
        os.replace(tmp, path)
    except (OSError, KernelError):  # a record is a convenience: never fail a run for it
        pass


def _constant(controller, arg: str, law: ControlLaw):
    """(kind, float64 values, shape) of the constant ``arg``; KernelError naming it otherwise."""
    where = f"controller '{controller_name(controller)}': law '{law.__name__}' argument '{arg}'"
    if not hasattr(controller, arg):
        raise KernelError(
            f"{where} is not a protocol name ({', '.join(INPUTS)}, tau, scratch), a signal, "
            "a state, or an attribute of the controller"
        )
    value = getattr(controller, arg)
    if isinstance(value, (bool, np.bool_)):
        return "bool", np.array([float(value)]), ()
    if isinstance(value, (int, np.integer)):
        if abs(int(value)) > 2**53:
            raise KernelError(f"{where}: the int {value} does not fit a float64 exactly")
        return "int", np.array([float(value)]), ()
    if isinstance(value, str):
        raise KernelError(
            f"{where}: is the str {value!r}; give the law a bool or an int instead "
            "(e.g. self.use_x = option == 'x')"
        )
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise KernelError(
            f"{where}: is a {type(value).__name__}, not a number, a bool or a float array"
        ) from None
    if np.isnan(arr).any():
        raise KernelError(f"{where}: holds NaN")
    kind = "float" if arr.ndim == 0 else "array"
    return kind, arr.reshape(-1), arr.shape


class _Entry:
    __slots__ = ("name", "role", "kind", "start", "size", "shape")

    def __init__(self, name, role, kind, start, size, shape):
        self.name, self.role, self.kind = name, role, kind
        self.start, self.size, self.shape = start, size, shape

    def expression(self) -> str:
        a, b = self.start, self.start + self.size
        if self.kind == "bool":
            return f"(mem[{a}] != 0.0)"
        if self.kind == "int":
            return f"int(mem[{a}])"
        if self.kind == "float":
            return f"mem[{a}]"
        if len(self.shape) <= 1 or self.role == "scalar_state":
            return f"mem[{a}:{b}]"
        return f"mem[{a}:{b}].reshape({tuple(int(s) for s in self.shape)!r})"


def _numba_reason(exc: BaseException, law: ControlLaw) -> str:
    """numba's first useful line, and where in the law's file it points."""
    text = str(exc)
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    useful = [ln for ln in lines if not ln.startswith("Failed in")]
    reason = useful[0] if useful else repr(exc)
    if reason.endswith(":") and len(useful) > 1:  # "... found for signature:" then the signature
        reason = f"{reason} {useful[1].lstrip('> ')}"
    law_file = Path(law.file).name
    places = re.findall(r'File "([^"]+)", line (\d+)', text)
    mine = [f"{Path(f).name}:{n}" for f, n in places if Path(f).name == law_file]
    where = f" at {mine[-1]}" if mine else ""
    return f"{reason}{where}"


def _importable(fn) -> None:
    """Make ``fn``'s module importable by name: numba's disk cache imports it on load.

    A plugin loaded from a file path has a module that is not in
    ``sys.modules``; a stand-in holding its globals is registered under its name.
    """
    name = fn.__module__
    if name and name not in sys.modules:
        stand_in = types.ModuleType(name)
        stand_in.__dict__.update(fn.__globals__)
        sys.modules[name] = stand_in


class LawBinding:
    """``controller``'s law and the layout of its data (see the module docstring).

    Parameters
    ----------
    controller : Controller
        Read now for its constants, state shapes, signals and scratch shape.
    """

    def __init__(self, controller):
        law = type(controller).law
        self.controller = controller
        self.law = law
        self.name = controller_name(controller)
        n = controller.n
        state_names = tuple(getattr(controller, "state_names", ()))
        signal_names = tuple(getattr(controller, "signal_names", ()))
        entries, offset = [], _EDGE
        self._guards = [(0, _EDGE)]

        def add(name, role, kind, size, shape):
            nonlocal offset
            entries.append(_Entry(name, role, kind, offset, size, shape))
            offset += size
            self._guards.append((offset, offset + _GUARD))
            offset += _GUARD

        const_values = {}
        for arg in law.args:
            if arg in INPUTS:
                continue
            if arg == "tau":
                add(arg, "tau", "array", n, (n,))
            elif arg == "scratch":
                shape = tuple(int(s) for s in controller.scratch_shape())
                add(arg, "scratch", "array", int(np.prod(shape, dtype=int)), shape)
            elif arg in signal_names:
                add(arg, "signal", "array", n, (n,))
            elif arg in state_names:
                shape = np.shape(getattr(controller, arg))
                scalar = shape == ()
                size = max(1, int(np.prod(shape, dtype=int)))
                add(arg, "scalar_state" if scalar else "state", "array", size, shape)
            else:
                kind, values, shape = _constant(controller, arg, law)
                add(arg, "const", kind, values.size, shape)
                const_values[arg] = values
        missing = [s for s in signal_names if s not in law.args]
        if missing:
            raise KernelError(
                f"controller '{self.name}': law '{law.__name__}' does not take the signal(s) "
                f"{', '.join(missing)} it declares in signal_names"
            )
        self._guards[-1] = (self._guards[-1][0], self._guards[-1][0] + _EDGE)
        self.size = self._guards[-1][1]
        self.entries = {e.name: e for e in entries}
        self.tau = self.entries["tau"]
        self.signals = [self.entries[s] for s in signal_names]
        self.states = [self.entries[s] for s in state_names if s in self.entries]
        self.consts = [e for e in entries if e.role == "const"]
        self.mem = np.full(self.size, SENTINEL)
        for e in entries:
            self.mem[e.start : e.start + e.size] = 0.0
        for e in self.consts:
            self.mem[e.start : e.start + e.size] = const_values[e.name]
        self._const_copy = {e.name: const_values[e.name].copy() for e in self.consts}
        # One index array each, so that a sample checks and restores in one numpy call.
        ranges = [np.arange(a, b) for a, b in self._guards]
        self._guard_idx = np.concatenate(ranges)
        self._const_idx = np.concatenate(
            [np.arange(e.start, e.start + e.size) for e in self.consts] or [np.zeros(0, int)]
        )
        self._const_vals = self.mem[self._const_idx].copy()
        self.source = self._adapter_source()
        self.key = hashlib.sha256(
            # The module's name too: numba's cache imports it by name when it loads.
            (source_hash([law.py_func, *law.sources]) + law.__module__ + self.source).encode()
        ).hexdigest()[:16]
        self._python = None
        self._mats = (np.zeros((n, n)), np.zeros((n, n)), np.zeros(n), np.zeros(n))

    # -- the adapter -------------------------------------------------------------
    def _adapter_source(self) -> str:
        args = ", ".join(a if a in INPUTS else self.entries[a].expression() for a in self.law.args)
        head = "def {fn}(t, q, v, qd, vd, ad, M, N, G, H, tau_prev, mem):\n"
        if self.law.returns_status:
            body = "    return {law}(" + args + ")\n"
        else:
            body = "    {law}(" + args + ")\n    return 0\n"
        text = f"# fsmc_pin: the adapter of law {self.law.__qualname__} (protocol 2)\n"
        text += "\n\n" + (head + body).format(fn="step_checked", law="_law_checked")
        loop = (head + body).format(fn="step", law="_law")
        # The options the loop's form is compiled with: part of the key (numba's disk
        # cache keys a function by its own source only).
        options = f"# loop form: boundscheck={LOOP_BOUNDS_CHECK}, law inlined\n"
        return text + "\n\n" + options + loop

    def _module(self) -> types.ModuleType:
        mod = _MODULES.get(self.key)
        if mod is not None:
            return mod
        folder = law_cache_dir()
        path = folder / f"law_{self.law.__name__}_{self.key}.py"
        if not path.exists() or path.read_text() != self.source:
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            tmp.write_text(self.source)
            os.replace(tmp, path)
        mod = types.ModuleType(f"fsmc_pin_law_{self.key}")
        mod.__file__ = str(path)
        exec(compile(self.source, str(path), "exec"), mod.__dict__)
        # numba's disk cache refers to the adapter's module by name when it loads it.
        sys.modules[mod.__name__] = mod
        _MODULES[self.key] = mod
        return mod

    def adapter(self, mode: str = "compiled"):
        """The adapter in ``mode`` ("compiled", "checked" or "python"); compiles on first use.

        Raises
        ------
        KernelError
            Naming the controller, the law and numba's first useful line (with
            the line of the law it points at) if the law does not compile.
        """
        if mode == "python":
            if self._python is None:
                ns = {"_law": self.law.py_func, "_law_checked": self.law.py_func}
                exec(compile(self.source, f"<adapter of {self.law.__qualname__}>", "exec"), ns)
                self._python = ns["step_checked"]  # no try: pdb sees the law's own error
            return self._python
        cached = _DISPATCHERS.get((self.key, mode))
        if cached is not None:
            return cached
        import numba  # deferred on purpose: importing numba costs ~0.4 s

        _importable(self.law.py_func)
        mod = self._module()
        checked = mode == "checked"
        try:
            if checked:
                mod._law_checked = numba.njit(boundscheck=True, error_model="numpy")(
                    self.law.py_func
                )
                fn = numba.njit(
                    adapter_signature(), cache=True, boundscheck=True, error_model="numpy"
                )(mod.step_checked)
            else:
                # Inlined into the adapter, the law's arrays are views the compiler sees
                # through: as fast as protocol 1's offsets (measured, bench_simulate.py).
                # Bounds-checked: an index outside an array raises IndexError out of the
                # loop, and the run is redone in Python, which names the sample.
                options = dict(nogil=True, error_model="numpy", boundscheck=LOOP_BOUNDS_CHECK)
                try:
                    mod._law = numba.njit(inline="always", **options)(self.law.py_func)
                    fn = numba.njit(adapter_signature(), cache=True, **options)(mod.step)
                except Exception:  # numba cannot inline every law (fsmc_i's): then called
                    mod._law = numba.njit(**options)(self.law.py_func)
                    fn = numba.njit(adapter_signature(), cache=True, **options)(mod.step)
        except Exception as exc:  # numba's TypingError and friends
            reason = _numba_reason(exc, self.law)
            record_compile(self.law, False, reason)
            raise KernelError(
                f"controller '{self.name}': law '{self.law.__name__}' ({Path(self.law.file).name})"
                f" does not compile: {reason}"
            ) from exc
        if not checked:
            record_compile(self.law, True)
        _DISPATCHERS[(self.key, mode)] = fn
        return fn

    # -- data in and out -----------------------------------------------------------
    def new_mem(self) -> np.ndarray:
        """A fresh buffer: guards, constants, and the controller's current state."""
        mem = self.mem.copy()
        self.pack_state(mem)
        return mem

    def pack_state(self, mem: np.ndarray) -> None:
        """Write the controller's state attributes into ``mem``."""
        c = self.controller
        for e in self.states:
            mem[e.start : e.start + e.size] = np.ravel(getattr(c, e.name))

    def unpack(self, mem: np.ndarray) -> None:
        """Copy the state and the signals in ``mem`` back to the controller."""
        c = self.controller
        for e in self.states:
            part = mem[e.start : e.start + e.size]
            current = getattr(c, e.name)
            if isinstance(current, np.ndarray):
                current[...] = part.reshape(current.shape)
            else:  # a Python number (a counter): keep its type
                setattr(c, e.name, type(current)(part[0]))
        for e in self.signals:
            c.signals[e.name][:] = mem[e.start : e.start + e.size]

    def check_memory(self, mem: np.ndarray, when: str = "") -> None:
        """Raise KernelError if the law wrote outside its arrays or into a constant."""
        if (mem[self._guard_idx] == SENTINEL).all() and (
            mem[self._const_idx] == self._const_vals
        ).all():
            return  # the common case, in two numpy calls; below, which entry it was
        for k, (a, b) in enumerate(self._guards):
            if not np.all(mem[a:b] == SENTINEL):
                before = "the start" if k == 0 else f"'{self._entry_before(a).name}'"
                raise KernelError(
                    f"controller '{self.name}': law '{self.law.__name__}' wrote outside its "
                    f"arrays (past {before}){when}; nothing after that sample can be trusted"
                )
        for e in self.consts:
            part = mem[e.start : e.start + e.size]
            if not np.array_equal(part, self._const_copy[e.name], equal_nan=True):
                raise KernelError(
                    f"controller '{self.name}': law '{self.law.__name__}' wrote into its "
                    f"constant '{e.name}'{when}; constants are read only"
                )

    def _entry_before(self, offset: int) -> _Entry:
        return max((e for e in self.entries.values() if e.start < offset), key=lambda e: e.start)

    def nominal_terms(self, q, v):
        """(M, N, G, H) of the controller's nominal model at (q, v); only those the law needs."""
        M, N, G, H = self._mats
        needs = self.law.needs
        if needs:
            rob = self.controller.robot
            cfg = rob.configuration(q)
            if "M" in needs:
                M = rob.mass_matrix(cfg)
            if "N" in needs:
                N = rob.coriolis_matrix(cfg, v)
            if "G" in needs:
                G = rob.gravity(cfg)
            if "H" in needs:
                H = rob.friction_torque(v)
        return (
            np.ascontiguousarray(M, dtype=np.float64),
            np.ascontiguousarray(N, dtype=np.float64),
            np.ascontiguousarray(G, dtype=np.float64),
            np.ascontiguousarray(H, dtype=np.float64),
        )

    def call(self, t, q, v, qd, vd, ad, mode: str = "checked") -> np.ndarray:
        """One sample in Python (the Python engine): the torque, with state and signals updated."""
        c = self.controller
        t = float(t)
        total = q.sum() + v.sum() + qd.sum() + vd.sum() + ad.sum()
        if total != total:  # a NaN somewhere (or inf - inf): find it, naming the joint
            for what, x in (("q", q), ("q'", v), ("qd", qd), ("qd'", vd), ("qd''", ad)):
                if np.isnan(x).any():
                    j = int(np.flatnonzero(np.isnan(x))[0])
                    raise InputError(f"{what}: joint '{c.joint_names[j]}' is NaN")
        M, N, G, H = self.nominal_terms(q, v)
        mem = self.mem
        mem[self._const_idx] = self._const_vals  # as read at construction or reset()
        self.pack_state(mem)
        fn = self.adapter(mode)
        try:
            status = fn(t, q, v, qd, vd, ad, M, N, G, H, c.tau_applied, mem)
        except IndexError as exc:
            raise KernelError(
                f"controller '{self.name}': law '{self.law.__name__}' indexes outside its "
                f"arrays at t={t:.6g} s ({exc})"
            ) from exc
        if status != 0:
            raise ControllerError(
                f"controller '{self.name}': law '{self.law.__name__}' returned status "
                f"{int(status)} at t={t:.6g} s"
            )
        self.check_memory(mem, f" at t={t:.6g} s")
        self.unpack(mem)
        return mem[self.tau.start : self.tau.start + self.tau.size].copy()
