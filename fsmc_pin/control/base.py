"""The common interface of every controller.

A controller is a discrete-time system with named inputs and outputs, in the
spirit of Drake's ``systems/controllers``:

* inputs: time t [s], measured joint coordinates q [rad or m] and velocity
  q' (nv each), and the reference (qd, qd', qd'');
* output: the joint torque tau (nv) [N m or N];
* internal signals (sliding surface s, reaching gain kr, fuzzy output u_f,
  ...), each an nv-vector, exposed after every call in :attr:`signals` for
  logging.

It runs at the fixed sample time ``dt`` given at construction and holds no
hidden global state: :meth:`reset` brings it back to its initial state, and
its state (filter memories, sample counters) is public: named in
:attr:`Controller.state_names`, read with :meth:`get_state`, written with
:meth:`set_state`.

Its law is written once, as a function decorated with
:func:`~fsmc_pin.control.kernel.control_law` and named in the class
(``law = my_law``): the compiled engine runs it inside the compiled closed
loop, the Python engine calls the same law (compiled, bounds-checked) once
per sample, and ``engine="debug"`` runs it as plain Python. A controller
without a law implements :meth:`Controller._compute` in Python instead and
runs in the Python engine.

Model-free controllers receive the robot only to read the joint count and
names; model-based ones (SMC, computed torque, PD + gravity) receive their
own *nominal* :class:`~fsmc_pin.model.robot.Robot`, which is never the plant's
object: model error is the difference between the two.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from ..errors import ControllerError, GainError, InputError
from .kernel import controller_name

__all__ = ["Controller", "as_gain", "state_vector", "controller_name"]


def as_gain(value, n: int, name: str, *, allow_zero: bool = False) -> np.ndarray:
    """Broadcast a scalar or vector gain to shape (n,) and validate it.

    Raises
    ------
    GainError
        Naming the gain, if it has the wrong length, is not finite, or is
        not positive (non-negative with ``allow_zero``).
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GainError(f"gain '{name}': {value!r} is not a number or a vector") from None
    if arr.ndim == 2 and arr.shape == (n, n) and np.allclose(arr, np.diag(np.diag(arr))):
        arr = np.diag(arr).copy()  # a diagonal matrix, as the paper writes gains
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise GainError(f"gain '{name}': expected 1 or {n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GainError(f"gain '{name}': {arr.tolist()} is not finite")
    if np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise GainError(f"gain '{name}': {arr.tolist()} must be {bound}")
    return arr.copy()


def state_vector(x, n: int, what: str) -> np.ndarray:
    """``x`` as an (n,) float64 array; raises InputError naming ``what`` otherwise."""
    # Fast path for what the simulator passes; anything else is checked.
    if type(x) is np.ndarray and x.shape == (n,) and x.dtype == np.float64:
        return x
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what}: not a numeric vector") from None
    if arr.shape != (n,):
        raise InputError(f"{what}: expected {n} values, got shape {arr.shape}")
    return arr


class Controller:
    """Base class: ``tau = controller(t, q, v, qd, vd, ad)``.

    Subclasses set :attr:`signal_names` (and :attr:`state_names`), store their
    constructor's arguments as attributes of the same names, and give their
    law: ``law = <a @control_law function>`` (compiled, both engines) or an
    override of :meth:`_compute` (Python only). :meth:`params` is derived from
    the constructor. :meth:`reset` here clears the signals and
    :attr:`tau_applied`; a subclass with state overrides it, calls
    ``super().reset()`` and sets its own state back (``__init__`` usually ends
    with ``self.reset()``). A model-based subclass keeps the robot it is given
    as ``self.robot``: its nominal model, where the engines compute the law's
    M, N, G and H. ``fsmc_pin.testing.check_controller`` checks all of this.

    Parameters
    ----------
    robot : Robot
        Read for ``nv`` and the joint names only (model-free), or kept as the
        controller's nominal model (model-based subclasses).
    dt : float
        Sample time [s] at which the controller is called.
    """

    #: Short registry name, e.g. ``"fsmc"``.
    name: str = "controller"
    #: Names of the internal signals written to :attr:`signals` on each call (nv values each).
    signal_names: tuple[str, ...] = ()
    #: Unit of each signal, e.g. ``{"s": "rad/s"}``: axis labels of ``plot``, results, docs.
    signal_units: dict[str, str] = {}
    #: True if the controller uses a dynamic model (its own nominal Robot, ``self.robot``):
    #: for listings, and the check that ``self.robot`` is kept. The engines compute M, N,
    #: G, H for any law that names them, whatever this flag says.
    model_based: bool = False
    #: Names of the public state attributes (arrays or numbers): the subclass's
    #: :meth:`reset` sets them back; :meth:`get_state` / :meth:`set_state` read and write them.
    state_names: tuple[str, ...] = ()
    #: Units of the constructor's parameters, for listings (``fsmc-pin controllers``);
    #: parameters missing here take the bracketed unit of their numpydoc entry.
    parameter_units: dict[str, str] = {}
    #: The control law (:func:`~fsmc_pin.control.kernel.control_law`), or None (``_compute``).
    law = None
    # How the Python engine runs the law: "checked" (compiled, bounds-checked) or "python".
    _law_mode = "checked"

    def __init__(self, robot, dt: float = 1e-3):
        dt = float(dt)
        if not math.isfinite(dt) or dt <= 0:
            raise GainError(f"parameter 'dt': {dt} must be a positive sample time [s]")
        self.n = int(robot.nv)
        self.joint_names = list(robot.joint_names)
        self.dt = dt
        self.signals: dict[str, np.ndarray] = {k: np.zeros(self.n) for k in self.signal_names}
        #: The torque last applied to the plant [N m or N] (after saturation): written by
        #: the simulator after every sample, zero after :meth:`reset`; the law's ``tau_prev``.
        self.tau_applied = np.zeros(self.n)
        self._binding = None

    def reset(self) -> None:
        """Zero the signals and ``tau_applied``; a subclass's override also resets its state."""
        for v in self.signals.values():
            v[:] = 0.0
        self.tau_applied[:] = 0.0
        self._binding = None  # the law's constants are read again at the next call

    def get_state(self) -> dict:
        """A copy of the state: ``{name: value}`` for every name in :attr:`state_names`.

        Arrays come back as float arrays, Python numbers (a sample counter) as
        numbers of their own type.
        """
        out = {}
        for n in self.state_names:
            value = getattr(self, n)
            if isinstance(value, (bool, int, float)) and not isinstance(value, np.ndarray):
                out[n] = value
            else:
                out[n] = np.array(value, dtype=float)
        return out

    def set_state(self, state) -> None:
        """Set the state from ``{name: value}`` (names of :attr:`state_names`, same shapes).

        Raises
        ------
        GainError
            For an unknown name or a value of the wrong shape.
        """
        for name, value in state.items():
            if name not in self.state_names:
                raise GainError(
                    f"state '{name}': {type(self).__name__} has state "
                    + (", ".join(self.state_names) or "none")
                )
            current = getattr(self, name)
            arr = np.asarray(value, dtype=float)
            if arr.shape != np.shape(current):
                raise GainError(
                    f"state '{name}': expected shape {np.shape(current)}, got {arr.shape}"
                )
            if isinstance(current, np.ndarray):
                current[...] = arr
            else:  # a Python number (a counter): keep its type
                setattr(self, name, type(current)(arr))

    def scratch_shape(self) -> tuple[int, ...]:
        """Shape of the law's ``scratch`` work array (default: none); override to ask for one."""
        return (0,)

    def law_binding(self):
        """The law bound to this controller's data (:class:`~fsmc_pin.control.binding.LawBinding`).

        Made at the first call after construction or :meth:`reset`, when the
        law's constants are read from the attributes.
        """
        if self._binding is None:
            from .binding import LawBinding

            self._binding = LawBinding(self)
        return self._binding

    def __call__(self, t, q, v, qd, vd, ad) -> np.ndarray:
        """Torque [N m or N] for the measured state and the reference at time t [s].

        Raises
        ------
        ControllerError
            If the torque is not one number per joint.
        """
        tau = self._compute(float(t), q, v, qd, vd, ad)
        if type(tau) is not np.ndarray or tau.shape != (self.n,) or tau.dtype != np.float64:
            tau = self._checked_torque(tau)
        return tau

    def _checked_torque(self, tau) -> np.ndarray:
        name = controller_name(self)
        try:
            arr = np.asarray(tau, dtype=float)
        except (TypeError, ValueError):
            raise ControllerError(
                f"controller '{name}' returned a {type(tau).__name__} as its torque, "
                f"not {self.n} numbers"
            ) from None
        if arr.shape != (self.n,):
            raise ControllerError(
                f"controller '{name}' returned a torque of shape {arr.shape}; expected "
                f"({self.n},), one value per joint"
            )
        return arr

    def _compute(self, t, q, v, qd, vd, ad) -> np.ndarray:
        """The law, run by the Python engine (a controller without a law overrides this)."""
        if type(self).law is None:
            raise NotImplementedError(
                f"{type(self).__name__} has neither a law nor a _compute method"
            )
        n = self.n
        return self.law_binding().call(
            t,
            state_vector(q, n, "q"),
            state_vector(v, n, "q'"),
            state_vector(qd, n, "qd"),
            state_vector(vd, n, "qd'"),
            state_vector(ad, n, "qd''"),
            self._law_mode,
        )

    def params(self) -> dict:
        """JSON-ready parameters that rebuild this controller (with its robot).

        Derived from the constructor: every argument after ``robot`` is read
        from the attribute of the same name (arrays as lists). Override it
        when an argument is not stored under its own name.

        Raises
        ------
        ControllerError
            If a constructor argument has no attribute of its name.
        """
        name = controller_name(self)
        out = {}
        sig = inspect.signature(type(self).__init__)
        for arg, p in list(sig.parameters.items())[2:]:
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            if not hasattr(self, arg):
                raise ControllerError(
                    f"controller '{name}': params() cannot be derived: the constructor's "
                    f"argument '{arg}' is not kept as self.{arg} (keep it, or override params())"
                )
            out[arg] = _jsonable(getattr(self, arg))
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.n}, dt={self.dt})"


def _jsonable(value):
    """``value`` as JSON-ready data: arrays and numpy numbers become lists and numbers."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    return value
