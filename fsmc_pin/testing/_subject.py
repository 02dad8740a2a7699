"""The controller under check: how it is built, the inputs it is fed, the replay of a run."""

from __future__ import annotations

import inspect
import json
import math

import numpy as np

from ..control.registry import check_constructed, resolve_controller
from ..errors import FsmcError, user_code_location
from ..model.robot import Robot, load_robot

#: Length [s] of the closed-loop run whose inputs are recorded, and of the engines' comparison.
RUN_S = 0.2
#: Initial position error [rad or m] of that run, so that every law has work to do.
START_ERROR = 0.05


class Broken(Exception):
    """Raised by a rule that the controller breaks; its text is the why, in one line."""


class Skipped(Exception):
    """Raised by a rule that does not apply to this controller; its text says why."""


def user_failure(exc: BaseException, doing: str) -> Broken:
    """The Broken of the controller's own code raising ``exc`` while ``doing`` something."""
    where = user_code_location(exc)
    at = f" ({where})" if where else ""
    if isinstance(exc, SystemExit):
        return Broken(f"{doing}{at}: the controller called sys.exit({exc.code!r})")
    text = f": {exc}" if str(exc) else ""
    if isinstance(exc, FsmcError) and str(exc):
        return Broken(f"{doing}{at}: {exc}")
    return Broken(f"{doing}{at}: {type(exc).__name__}{text}")


def _robot(robot) -> Robot:
    return robot if isinstance(robot, Robot) else load_robot(robot)


class Subject:
    """One controller (spec or class) on one robot, with the parameters it is built from.

    Parameters
    ----------
    controller : str or type
        A spec (registry name, ``module:Class``, ``file.py:Class``) or a Controller class.
    robot : str or Robot
        The arm: a name or URDF path for :func:`~fsmc_pin.load_robot`, or a Robot.
    params : dict, optional
        Constructor parameters; default: the constructor's defaults, else (an
        argument without a default, or defaults that do not fit this arm, such
        as per-joint gains of another arm) the class's blind gain rule
        (``suggest_params``).
    """

    def __init__(self, controller, robot="two_link_payload", params=None):
        self.info = resolve_controller(controller)
        self.cls = self.info.cls
        self.label = self.info.name if isinstance(controller, str) else self.cls.__qualname__
        self.robot_spec = robot
        self.robot = _robot(robot)
        # The plant is a second object: a model-based controller keeps its own robot.
        self.plant = self.robot.perturbed() if isinstance(robot, Robot) else load_robot(robot)
        self.given = None if params is None else dict(params)
        self._params = None
        self.built_from = None
        self._inputs = None
        self.outcomes = {}  # rule -> CheckResult, once run

    # -- construction ----------------------------------------------------------
    def parameters(self) -> list[inspect.Parameter]:
        """The constructor's parameters after ``robot``."""
        return list(inspect.signature(self.cls.__init__).parameters.values())[2:]

    def constructor_args(self) -> list[inspect.Parameter]:
        """The constructor's parameters after ``robot`` (no ``*args``/``**kwargs``)."""
        return [p for p in self.parameters() if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]

    def params(self) -> dict:
        """The parameters the controller is built from (decided on first use)."""
        if self._params is None:
            if self.given is not None:
                self._params, self.built_from = self.given, "the given parameters"
            elif all(p.default is not p.empty for p in self.constructor_args()):
                self._params, self.built_from = {}, "its defaults"
                if self.has_rule() and not self._builds({}):
                    # Defaults written for one arm (per joint): the rule fits any arm.
                    self._params = self.rule_params()
                    self.built_from = "its gain rule (its defaults do not fit this arm)"
            elif self.has_rule():
                self._params, self.built_from = self.rule_params(), "its gain rule"
            else:
                needed = [p.name for p in self.constructor_args() if p.default is p.empty]
                raise Broken(
                    f"it needs {', '.join(needed)} and has no gain rule (a classmethod "
                    "suggest_params(scales)); give defaults or a rule"
                )
        return dict(self._params)

    def has_rule(self) -> bool:
        """Whether the class has a blind gain rule (``suggest_params``)."""
        return callable(getattr(self.cls, "suggest_params", None))

    def _builds(self, params: dict) -> bool:
        try:
            self.cls(self.robot, **params)
        except (Exception, SystemExit):
            return False
        return True

    def rule_params(self) -> dict:
        """The blind gain rule's parameters for this robot."""
        from ..analysis.gains import suggest_gains

        try:
            return suggest_gains(self.robot, self.cls)
        except FsmcError as exc:
            raise Broken(f"its gain rule fails: {exc}") from None

    def build(self, params: dict | None = None, what: str = "building it"):
        """A new controller on the robot (the given, default or rule parameters)."""
        params = self.params() if params is None else params
        try:
            controller = self.cls(self.robot, **params)
        except (Exception, SystemExit) as exc:
            raise user_failure(
                exc, f"{what} from {json.dumps(params, default=str)[:200]}"
            ) from None
        try:
            check_constructed(controller, self.label)
        except FsmcError as exc:
            raise Broken(str(exc)) from None
        return controller

    # -- inputs ------------------------------------------------------------------
    def reference(self):
        """A slow multisine about the middle of each joint's range (rad or m)."""
        from ..sim.trajectories import MultiSine

        lo, hi = self.robot.position_limits
        finite = np.isfinite(lo) & np.isfinite(hi)
        mid = np.where(finite, 0.5 * (lo + hi), 0.0)
        amp = np.where(finite, np.minimum(0.2 * (hi - lo), 0.3), 0.3)
        terms = [
            (j, float(amp[j]), 2 * math.pi * (0.5 + 0.1 * j), 0.7 * j) for j in range(mid.size)
        ]
        return MultiSine(mid, terms, name="check-controller")

    def start(self) -> np.ndarray:
        """The initial joint coordinates: the reference's, off by :data:`START_ERROR`."""
        qd0 = self.reference()(0.0)[0]
        lo, hi = self.robot.position_limits
        return np.clip(qd0 + START_ERROR, lo, hi)

    def simulate(self, controller, engine: str, duration: float = RUN_S):
        """The closed loop on the plant, from :meth:`start`, by ``engine``."""
        from ..sim.simulate import simulate

        return simulate(
            self.plant,
            controller,
            self.reference(),
            duration,
            dt=controller.dt,
            q0=self.start(),
            engine=engine,
            check_reference=False,
        )

    def inputs(self) -> list[tuple]:
        """Recorded controller inputs ``(t, q, v, qd, vd, ad)``, one per sample.

        From a closed-loop run in the Python engine; if that run diverges
        (or fails), from the reference with a fixed error pattern instead:
        the rules need inputs, not a stable loop.
        """
        if self._inputs is None:
            ref = self.reference()
            controller = self.build()
            try:
                res = self.simulate(controller, "python")
                T, Q, V = res.t, res.q, res.v
            except (Exception, SystemExit):  # diverged, or failed: the rules will say why
                T = np.arange(int(round(RUN_S / controller.dt))) * controller.dt
                QD, VD, _ = ref.sample(T)
                wave = np.sin(7.0 * T[:, None] + np.arange(QD.shape[1]))
                Q, V = QD + START_ERROR * wave, VD + 0.3 * wave
            QD, VD, AD = ref.sample(T)
            self._inputs = [
                (float(T[k]), *(np.ascontiguousarray(x[k]) for x in (Q, V, QD, VD, AD)))
                for k in range(T.size)
            ]
        return self._inputs


def replay(controller, inputs, what: str = "calling it") -> list[np.ndarray]:
    """The torques of ``controller`` fed ``inputs`` in order, as the simulator feeds them.

    ``tau_applied`` (the law's ``tau_prev``) is set to each torque, as an
    unsaturated plant would apply it.
    """
    out = []
    for t, q, v, qd, vd, ad in inputs:
        try:
            tau = controller(t, q, v, qd, vd, ad)
        except (Exception, SystemExit) as exc:
            raise user_failure(exc, f"{what} at t={t:.4g} s") from None
        out.append(np.array(tau, dtype=float, copy=True))
        controller.tau_applied[:] = tau
    return out


def first_difference(a, b, rtol: float, atol: float):
    """(index, max abs difference) of the first pair of arrays that differ, else None."""
    for k, (x, y) in enumerate(zip(a, b)):
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if x.shape != y.shape:
            return k, math.inf
        if not np.allclose(x, y, rtol=rtol, atol=atol, equal_nan=True):
            return k, float(np.nanmax(np.abs(x - y)))
    return None


def same_state(a: dict, b: dict, rtol: float = 1e-12, atol: float = 1e-12) -> str | None:
    """None if the two ``get_state()`` dicts agree, else the first name that differs."""
    if set(a) != set(b):
        return f"the names differ ({sorted(a)} against {sorted(b)})"
    for name in a:
        x, y = np.asarray(a[name], dtype=float), np.asarray(b[name], dtype=float)
        if x.shape != y.shape or not np.allclose(x, y, rtol=rtol, atol=atol, equal_nan=True):
            return f"'{name}' is {np.round(y, 6).tolist()}, not {np.round(x, 6).tolist()}"
    return None
