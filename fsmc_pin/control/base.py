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

A controller may also offer a compiled *kernel* (:meth:`Controller.kernel`,
the protocol of :mod:`fsmc_pin.control.kernel`): then the compiled engine
runs the whole closed loop without calling Python per sample. Without one
it runs in the Python engine, unchanged.

Model-free controllers receive the robot only to read the joint count and
names; model-based ones (SMC, computed torque, PD + gravity) receive their
own *nominal* :class:`~fsmc_pin.model.robot.Robot`, which is never the plant's
object: model error is the difference between the two.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GainError, InputError

__all__ = ["Controller", "as_gain", "state_vector"]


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

    Subclasses set :attr:`signal_names`, implement :meth:`_compute` and
    :meth:`params`, and may override :meth:`reset`.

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
    #: Names of the internal signals written to :attr:`signals` on each call.
    signal_names: tuple[str, ...] = ()
    #: True if the controller uses a dynamic model (its own nominal Robot).
    model_based: bool = False
    #: Names of the public state attributes (arrays or numbers) that :meth:`reset` clears.
    state_names: tuple[str, ...] = ()
    #: Units of the constructor's parameters, for listings (``fsmc-pin controllers``);
    #: parameters missing here take the bracketed unit of their numpydoc entry.
    parameter_units: dict[str, str] = {}

    def __init__(self, robot, dt: float = 1e-3):
        dt = float(dt)
        if not math.isfinite(dt) or dt <= 0:
            raise GainError(f"parameter 'dt': {dt} must be a positive sample time [s]")
        self.n = int(robot.nv)
        self.joint_names = list(robot.joint_names)
        self.dt = dt
        self.signals: dict[str, np.ndarray] = {k: np.zeros(self.n) for k in self.signal_names}

    def reset(self) -> None:
        """Clear the internal state (filters, memories) and the signals."""
        for v in self.signals.values():
            v[:] = 0.0

    def get_state(self) -> dict[str, np.ndarray]:
        """A copy of the state: ``{name: array}`` for every name in :attr:`state_names`."""
        return {n: np.array(getattr(self, n), dtype=float) for n in self.state_names}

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

    def kernel(self):
        """The compiled kernel (:class:`~fsmc_pin.control.kernel.Kernel`), or None.

        None (the default) runs the controller in the Python engine.
        """
        return None

    def __call__(self, t, q, v, qd, vd, ad) -> np.ndarray:
        """Torque [N m or N] for the measured state and the reference at time t [s]."""
        return self._compute(float(t), q, v, qd, vd, ad)

    def _compute(self, t, q, v, qd, vd, ad) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def params(self) -> dict:
        """JSON-ready parameters that rebuild this controller (with its robot)."""
        return {"dt": self.dt}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.n}, dt={self.dt})"
