"""fsmc_pin in Python, end to end: load an arm, check it, simulate FSMC and SMC, compare.

Run from the repository root (about 10 s the first time, while numba compiles)::

    python examples/quickstart.py

Everything here is also a command: ``fsmc-pin info``, ``fsmc-pin check``,
``fsmc-pin run paper_two_link``.
"""

import numpy as np

import fsmc_pin
from fsmc_pin.analysis.properties import check_properties
from fsmc_pin.control import make_controller
from fsmc_pin.sim import metrics
from fsmc_pin.sim.simulate import SineDisturbance
from fsmc_pin.sim.trajectories import paper_two_link_reference

# The nominal model (what model-based controllers believe) and the plant
# (what is simulated): the paper's +15 % in every mass and friction.
nominal = fsmc_pin.load_robot("two_link_payload")
plant = nominal.perturbed(mass=0.15, friction=0.15)

# Properties 1-6 and the linear parameterization, on this arm.
report = check_properties(nominal, samples=200, seed=0)
print(report)

reference = paper_two_link_reference()  # eq. (39)-(40)
disturbance = SineDisturbance(amplitude=5.0, omega=3.0)  # d = 5 sin 3t on every joint
gains = dict(kp=55.0, kd=22.0, k=50.0)  # Sec. 5.1

for name in ("fsmc", "smc"):
    # Each controller gets its own nominal Robot; the model-free FSMC reads only nv from it.
    controller = make_controller(name, fsmc_pin.load_robot("two_link_payload"), **gains)
    result = fsmc_pin.simulate(plant, controller, reference, 20.0, disturbance=disturbance)
    e = result.qd - result.q
    iae = metrics.iae(result.t, e)
    chat = metrics.chattering_index(result.t, result.tau)
    print(f"{name:5s} IAE [rad s] {np.round(iae, 3)}  chattering index [N m/s] {np.round(chat, 1)}")
