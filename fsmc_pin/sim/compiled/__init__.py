"""The compiled engine of :func:`fsmc_pin.sim.simulate.simulate` (numba, whole closed loop).

The Python loop of :mod:`fsmc_pin.sim.simulate` is the reference; this
package runs the same loop as one numba function, so that nothing but
arithmetic remains per sample:

* the plant's forward dynamics by a compiled articulated-body algorithm
  (:mod:`.aba`) for chains and trees of one-DoF joints: revolute about any
  unit axis, continuous (the loop carries the unwrapped angle) and prismatic;
  parameters read from the ``pin.Model`` (:mod:`.model_arrays`);
* the controller through the kernel protocol (:mod:`fsmc_pin.control.kernel`):
  any controller whose ``kernel()`` returns a kernel, the built-ins and a
  user's alike; model-based kernels get their nominal model's M, N, G and
  friction from :mod:`.terms`;
* friction, the disturbance at the RK4 stage times, the zero-order hold,
  saturation, RK4 substeps, divergence, noise and logging (:mod:`.loop`).

Anything else (a controller without a kernel, a nominal model that is not a
plain Robot, joints of other types) is reported by :func:`plan` as
unsupported and runs in Python. Verification (tests/sim/test_compiled.py):
:func:`aba` equals ``pin.aba`` to 1e-12, :func:`dynamics_terms` equals
Pinocchio's CRBA, Coriolis matrix, gravity and RNEA, and whole runs
reproduce the Python engine's Result.

Importing this package imports numba.
"""

from .aba import aba
from .engine import Plan, compile_seconds, plan, warm_up
from .model_arrays import ModelArrays, Unsupported, model_arrays
from .terms import dynamics_terms

__all__ = [
    "Unsupported",
    "ModelArrays",
    "model_arrays",
    "aba",
    "dynamics_terms",
    "plan",
    "Plan",
    "warm_up",
    "compile_seconds",
]
