"""The scenario schema: every key of a scenario file, its type, rule and upper bound.

Read by :mod:`fsmc_pin.studies.scenarios` (the checks) and by
``docs/make_reference.py`` (docs/scenarios.md).
"""

from __future__ import annotations

__all__ = ["BOUNDS", "DISTURBANCE", "REFERENCE", "TABLES", "TOP"]

# -- the schema -------------------------------------------------------------
# Each entry: key -> (type, required[, rule]). Types: "float" (int accepted,
# finite, never a boolean), "int", "bool", "str", "floats" (a finite number or
# a non-empty list of them), "seed" ("none" or an int from 0 to
# limits.MAX_SEED), "joints" ("all" or a list of joint indices >= 0), "terms"
# (list of [joint, amplitude, omega, phase] lists). Rules: ">0", ">=0", ">=1"
# (for every number of the value). Upper bounds: BOUNDS.

TOP = {
    "name": ("str", True),
    "description": ("str", True),
    "duration": ("float", True, ">0"),
}
TABLES = {
    "robot": {
        "spec": ("str", True),
        "locked_joints": ("locks", True),
        "coulomb_velocity_scale": ("float", True, ">=0"),
        "viscous": ("floats", False, ">=0"),
        "coulomb": ("floats", False, ">=0"),
        "package_dirs": ("strs", False),
        "repair": ("strs", False),
    },
    "perturbation": {
        "mass": ("floats", True),
        "inertia": ("floats", True),
        "friction": ("floats", True),
        "seed": ("seed", True),
    },
    "initial": {"q0": ("floats", True), "v0": ("floats", True)},
    "simulation": {
        "dt": ("float", True, ">0"),
        "substeps": ("int", True, ">=1"),
        "saturate": ("bool", True),
        "noise_q": ("floats", True, ">=0"),
        "noise_v": ("floats", True, ">=0"),
        "noise_seed": ("seed", True),
        # keep every N-th sample (the metrics use all)
        "record_every": ("int", False, ">=1"),
    },
}
# Full key -> (name of an upper bound of fsmc_pin.limits, "magnitude" to bound
# |x| or "" for x, unit): an absurd number is refused at loading with the key
# and the bound, never deep in a run as a MemoryError or an overflow. Every
# number of a [controllers.<label>] table is bounded by MAX_CONTROLLER_PARAMETER.
BOUNDS = {
    "duration": ("MAX_DURATION_S", "", "s"),
    "robot.viscous": ("MAX_FRICTION", "", "N m s/rad"),
    "robot.coulomb": ("MAX_FRICTION", "", "N m"),
    "perturbation.mass": ("MAX_PERTURBATION", "magnitude", "fraction"),
    "perturbation.inertia": ("MAX_PERTURBATION", "magnitude", "fraction"),
    "perturbation.friction": ("MAX_PERTURBATION", "magnitude", "fraction"),
    "simulation.dt": ("MAX_DT_S", "", "s"),
    "simulation.substeps": ("MAX_SUBSTEPS", "", ""),
    "simulation.noise_q": ("MAX_NOISE", "", "rad or m"),
    "simulation.noise_v": ("MAX_NOISE", "", "rad/s or m/s"),
    "simulation.record_every": ("MAX_SAMPLES", "", ""),
}
DISTURBANCE = {
    "none": {},
    "sine": {
        "amplitude": ("floats", True),
        "omega": ("float", True),
        "phase": ("float", True),
        "joints": ("joints", True),
    },
}
REFERENCE = {
    "paper_two_link": {},
    "paper_scara": {},
    "multisine": {"offset": ("floats", True), "terms": ("terms", True)},
    "quintic": {
        "q_start": ("floats", True),
        "q_end": ("floats", True),
        "move_time": ("float", True, ">0"),
        "t_start": ("float", True, ">=0"),
    },
}
