"""A complete, commented scenario for any arm (``fsmc-pin init ROBOT``).

:func:`scenario_plan` chooses every number of a scenario from the arm's own
model, :func:`render_scenario` writes it as the TOML text of
:mod:`fsmc_pin.studies.scenarios` with a comment on every key, and
:func:`scenario_template` does both. The rules (docs/arms.md, "A scenario
for any arm: fsmc-pin init"):

* **Locks.** The joints asked for, plus the leader of every ``<mimic>``
  joint left free (fsmc_pin cannot simulate the coupling; the follower is
  then held at ``multiplier x leader + offset`` by
  :func:`~fsmc_pin.model.robot.load_robot`), at the point of its range
  nearest 0.
* **Working pose q*.** Among :data:`CANDIDATE_POSES` seeded poses drawn in
  the middle half of each joint's range (a joint without usable limits:
  of +-pi rad or +-1 m, :func:`~.template_arm.joint_ranges`), the middle
  of the ranges first, the one with the largest smallest singular value
  of the tool frame's 6 x nv Jacobian (the most distal frame of the
  deepest joint, ``LOCAL_WORLD_ALIGNED``): the farthest from a
  singularity, and at least a quarter range from every joint limit. A
  pose whose gravity torque takes more than :data:`GRAVITY_SHARE` of an
  effort limit is skipped (unless every candidate does).
* **Reference.** ``qd_i = q*_i + sum_k s_k A_i sin(omega_k t)`` with the
  shares and frequencies of :data:`REFERENCE_TERMS`; ``A_i`` is the
  smallest of :data:`MAX_AMPLITUDE` [rad or m], :data:`RANGE_SHARE` of the
  joint's range and what keeps the peak speed ``sum_k s_k A_i omega_k``
  under :data:`VELOCITY_SHARE` of the velocity limit. The run starts on
  the reference (``q0 = q*``, ``v0 = qd'(0)``). Where the gain rule lowers
  a controller's bandwidth (or a lower one is given), every frequency of
  the reference and of the disturbance is scaled by the slowest
  bandwidth over the default one (``time_scale``): a loop of 0.5 Hz is not
  asked to follow a reference of 2.3 rad/s.
* **Disturbance.** ``d_i sin(3 t)``, ``d_i`` = :data:`DISTURBANCE_SHARE` of
  the joint's effort limit; a joint without one (none, 0 or infinite) gets
  :data:`DISTURBANCE_GRAVITY_SHARE` of its largest gravity torque. Either
  is capped at :data:`DISTURBANCE_ERROR_SHARE` ``A_i I_min,i omega^2``, the
  torque of a stiffness ``I_min omega^2`` (a computed-torque loop's
  ``M(q) omega^2`` where the joint is lightest) at half the reference's
  amplitude: a light wrist driven by a strong motor (3 % of a UR10 wrist's
  54 N m on its small inertia) would else be thrown far off its reference.
* **Substeps.** The integration-stability check of
  :func:`~fsmc_pin.sim.simulate.simulate` (RK4 needs ``h lambda <
  RK4_REAL_LIMIT``, ``lambda`` the largest eigenvalue of ``M^-1 diag(F_v)``)
  along the reference, with ``lambda`` raised by ``(1 + p) / (1 - p)``,
  ``p`` the model error: a sweep's plant (friction +p, masses -p) passes too.
* **Gains.** :func:`fsmc_pin.analysis.gains.checked_gains` (what
  ``fsmc-pin gains`` runs) for every controller that has a gain rule (or
  those asked for): its gains, the bandwidth each was derived at (lowered
  where a check at the sample time or of the effort limits demands it)
  and the risks it reports, each kept as a comment; its warnings reach the
  caller as they are. The robot's loading warnings are kept as comments too.
"""

from __future__ import annotations

import logging
import math
import os
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ... import limits
from ...analysis.gains import DEFAULT_BANDWIDTH_HZ, checked_gains, has_gain_rule
from ...control.registry import available_controllers, resolve_controller
from ...errors import InputError
from ...files import toml_string
from ...model.robot import load_robot
from ...model.sources import resolve_robot_source
from ...sim.trajectories import MultiSine
from .template_arm import (
    CANDIDATE_POSES,
    DISTURBANCE_ERROR_SHARE,
    DISTURBANCE_GRAVITY_SHARE,
    DISTURBANCE_OMEGA,
    DISTURBANCE_SHARE,
    GRAVITY_SHARE,
    MAX_AMPLITUDE,
    MODEL_ERROR,
    RANGE_SHARE,
    REFERENCE_TERMS,
    SPEED_FACTOR,
    VELOCITY_SHARE,
    check_effort,
    check_reference,
    disturbance_amplitudes,
    mimic_leader_locks,
    reference_terms,
    singular_values,
    speed_box,
    stable_substeps,
    tool_frame,
    working_pose,
)
from .template_toml import render_scenario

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
    "VELOCITY_SHARE",
    "ScenarioPlan",
    "mimic_leader_locks",
    "render_scenario",
    "scenario_plan",
    "scenario_template",
    "stable_substeps",
    "tool_frame",
    "working_pose",
]


@dataclass
class ScenarioPlan:
    """Every number of a generated scenario, and where it comes from.

    Attributes
    ----------
    spec : str
        ``[robot] spec`` as written (a path relative to ``out_dir`` when given).
    robot : Robot
        The nominal model the numbers were computed on.
    locked_joints : list of str
        ``[robot] locked_joints``: the locks asked for, then the ``<mimic>``
        leaders added (:attr:`mimic_locks`), ``"name"`` or ``"name=value"``.
    mimic_locks : list of str
        The locks added for ``<mimic>`` joints.
    package_dirs, repairs : list of str
        ``[robot] package_dirs`` (as written) and ``[robot] repair``.
    pose : ndarray, shape (nv,)
        The working pose q* [rad or m].
    frame : str
        The tool frame whose Jacobian scored the poses.
    singular_values : ndarray
        That Jacobian's singular values at q*, largest first.
    terms : list of [joint, amplitude, omega, phase]
        The reference's sinusoids [-, rad or m, rad/s, rad].
    v0 : ndarray, shape (nv,)
        The reference's velocity at t = 0 [rad/s or m/s].
    disturbance : ndarray, shape (nv,)
        Amplitude per joint [N m or N].
    disturbance_source : list of str
        ``"effort"``, ``"gravity"`` or ``"loop"`` per joint: what set
        ``disturbance`` (:func:`~.template_arm.disturbance_amplitudes`).
    disturbance_omega : float
        Its angular frequency [rad/s].
    time_scale : float
        The factor of every frequency of the reference and the disturbance
        [1]: the slowest controller's bandwidth over the default one, at most 1.
    substeps : int
        RK4 steps per sample; ``stiffness`` the ``lambda`` it was chosen for [1/s].
    rule : GainRuleResult
        The checked gain rule (:func:`~fsmc_pin.analysis.gains.checked_gains`):
        each controller's gains, bandwidth and risks.
    dt, duration : float
        The sample time [s] and the simulated time [s].
    controller_specs : dict
        Table label -> (spec, spec as written in the scenario).
    velocity_source : str
        What set the gain rule's velocity box (``rule.scales.velocity_limit``).
    notes : list of str
        The warnings of the robot's loading (repairs, implausible numbers).
    """

    spec: str
    robot: object
    locked_joints: list
    mimic_locks: list
    package_dirs: list
    repairs: list
    pose: np.ndarray
    frame: str
    singular_values: np.ndarray
    terms: list
    v0: np.ndarray
    disturbance: np.ndarray
    disturbance_source: list
    disturbance_omega: float
    time_scale: float
    substeps: int
    stiffness: float
    rule: object
    dt: float
    duration: float
    controller_specs: dict = field(default_factory=dict)
    velocity_source: str = ""
    notes: list = field(default_factory=list)

    @property
    def gains(self) -> dict:
        """Controller spec -> its parameters."""
        return self.rule.gains

    def reference(self) -> MultiSine:
        """The reference as a :class:`~fsmc_pin.sim.trajectories.MultiSine`."""
        return MultiSine(self.pose, self.terms)


# -- gains, warnings, paths -----------------------------------------------------------


class _ListHandler(logging.Handler):
    def __init__(self, lines: list):
        super().__init__(logging.WARNING)
        self.lines = lines

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(record.getMessage())


class _Collected:
    """Collect the warnings and the fsmc_pin log warnings of a block into ``lines``.

    Python warnings are given again on exit (so that the caller sees them
    too); log records reach the other handlers as usual.
    """

    def __init__(self, lines: list):
        self.lines = lines
        self.handler = _ListHandler(lines)
        self.catch = warnings.catch_warnings(record=True)

    def __enter__(self):
        self.caught = self.catch.__enter__()
        warnings.simplefilter("always")
        logging.getLogger("fsmc_pin").addHandler(self.handler)
        return self

    def __exit__(self, *exc):
        logging.getLogger("fsmc_pin").removeHandler(self.handler)
        self.catch.__exit__(*exc)
        for w in self.caught:
            if str(w.message) not in self.lines:
                self.lines.append(str(w.message))
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return False


def _relocated(path: str, out_dir) -> str:
    """A relative ``path`` (from the working folder) made relative to ``out_dir``."""
    if out_dir is None or Path(path).expanduser().is_absolute():
        return path
    rel = os.path.relpath(os.path.abspath(path), os.path.abspath(out_dir))
    return rel if ("/" in rel or rel.endswith((".urdf", ".xml"))) else f"./{rel}"


def _relocated_controller(spec: str, out_dir) -> str:
    where, sep, cls = spec.rpartition(":")
    if sep and where.endswith(".py"):
        return f"{_relocated(where, out_dir)}:{cls}"
    return spec


def _controller_specs(controllers) -> dict:
    """``{label: spec}``: the controllers asked for (default: every one with a gain rule)."""
    from . import controller_label  # the package's own API (it imports this module)

    if controllers is None:
        specs = [info.name for info in available_controllers() if has_gain_rule(info.cls)]
    else:
        specs = list(dict.fromkeys(str(c) for c in controllers))
    labels: dict = {}
    for spec in specs:
        toml_string(spec, "--controller")  # a spec no TOML file can hold is refused first
        label = controller_label(resolve_controller(spec).cls)
        if label in labels:
            raise InputError(
                f"--controller {labels[label]} and --controller {spec} both make the table "
                f"[controllers.{label}]: give only one of them"
            )
        labels[label] = spec
    if not labels:
        raise InputError("no controller: give at least one --controller NAME")
    return labels


def _slowest_hz(rule) -> float:
    """The slowest controller's bandwidth [Hz]."""
    return min(e.bandwidth_hz for e in rule.controllers.values())


def _time_scale(rule) -> float:
    """The slowest controller's bandwidth over the default one, at most 1."""
    return min(1.0, _slowest_hz(rule) / DEFAULT_BANDWIDTH_HZ)


def _disturbance(robot, rule):
    """(amplitudes, sources, reference terms) at the time scale of ``rule``."""
    time_scale = _time_scale(rule)
    terms = reference_terms(robot, time_scale)
    amplitude = np.zeros(robot.nv)
    for j, a, _, _ in terms:
        amplitude[j] += abs(a)
    scales = replace(rule.scales, bandwidth_rad_s=2 * math.pi * _slowest_hz(rule))
    dist, source = disturbance_amplitudes(robot, scales, amplitude)
    return dist, source, terms


def _velocity_box(robot, velocity_limits):
    """The gain rule's velocity box (None: the URDF's), and what set it."""
    if velocity_limits is None:
        box = speed_box(robot, reference_terms(robot))
        return box, (
            f"{SPEED_FACTOR:g} x the reference's peak speed, at most the URDF's velocity "
            "limits (benchmarks/init_speed_study.py)"
        )
    if isinstance(velocity_limits, str) and velocity_limits.strip().lower() == "urdf":
        return None, "the URDF's velocity limits"
    return velocity_limits, "given (--velocity-limit)"


def _check_duration(duration) -> float:
    try:
        value = float(duration)
    except (TypeError, ValueError):
        raise InputError(f"--duration {duration!r}: not a number [s]") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"--duration {duration!r}: must be a finite number > 0 [s]")
    limits.check_at_most(value, limits.MAX_DURATION_S, "--duration", "s")
    return value


def scenario_plan(
    robot_spec,
    *,
    locked_joints=(),
    package_dirs=(),
    repairs=(),
    controllers=None,
    bandwidth_hz: float | None = None,
    dt: float = 1e-3,
    duration: float = 10.0,
    out_dir=None,
    seed: int = 0,
    velocity_limits=None,
) -> ScenarioPlan:
    """Choose every number of a scenario for ``robot_spec`` (rules: the module docstring).

    Parameters are those of :func:`scenario_template`; ``seed`` seeds the
    pose candidates and the gain rule's sampling.

    Returns
    -------
    ScenarioPlan

    Raises
    ------
    RobotModelError
        If the robot cannot be loaded with these locks, folders and repairs.
    InputError, GainError, ControllerError
        On a bad sample time, bandwidth or duration, a controller without a
        gain rule, or one that cannot be resolved.
    """
    duration = _check_duration(duration)
    labels = _controller_specs(controllers)
    locks = [str(x) for x in locked_joints]
    mimic = mimic_leader_locks(robot_spec, locks)
    notes: list = []
    with _Collected(notes):
        robot = load_robot(
            robot_spec,
            locked_joints=locks + mimic,
            package_dirs=[str(d) for d in package_dirs] or None,
            repairs=[str(r) for r in repairs],
        )
    box, box_source = _velocity_box(robot, velocity_limits)
    rule_args = dict(bandwidth=bandwidth_hz, dt=dt, seed=seed, velocity_limits=box)
    # Twice: the disturbance is scaled by the slowest bandwidth of a first pass,
    # then every switching gain covers it. Covering it can only lower a
    # bandwidth, and so the disturbance; the one written stays below the bound.
    first = checked_gains(robot, list(labels.values()), warn=False, **rule_args)
    bound, _, _ = _disturbance(robot, first)
    rule = checked_gains(robot, list(labels.values()), disturbance_bound=bound, **rule_args)
    dist, source, terms = _disturbance(robot, rule)
    dist = np.minimum(dist, bound)
    time_scale = _time_scale(rule)
    pose, frame, _ = working_pose(robot, seed=seed)
    pose = np.round(pose, 4)
    ref = MultiSine(pose, terms)
    check_reference(robot, ref, duration)
    check_effort(robot, ref, dist, duration)
    substeps, lam = stable_substeps(robot, ref, dt, duration)
    spec = os.fspath(robot_spec)
    if resolve_robot_source(spec).name == "urdf":  # a path: relative to the scenario file
        spec = _relocated(spec, out_dir)
    return ScenarioPlan(
        spec=spec,
        robot=robot,
        locked_joints=locks + mimic,
        mimic_locks=mimic,
        package_dirs=[_relocated(str(d), out_dir) for d in package_dirs],
        repairs=[str(r) for r in repairs],
        pose=pose,
        frame=robot.model.frames[frame].name,
        singular_values=singular_values(robot, frame, pose),
        terms=terms,
        v0=ref.sample([0.0])[1][0],
        disturbance=dist,
        disturbance_source=source,
        disturbance_omega=float(f"{DISTURBANCE_OMEGA * time_scale:.4g}"),
        time_scale=time_scale,
        substeps=substeps,
        stiffness=lam,
        rule=rule,
        dt=float(dt),
        duration=duration,
        controller_specs={
            label: (spec_, _relocated_controller(spec_, out_dir)) for label, spec_ in labels.items()
        },
        velocity_source=box_source,
        notes=notes,
    )


def scenario_template(
    robot_spec,
    *,
    locked_joints=(),
    package_dirs=(),
    repairs=(),
    controllers=None,
    bandwidth_hz: float | None = None,
    dt: float = 1e-3,
    duration: float = 10.0,
    out_dir=None,
    name: str | None = None,
    command: str | None = None,
    velocity_limits=None,
) -> str:
    """A complete, commented scenario TOML for any arm, ready for ``fsmc-pin run``.

    Parameters
    ----------
    robot_spec : str or path
        A bundled or example-robot-data name, or a URDF path.
    locked_joints : sequence of str
        Joints to lock, ``"name"`` (at 0) or ``"name=value"`` [rad or m];
        the leader of a free ``<mimic>`` joint is added
        (:func:`mimic_leader_locks`).
    package_dirs : sequence of str
        Folders searched first for ``package://`` URIs (``[robot] package_dirs``).
    repairs : sequence of str
        Repairs of the URDF (``[robot] repair``, :func:`~fsmc_pin.model.robot.load_robot`).
    controllers : sequence of str, optional
        Controller specs; default: every controller with a gain rule.
    bandwidth_hz : float, optional
        Closed-loop bandwidth of the gain rule [Hz]; None: the rule's
        default (:data:`~fsmc_pin.analysis.gains.DEFAULT_BANDWIDTH_HZ`),
        lowered for a controller whose gains fail a check at that bandwidth
        (:func:`~fsmc_pin.analysis.gains.checked_gains`); a bandwidth given
        is kept, its risks reported.
    dt : float
        Controller sample time [s].
    duration : float
        Simulated time [s].
    out_dir : path, optional
        The folder the scenario will be saved in: relative paths (the URDF,
        the package folders, a ``file.py`` controller), taken from the
        working folder, are written relative to it, as a scenario reads
        them. None: written as given (right for a file saved in the working folder).
    name : str, optional
        The scenario's name (default: the robot's).
    velocity_limits : float, sequence of float or "urdf", optional
        The velocity box [rad/s or m/s] the gain rule bounds the Coriolis
        and friction terms over (``init --velocity-limit``). None: how fast
        the run will move, :data:`~.template_arm.SPEED_FACTOR` times the
        reference's peak speed, at most the URDF's limits
        (:func:`~.template_arm.speed_box`); ``"urdf"``: the URDF's limits,
        as ``fsmc-pin gains`` (a URDF that allows 1000 rad/s then makes the
        switching gains huge).
    command : str, optional
        What wrote it, quoted in the first comment line.

    Returns
    -------
    str
        The TOML text (rules: :mod:`fsmc_pin.studies.scenarios.template`).

    Raises
    ------
    RobotModelError, InputError, GainError, ControllerError
        As :func:`scenario_plan`.
    """
    plan = scenario_plan(
        robot_spec,
        locked_joints=locked_joints,
        package_dirs=package_dirs,
        repairs=repairs,
        controllers=controllers,
        bandwidth_hz=bandwidth_hz,
        dt=dt,
        duration=duration,
        out_dir=out_dir,
        velocity_limits=velocity_limits,
    )
    return render_scenario(plan, name=name, command=command)
