"""Scale the controllers' gains to an arm, and write a scenario TOML for it.

The rule (docs/arms.md explains it):

* a working pose ``q*`` well inside the joint limits and away from
  singularities (the smallest singular value of the tool Jacobian is
  printed); the reference is ``qd_i = q*_i + a sin(omega t)``;
* ``m_i = M_ii(q*)``, the diagonal of the nominal inertia matrix at the
  pose; ``kp_i = m_i wn^2``, ``kd_i = 2 zeta m_i wn``, so that each joint,
  taken alone, is a critically damped second-order loop of natural
  frequency ``wn``; ``C = kp / kd = wn / (2 zeta)`` is the same on every
  joint, and ``kd_i dt / m_i = 2 zeta wn dt`` stays far below the
  discrete-time limit 2;
* ``k_i`` covers, with a margin, what the model-free FSMC must push through
  its robust term: the largest gravity torque over the reference's box,
  the reference's inertial torque, the friction and the disturbance:
  ``k_i = margin (max |G_i| + m_i a_max + F_v,i v_max + F_c,i + d_i)``;
* the disturbance is ``d_i = d_frac x effort limit_i`` (the paper's 5 N m
  is 3 % of a 150 N m UR5 shoulder but 40 % of a 12 N m Panda wrist);
* the boundary-layer SMC's width follows the smc_bl study's rule
  (docs/tuning.md): ``phi_i = rho k_i dt / m_min``, ``m_min`` the smallest
  eigenvalue of M over the reference (one period), ``rho = 0.7``.

``fsmc-pin init ROBOT`` is the general route (docs/arms.md, "A scenario for
any arm: fsmc-pin init"): every controller with a gain rule, gains checked at
the sample time. This script keeps the local rule above, the one the bundled
ur5, panda and z1 scenarios were written with, and shares init's pieces: the
working pose when ``--pose`` is not given (the largest smallest singular
value of the tool Jacobian among seeded poses in the middle half of the
ranges), the tool frame and its singular values, and the RK4 substeps the
plant's viscous friction needs (:mod:`fsmc_pin.studies.scenarios.template`).

Usage::

    python arm_gains.py ROBOT [--pose Q1 Q2 ...] [--lock JOINT ...] [--toml OUT.toml]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from fsmc_pin import load_robot
from fsmc_pin.sim.trajectories import MultiSine
from fsmc_pin.studies.scenarios.template_arm import (
    singular_values,
    stable_substeps,
    tool_frame,
    working_pose,
)
from fsmc_pin.studies.tuning import SMC_BL_RHO, phi_rule, smallest_mass_eigenvalue

__all__ = ["suggest_gains", "scenario_toml"]


def suggest_gains(
    robot,
    pose,
    *,
    amplitude: float = 0.1,
    omega: float = 1.0,
    wn: float = 20.0,
    zeta: float = 1.0,
    margin: float = 1.5,
    d_frac: float = 0.03,
    samples: int = 256,
    seed: int = 0,
    dt: float = 1e-3,
) -> dict:
    """Per-joint kp, kd, k (and the numbers they come from) for ``robot`` at ``pose``.

    Parameters
    ----------
    robot : Robot
        The nominal model.
    pose : array_like, shape (nv,)
        Working pose q* [rad or m].
    amplitude, omega : float
        Reference sinusoid per joint [rad], [rad/s].
    wn : float
        Natural frequency of each joint loop [rad/s].
    zeta : float
        Damping ratio.
    margin : float
        Safety factor on the robust gain k.
    d_frac : float
        Disturbance amplitude as a fraction of each joint's effort limit.
    samples : int
        Random configurations of the reference box searched for max |G_i|.
    dt : float
        Controller sample time [s] (the boundary layer's width scales with it).
    """
    q = np.asarray(pose, dtype=float)
    lo, hi = robot.position_limits
    if np.any(q - amplitude <= lo) or np.any(q + amplitude >= hi):
        bad = int(np.flatnonzero((q - amplitude <= lo) | (q + amplitude >= hi))[0])
        raise ValueError(
            f"pose: joint '{robot.joint_names[bad]}' at {q[bad]:.3g} +- {amplitude} "
            f"leaves its limits [{lo[bad]:.3g}, {hi[bad]:.3g}]"
        )
    m = np.diag(robot.mass_matrix(q)).copy()
    rng = np.random.default_rng(seed)
    box = q + rng.uniform(-amplitude, amplitude, (samples, q.size))
    gmax = np.max(np.abs([robot.gravity(x) for x in np.vstack([q, box])]), axis=0)
    gmax[gmax < 1e-9 * max(1.0, gmax.max())] = 0.0  # rounding noise on a vertical axis
    vmax, amax = amplitude * omega, amplitude * omega**2
    eff = robot.effort_limits
    d = d_frac * np.where(np.isfinite(eff) & (eff > 0), eff, 0.0)
    k = margin * (gmax + m * amax + robot.viscous * vmax + robot.coulomb + d)
    # A joint with nothing to hold (no gravity, light) still gets a usable k.
    k = np.maximum(k, 0.1 * np.max(k))
    # Smallest eigenvalue of M along one period of the reference (all joints in phase).
    t = np.linspace(0.0, 2 * np.pi / omega, 201)
    m_min = smallest_mass_eigenvalue(robot, (q + amplitude * np.sin(x) for x in omega * t))
    return {
        "pose": q,
        "m": m,
        "gravity_max": gmax,
        "disturbance": d,
        "kp": m * wn**2,
        "kd": 2 * zeta * m * wn,
        "k": k,
        "m_min": m_min,
        "phi": phi_rule(SMC_BL_RHO, k, dt, m_min),
        "ctc_kp": wn**2,
        "ctc_kd": 2 * zeta * wn,
        "amplitude": amplitude,
        "omega": omega,
        "wn": wn,
        "zeta": zeta,
        "d_frac": d_frac,
    }


def _sig(x, digits=4) -> float:
    """Round to ``digits`` significant figures (gains need no more)."""
    if x == 0 or not math.isfinite(x):
        return float(x)
    return float(f"{x:.{digits}g}")


def _vec(x) -> str:
    return "[" + ", ".join(f"{_sig(v):g}" for v in np.atleast_1d(x)) + "]"


def scenario_toml(
    robot, gains: dict, *, name: str, spec: str, locks=(), duration=10.0, substeps=1
) -> str:
    """A scenario file (the schema of fsmc_pin.studies.scenarios) with these gains."""
    n = robot.nv
    g = gains
    terms = ",\n  ".join(f"[{j}, {g['amplitude']:g}, {g['omega']:g}, 0.0]" for j in range(n))
    lock_list = ", ".join(f'"{j}"' for j in locks)
    kp, kd, k = _vec(g["kp"]), _vec(g["kd"]), _vec(g["k"])
    return f"""# {name}: written by examples/own_urdf/arm_gains.py; docs/arms.md explains the rule.
# Pose q* = {_vec(g["pose"])} rad; M_ii(q*) = {_vec(g["m"])};
# max |G_i| over the reference box = {_vec(g["gravity_max"])} N m.
# kp = M_ii wn^2, kd = 2 zeta M_ii wn (wn = {g["wn"]:g} rad/s, zeta = {g["zeta"]:g});
# k = margin (max|G_i| + M_ii a_max + F_v v_max + F_c + d_i).

name = "{name}"
description = "{robot.name}: small sinusoids around a non-singular pose, gains scaled to the arm"
duration = {duration:g}

[robot]
spec = "{spec}"
locked_joints = [{lock_list}]
coulomb_velocity_scale = 0.0

[perturbation]
mass = 0.15
inertia = 0.15
friction = 0.15
seed = "none"

[disturbance]
kind = "sine"
amplitude = {_vec(g["disturbance"])}   # [N m] {100 * g["d_frac"]:g} % of each effort limit
omega = 3.0
phase = 0.0
joints = "all"

[reference]
kind = "multisine"
offset = {_vec(g["pose"])}
terms = [
  {terms},
]

[initial]
q0 = {_vec(g["pose"])}
v0 = 0.0

[simulation]
dt = 0.001
substeps = {substeps}
saturate = true
noise_q = 0.0
noise_v = 0.0
noise_seed = "none"

[controllers.fsmc]
kp = {kp}
kd = {kd}
k = {k}

[controllers.smc]
kp = {kp}
kd = {kd}
k = {k}

[controllers.smc_bl]
kp = {kp}
kd = {kd}
k = {k}
phi = {_vec(g["phi"])}   # {SMC_BL_RHO:g} k dt / m_min, m_min = {_sig(g["m_min"])} (docs/tuning.md)

[controllers.fuzzy_smc]
kp = {kp}
kd = {kd}
kr = {_vec(np.asarray(g["k"]) / 2)}

[controllers.pd]
kp = {kp}
kd = {kd}

[controllers.pd_gravity]
kp = {kp}
kd = {kd}

[controllers.ctc]
kp = {g["ctc_kp"]:g}
kd = {g["ctc_kd"]:g}
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="scale controller gains to an arm")
    ap.add_argument("robot", help="robot name or .urdf path")
    ap.add_argument(
        "--pose",
        type=float,
        nargs="+",
        default=None,
        metavar="Q",
        help="working pose [rad or m] (default: fsmc-pin init's choice)",
    )
    ap.add_argument("--lock", action="append", default=[], metavar="JOINT")
    ap.add_argument("--name", default=None)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--toml", default=None, metavar="OUT", help="write a scenario file")
    args = ap.parse_args(argv)
    robot = load_robot(args.robot, locked_joints=args.lock)
    if args.pose is None:
        args.pose = np.round(working_pose(robot)[0], 4).tolist()
    if len(args.pose) != robot.nv:
        ap.error(
            f"--pose needs {robot.nv} values for {robot.name} ({', '.join(robot.joint_names)})"
        )
    g = suggest_gains(robot, args.pose)
    frame = tool_frame(robot)
    sv = singular_values(robot, frame, g["pose"])
    print(
        f"{robot.name}: pose {_vec(g['pose'])}; tool frame '{robot.model.frames[frame].name}', "
        f"Jacobian singular values {np.round(sv, 3).tolist()} (smallest {sv[-1]:.3g})"
    )
    for key in ("m", "gravity_max", "disturbance", "kp", "kd", "k"):
        print(f"{key:>12} = {_vec(g[key])}")
    print(f"{'ctc kp, kd':>12} = {g['ctc_kp']:g}, {g['ctc_kd']:g}")
    if args.toml:
        import os

        from fsmc_pin.files import write_atomic

        spec = args.robot
        if os.path.isfile(spec):
            # Relative to the scenario file, which is where the loader resolves it.
            spec = os.path.relpath(
                os.path.abspath(spec), os.path.dirname(os.path.abspath(args.toml))
            )
        terms = [[j, g["amplitude"], g["omega"], 0.0] for j in range(robot.nv)]
        reference = MultiSine(g["pose"], terms)
        substeps, _ = stable_substeps(robot, reference, 1e-3, args.duration)
        text = scenario_toml(
            robot,
            g,
            name=args.name or robot.name,
            spec=spec,
            locks=args.lock,
            duration=args.duration,
            substeps=substeps,
        )
        write_atomic(args.toml, text)
        print(f"wrote {args.toml}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
