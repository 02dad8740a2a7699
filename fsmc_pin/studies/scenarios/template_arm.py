"""The arm-dependent choices of :mod:`fsmc_pin.studies.scenarios.template`.

Locks for ``<mimic>`` joints, the working pose, the reference, the
disturbance and the integration substeps; the rules are stated in
:mod:`~fsmc_pin.studies.scenarios.template` and docs/arms.md.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ... import limits
from ...errors import InputError, RobotModelError
from ...model.sources import resolve_spec
from ...model.urdf_checks import read_urdf
from ...sim.simulate import RK4_REAL_LIMIT
from ...sim.trajectories import MultiSine

__all__ = [
    "CANDIDATE_POSES",
    "DISTURBANCE_ERROR_SHARE",
    "DISTURBANCE_GRAVITY_SHARE",
    "DISTURBANCE_OMEGA",
    "DISTURBANCE_SHARE",
    "GRAVITY_SHARE",
    "MAX_AMPLITUDE",
    "MODEL_ERROR",
    "RANGE_SHARE",
    "REFERENCE_TERMS",
    "SPEED_FACTOR",
    "VELOCITY_SHARE",
    "check_effort",
    "disturbance_amplitudes",
    "joint_ranges",
    "mimic_leader_locks",
    "reference_terms",
    "speed_box",
    "stable_substeps",
    "tool_frame",
    "working_pose",
]

#: Seeded candidate poses searched for the working pose (the first: the middle of the ranges).
CANDIDATE_POSES = 256
#: Poses whose gravity torque takes more than this share of an effort limit are skipped.
GRAVITY_SHARE = 0.5
#: Largest reference amplitude ``A_i`` of a joint [rad or m] (the bundled arms' 0.1 rad).
MAX_AMPLITUDE = 0.1
#: ``A_i`` at most this share of the joint's range (upper - lower limit).
RANGE_SHARE = 0.1
#: The reference's sinusoids: (share of ``A_i``, omega [rad/s]); the shares sum to 1.
REFERENCE_TERMS = ((0.6, 1.0), (0.4, 2.3))
#: The reference's peak speed stays under this share of each velocity limit.
VELOCITY_SHARE = 0.5
#: The gain rule's velocity box: this factor times the reference's peak speed
#: (benchmarks/init_speed_study.py: the smallest factor of its grid 2, 4, 8, 16 whose box
#: held the closed-loop peak speed on at least 90 % of the joints of its runs).
SPEED_FACTOR = 4.0
#: Disturbance amplitude: this share of each joint's effort limit (z1.toml's 3 %).
DISTURBANCE_SHARE = 0.03
#: ... or, for a joint with no effort limit, this share of its largest gravity torque.
DISTURBANCE_GRAVITY_SHARE = 0.1
#: ... and at most the torque of a stiffness I_min omega^2 at this share of ``A_i``.
DISTURBANCE_ERROR_SHARE = 0.5
#: The disturbance's angular frequency [rad/s] (the paper's d = 5 sin 3t).
DISTURBANCE_OMEGA = 3.0
#: The plant's model error: masses, inertias and friction +15 % (the paper's).
MODEL_ERROR = 0.15


# -- locks ----------------------------------------------------------------------


def _nearest_zero(limit) -> float:
    lower, upper = (None, None) if limit is None else limit
    if lower is None or upper is None or lower <= 0.0 <= upper:
        return 0.0
    return lower if lower > 0 else upper


def _urdf_joints(spec) -> dict:
    """``{name: (mimic leader or None, multiplier, offset, (lower, upper) or None)}``."""
    _, path, _ = resolve_spec(spec)
    root, _ = read_urdf(path)
    out = {}
    for joint in root.findall("joint"):
        mimic, lim = joint.find("mimic"), joint.find("limit")
        bounds = None
        if lim is not None and joint.get("type") in ("revolute", "prismatic"):
            try:
                bounds = (float(lim.get("lower", 0)), float(lim.get("upper", 0)))
            except ValueError:
                bounds = None  # load_robot names the fault
        if joint.get("type") == "fixed":
            mimic = None
        lead = None if mimic is None else mimic.get("joint")
        try:
            mult = float(mimic.get("multiplier", 1)) if mimic is not None else 1.0
            off = float(mimic.get("offset", 0)) if mimic is not None else 0.0
        except ValueError:  # load_robot names the fault
            mult, off = 1.0, 0.0
        out[joint.get("name")] = (lead, mult, off, bounds)
    return out


def mimic_leader_locks(spec, locked_joints=()) -> list[str]:
    """The locks to add so that no ``<mimic>`` joint of ``spec`` is left free.

    fsmc_pin cannot simulate a ``<mimic>`` coupling: the joint a mimic
    joint follows must be locked (:func:`~fsmc_pin.model.robot.load_robot`
    then holds the follower at ``multiplier x leader + offset``). For each
    follower whose leader is not locked, the leader is locked: where a
    locked follower puts it, else at the point of its range nearest 0.

    Parameters
    ----------
    spec : str or path
        The robot (bundled name, example-robot-data name or URDF path).
    locked_joints : sequence of str
        The locks already asked for, ``"name"`` or ``"name=value"`` [rad or m].

    Returns
    -------
    list of str
        ``"leader"`` (at 0) or ``"leader=value"`` items, in file order.
    """
    joints = _urdf_joints(spec)
    given = {}
    for item in locked_joints:
        name, sep, value = str(item).partition("=")
        try:
            given[name.strip()] = float(value) if sep else None
        except ValueError:
            given[name.strip()] = None  # load_robot refuses the item itself
    added, changed = [], True
    while changed:  # a leader may itself follow another joint
        changed = False
        for name, (lead, mult, off, _) in joints.items():
            if lead is None or lead in given or lead not in joints:
                continue
            follower = given.get(name)
            if follower is not None and mult != 0:
                value = (follower - off) / mult
            else:
                value = _nearest_zero(joints[lead][3])
            given[lead] = value
            added.append(lead if value == 0 else f"{lead}={value!r}")
            changed = True
    return added


# -- the pose ---------------------------------------------------------------------


def tool_frame(robot) -> int:
    """Index of the tool frame: the last frame attached to the deepest joint.

    The deepest joint is the one with the most joints between it and the
    base (the end of the longest chain); its last frame is the most distal
    link fixed to it (a flange, a hand, a locked gripper).
    """
    model = robot.model
    depth = [len(model.supports[j]) for j in range(model.njoints)]
    deepest = int(np.argmax(depth))
    frames = [i for i, f in enumerate(model.frames) if f.parentJoint == deepest]
    return frames[-1] if frames else model.nframes - 1


def singular_values(robot, frame: int, theta) -> np.ndarray:
    model, data = robot.model, robot.data
    J = pin.computeFrameJacobian(
        model, data, robot.configuration(theta), frame, pin.LOCAL_WORLD_ALIGNED
    )
    return np.linalg.svd(J, compute_uv=False)


def joint_ranges(robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, bounded) per joint [rad or m], as ``fsmc-pin check`` samples them.

    A joint without usable limits (continuous, or a URDF that gives lower =
    upper) has ``bounded`` False and the range +-pi rad (revolute) or +-1 m
    (prismatic).
    """
    lo, hi = robot.position_limits
    bounded = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    half = np.where([t == "prismatic" for t in robot.joint_types], 1.0, math.pi)
    return np.where(bounded, lo, -half), np.where(bounded, hi, half), bounded


def _pose_box(robot) -> tuple[np.ndarray, np.ndarray]:
    """The middle half of each joint's range (:func:`joint_ranges`)."""
    lo, hi, _ = joint_ranges(robot)
    mid, half = (lo + hi) / 2, (hi - lo) / 4
    return mid - half, mid + half


def working_pose(robot, *, candidates: int = CANDIDATE_POSES, seed: int = 0):
    """The working pose q*: far from singularities, a quarter range from the limits.

    Parameters
    ----------
    robot : Robot
        The arm (its nominal model).
    candidates : int
        Poses scored: the middle of the joint ranges, then seeded draws,
        uniform in the middle half of each range (:func:`joint_ranges`).
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    pose : ndarray, shape (nv,)
        The candidate with the largest smallest singular value of the tool
        frame's Jacobian (:func:`tool_frame`) [rad or m], among those whose
        gravity torque stays within :data:`GRAVITY_SHARE` of every effort
        limit (all of them if none does); the first such on a tie.
    frame : int
        The tool frame's index.
    singular_values : ndarray
        The Jacobian's singular values at ``pose``, largest first.
    """
    frame = tool_frame(robot)
    lo, hi = _pose_box(robot)
    rng = np.random.default_rng(seed)
    poses = np.vstack([(lo + hi) / 2, rng.uniform(lo, hi, (max(0, candidates - 1), robot.nv))])
    eff = robot.effort_limits
    has_eff = np.isfinite(eff) & (eff > 0)
    scores, light = [], []
    for q in poses:
        scores.append(singular_values(robot, frame, q)[-1])
        g = np.abs(robot.gravity(q))
        light.append(bool(np.all(g[has_eff] <= GRAVITY_SHARE * eff[has_eff])))
    scores = np.where(light, scores, -1.0) if any(light) else np.asarray(scores)
    best = poses[int(np.argmax(scores))]
    return best, frame, singular_values(robot, frame, best)


# -- reference, disturbance, substeps -----------------------------------------------


def _sig(x: float, digits: int = 4) -> float:
    """``x`` rounded to ``digits`` significant figures."""
    return float(f"{x:.{digits}g}")


def _velocity_limits(robot) -> np.ndarray:
    """Each joint's velocity limit [rad/s or m/s]; inf where the URDF gives none (or 0)."""
    vlim = np.asarray(robot.velocity_limits, dtype=float)
    return np.where(np.isfinite(vlim) & (vlim > 0), vlim, np.inf)


def _one_period(ref: MultiSine, duration: float, samples: int) -> np.ndarray:
    """``samples`` times over the reference's slowest period, at most ``duration`` [s]."""
    slowest = min(w for _, _, w, _ in ref.terms) if ref.terms else 1.0
    return np.linspace(0.0, min(duration, 2 * math.pi / slowest), samples)


def reference_terms(robot, time_scale: float = 1.0) -> list:
    """The reference's sinusoids ``[joint, amplitude, omega, phase]`` (the module's rule).

    Per joint, :data:`REFERENCE_TERMS` shares of the amplitude ``A_i``, the
    smallest of :data:`MAX_AMPLITUDE`, :data:`RANGE_SHARE` of the range
    (:func:`joint_ranges`) and the amplitude whose peak speed is
    :data:`VELOCITY_SHARE` of the velocity limit [rad or m, rad/s]; every
    omega of :data:`REFERENCE_TERMS` times ``time_scale`` (at most 1: a
    slower loop gets a slower reference).
    """
    lo, hi, _ = joint_ranges(robot)
    vlim = _velocity_limits(robot)
    terms = [(share, _sig(w * time_scale)) for share, w in REFERENCE_TERMS]
    peak = sum(share * w for share, w in terms)  # peak speed per unit amplitude
    amp = np.minimum(
        np.minimum(MAX_AMPLITUDE, RANGE_SHARE * (hi - lo)), VELOCITY_SHARE * vlim / peak
    )
    return [[j, _sig(share * float(amp[j])), w, 0.0] for j in range(robot.nv) for share, w in terms]


def speed_box(robot, terms) -> np.ndarray:
    """The velocity box of init's gain rule [rad/s or m/s]: how fast the run will move.

    Per joint, :data:`SPEED_FACTOR` times the largest peak speed of the
    reference ``terms`` (:func:`reference_terms` at ``time_scale`` 1, the
    fastest reference init writes) among the joints of its kind (revolute
    or prismatic: a joint is moved by its neighbours' motion too), and at
    most the joint's velocity limit. benchmarks/init_speed_study.py
    measured the closed-loop speeds against the reference's.
    """
    peak = np.zeros(robot.nv)
    for j, a, w, _ in terms:
        peak[int(j)] += abs(a) * abs(w)
    kinds = np.asarray(robot.joint_types)
    top = np.array([peak[kinds == k].max() for k in kinds])
    vlim = _velocity_limits(robot)
    return np.array([_sig(x) for x in np.minimum(SPEED_FACTOR * top, vlim)])


def check_reference(robot, ref: MultiSine, duration: float) -> None:
    """Refuse a reference that leaves the position or velocity limits (never expected)."""
    t = np.linspace(0.0, duration, max(2, min(20001, int(duration * 100) + 1)))
    qd, vd, _ = ref.sample(t)
    lo, hi, bounded = joint_ranges(robot)
    vlim = _velocity_limits(robot)
    inside = np.all(((qd > lo) & (qd < hi)) | ~bounded) and np.all(np.abs(vd) <= vlim)
    if not inside:  # pragma: no cover - the rule keeps it inside; a guard, not a branch
        raise InputError(f"robot '{robot.name}': no reference inside the joint limits was found")


def check_effort(robot, ref: MultiSine, disturbance, duration: float) -> None:
    """Refuse a task the effort limits cannot do: the reference's own torque beyond them.

    Along the reference (one slowest period, at most ``duration``, 400
    samples) the nominal inverse dynamics ``M qd'' + N qd' + G + H(qd')``
    plus the disturbance amplitude must stay within each effort limit;
    else no controller can follow it, and the refusal names the joint, the
    time and a ``bound_effort=N`` repair: ``N`` twice the largest such
    torque, rounded up to 2 significant digits (for a file whose limits are
    the motors' before the gearbox).
    """
    eff = np.asarray(robot.effort_limits, dtype=float)
    has = np.isfinite(eff) & (eff > 0)
    if not np.any(has):
        return
    t = _one_period(ref, duration, 400)
    qd, vd, ad = ref.sample(t)
    tau = np.array([np.abs(robot.inverse_dynamics(q, v, a)) for q, v, a in zip(qd, vd, ad)])
    tau += np.abs(np.asarray(disturbance, dtype=float))
    over = np.where(has, tau / np.where(has, eff, 1.0), 0.0)
    if over.max() <= 1.0:
        return
    k, j = np.unravel_index(int(np.argmax(over)), over.shape)
    need = 2.0 * float(tau[:, has].max())
    step = 10.0 ** (math.floor(math.log10(need)) - 1)
    n = math.ceil(need / step) * step  # 2 significant digits, rounded up
    raise RobotModelError(
        f"robot '{robot.name}': its effort limits cannot do the task: joint "
        f"'{robot.joint_names[j]}' needs {tau[k, j]:.3g} N m or N at t = {t[k]:.3g} s of the "
        f"reference (gravity, inertia, friction and the disturbance) against its effort "
        f"limit {eff[j]:.3g}; if the file's limits are the motors' before the gearbox, "
        f"repair bound_effort={n:g} gives every joint at least {n:g} N m or N"
    )


def disturbance_amplitudes(robot, scales, amplitude) -> tuple[np.ndarray, list]:
    """Disturbance amplitude per joint [N m or N], and what set it (the module's rule).

    Parameters
    ----------
    robot : Robot
        The nominal model.
    scales : GainScales
        The gain rule's scales (largest gravity torque and inertia, omega).
    amplitude : array_like, shape (nv,)
        The reference's amplitude ``A_i`` per joint [rad or m].

    Returns
    -------
    amplitudes : ndarray, shape (nv,)
    sources : list of str
        Per joint ``"effort"`` (:data:`DISTURBANCE_SHARE` of the effort
        limit), ``"gravity"`` (no effort limit: :data:`DISTURBANCE_GRAVITY_SHARE`
        of the largest gravity torque) or ``"loop"``: capped at
        :data:`DISTURBANCE_ERROR_SHARE` ``A_i I_min,i omega^2``, the torque
        of a stiffness ``I_min omega^2`` (a computed-torque loop's ``M(q)
        omega^2`` where the joint is lightest) at that share of the
        reference's amplitude (a light wrist with a strong motor).
    """
    eff = np.asarray(robot.effort_limits, dtype=float)
    has = np.isfinite(eff) & (eff > 0)
    w = float(scales.bandwidth_rad_s)
    # I_min, not I_max: a computed-torque loop's stiffness is M(q) omega^2, so the
    # error it leaves is d / (M_ii omega^2), largest where the joint is lightest
    # (benchmarks/init_speed_study.py: with I_max, 0.69 rad on a 0.1 rad reference).
    cap = DISTURBANCE_ERROR_SHARE * np.asarray(amplitude) * np.asarray(scales.inertia_min) * w * w
    gravity = DISTURBANCE_GRAVITY_SHARE * np.asarray(scales.gravity_max, dtype=float)
    base = np.where(has, DISTURBANCE_SHARE * np.where(has, eff, 0.0), gravity)
    base = np.where(base > 0, base, cap)
    source = np.where(base > cap, "loop", np.where(has, "effort", "gravity"))
    d = np.minimum(base, cap)
    return np.array([_sig(x, 3) for x in d]), [str(x) for x in source]


def stable_substeps(robot, reference, dt: float, duration: float, *, model_error=MODEL_ERROR):
    """RK4 steps per sample that keep the plant's viscous friction stable, with a margin.

    The test of :func:`~fsmc_pin.sim.simulate.simulate` (``h lambda <
    RK4_REAL_LIMIT``, ``h = dt / substeps``, ``lambda`` the largest
    eigenvalue of ``M(q)^-1 diag(F_v)``), taken at the largest ``lambda``
    along the reference (one slowest period, at most ``duration``) and with
    ``lambda`` times ``(1 + model_error) / (1 - model_error)``: a plant with
    friction raised and masses lowered by the model error passes too.

    Parameters
    ----------
    robot : Robot
        The nominal model.
    reference : MultiSine
        The reference (its positions are sampled).
    dt : float
        Controller sample time [s].
    duration : float
        Simulated time [s].
    model_error : float
        Relative model error of masses and friction [1], below 1.

    Returns
    -------
    substeps : int
        At least 1.
    stiffness : float
        The ``lambda`` used [1/s] (0 without viscous friction).

    Raises
    ------
    InputError
        If more than :data:`fsmc_pin.limits.MAX_SUBSTEPS` would be needed.
    """
    fv = np.asarray(robot.viscous, dtype=float)
    if not np.any(fv > 0):
        return 1, 0.0
    t = _one_period(reference, duration, 64)
    lam = 0.0
    for q in reference.sample(t)[0]:
        ratio = np.linalg.solve(robot.mass_matrix(q), np.diag(fv))
        lam = max(lam, float(np.max(np.linalg.eigvals(ratio).real)))
    lam *= (1 + model_error) / (1 - model_error)
    need = max(1, math.ceil(dt * lam / RK4_REAL_LIMIT))
    if need > limits.MAX_SUBSTEPS:
        raise InputError(
            f"robot '{robot.name}': its viscous friction is too stiff for dt = {dt:g} s "
            f"(time constant {1 / lam:.3g} s): RK4 would need {need} substeps, more than "
            f"{limits.MAX_SUBSTEPS} (limits.MAX_SUBSTEPS); give a smaller --dt"
        )
    return need, lam
