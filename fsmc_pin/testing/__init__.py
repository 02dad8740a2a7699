"""The controller contract, checked: run it on your own controller (after scikit-learn's).

:func:`check_controller` builds a controller (a spec or a class) on an arm
and checks every rule of the contract the engines, the sweeps and the
results rely on; each failure names the rule it breaks and why, in one line.
:func:`parametrize_with_checks` gives the same rules to pytest, one test
each::

    from fsmc_pin.testing import parametrize_with_checks

    @parametrize_with_checks(["my_controller.py:MyController"])
    def test_contract(controller, check):
        check(controller)

The command line's door is ``fsmc-pin check-controller SPEC [--robot ROBOT]``.

The rules (:data:`RULES`, in the order they run):

==================== ===========================================================
``constructible``    built from the constructor's defaults, or from its gain
                     rule (``suggest_params``) when an argument has no default
                     or the defaults do not fit the arm; ``__init__`` calls
                     ``super().__init__(robot, dt)``; a model-based controller
                     keeps its nominal model as ``self.robot``
``params-json``      ``params()`` is a dict of JSON data
``params-complete``  ``params()`` names every constructor argument after robot
``law-compiles``     the law compiles bounds-checked and for the compiled loop
                     (skipped for a controller without a law)
``torque``           every torque is a finite float array of shape (nv,)
``signals``          every name in ``signal_names`` is an (nv,) signal written
                     at every sample; ``signal_units`` names only those
``params-rebuild``   ``cls(robot, **params())`` has equal params and torques
``reset``            after a run, ``reset()`` gives back the state after
                     ``__init__``, zero signals, and the same torques again
``state-roundtrip``  ``get_state()`` returns copies of all the state: a new
                     controller given it continues with the same torques
``law-matches-python`` the compiled law equals the plain Python law on the
                     recorded inputs (to 1e-9 relative)
``engines-agree``    the compiled and the Python engine give the same short
                     closed-loop run (to 1e-7 of each quantity's scale)
==================== ===========================================================

A rule whose prerequisite fails is skipped (:data:`REQUIRES`): every rule
needs ``constructible``, the rules that run the controller need
``law-compiles`` and ``torque``, so each fault is named once.

The inputs are recorded from a 0.2 s closed-loop run of the controller in
the Python engine, tracking a slow multisine about the middle of each
joint's range from a start 0.05 rad (or m) off it; on a run that diverges,
from the reference with a fixed error pattern.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

from ..errors import FsmcError
from ._rules import REQUIRES, RULES
from ._subject import Broken, Skipped, Subject, user_failure

__all__ = [
    "RULES",
    "REQUIRES",
    "CheckResult",
    "ControllerCheckError",
    "ControllerReport",
    "check_controller",
    "controller_checks",
    "parametrize_with_checks",
]

DEFAULT_ROBOT = "two_link_payload"


class ControllerCheckError(FsmcError, AssertionError):
    """A controller breaks a rule of the contract; the message names the rule.

    Attributes
    ----------
    rules : list of str
        The rules broken.
    """

    def __init__(self, message: str, rules=()):
        super().__init__(message)
        self.rules = list(rules)


@dataclass(frozen=True)
class CheckResult:
    """One rule's outcome: ``status`` is "pass", "fail" or "skip"; ``detail`` says what."""

    rule: str
    status: str
    detail: str


@dataclass
class ControllerReport:
    """Every rule's outcome for one controller on one robot."""

    controller: str
    robot: str
    results: list[CheckResult] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True if no rule failed."""
        return not self.failures

    @property
    def failures(self) -> list[CheckResult]:
        return [r for r in self.results if r.status == "fail"]

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {
            "controller": self.controller,
            "robot": self.robot,
            "ok": self.ok,
            "results": [r.__dict__ for r in self.results],
        }

    def __str__(self) -> str:
        width = max(len(r) for r in RULES)
        head = f"controller '{self.controller}' on {self.robot}:"
        lines = [f"  {r.status:4}  {r.rule:{width}}  {r.detail}" for r in self.results]
        return "\n".join([head, *lines])

    def raise_for_failures(self) -> None:
        """Raise :class:`ControllerCheckError` naming every failed rule."""
        if self.failures:
            first = self.failures[0]
            more = len(self.failures) - 1
            tail = f" (and {more} more: {', '.join(f.rule for f in self.failures[1:])})"
            raise ControllerCheckError(
                f"controller '{self.controller}' breaks rule '{first.rule}': {first.detail}"
                + (tail if more else ""),
                [f.rule for f in self.failures],
            )


def _rule_names(rules) -> list[str]:
    if rules is None:
        return list(RULES)
    rules = [rules] if isinstance(rules, str) else list(rules)
    for r in rules:
        if r not in RULES:
            raise FsmcError(f"rule '{r}': not a rule of the contract ({', '.join(RULES)})")
    return rules


def _run_rule(sub: Subject, rule: str) -> CheckResult:
    """The outcome of ``rule`` (run once per subject); not run if a rule it needs fails."""
    done = sub.outcomes.get(rule)
    if done is not None:
        return done
    broken = [r for r in REQUIRES[rule] if _run_rule(sub, r).status == "fail"]
    if broken:
        result = CheckResult(rule, "skip", f"not run: it breaks '{broken[0]}'")
    else:
        try:
            result = CheckResult(rule, "pass", RULES[rule](sub))
        except Broken as exc:
            result = CheckResult(rule, "fail", str(exc))
        except Skipped as exc:
            result = CheckResult(rule, "skip", str(exc))
        except (Exception, SystemExit) as exc:  # the controller's own code, outside a replay
            result = CheckResult(rule, "fail", str(user_failure(exc, "its code")))
    sub.outcomes[rule] = result
    return result


def check_controller(
    controller, robot=DEFAULT_ROBOT, *, params=None, rules=None, raise_on_failure=True
) -> ControllerReport:
    """Check ``controller`` against the contract's rules on ``robot``.

    Parameters
    ----------
    controller : str or type
        A spec (registry name, ``module:Class``, ``file.py:Class``) or a
        :class:`~fsmc_pin.control.Controller` subclass.
    robot : str or Robot
        The arm (a name or URDF path of :func:`~fsmc_pin.load_robot`, or a
        Robot); default the paper's two-link arm.
    params : dict, optional
        Constructor parameters; default its defaults, else its gain rule.
    rules : str or list of str, optional
        Only these rules of :data:`RULES` (default all, in order). A rule
        whose prerequisite fails (``constructible`` for all, ``torque`` for
        those that run the controller; :data:`REQUIRES`) is skipped, so that
        each fault is named once.
    raise_on_failure : bool
        Raise :class:`ControllerCheckError` if a rule fails (default);
        False returns the report either way.

    Returns
    -------
    ControllerReport

    Raises
    ------
    ControllerCheckError
        If a rule fails (and ``raise_on_failure``), naming the rule.
    FsmcError
        If the spec, the robot or a rule name cannot be resolved.
    """
    names = _rule_names(rules)
    sub = Subject(controller, robot, params)
    report = ControllerReport(sub.label, sub.robot.name)
    report.results = [_run_rule(sub, rule) for rule in names]
    if raise_on_failure:
        report.raise_for_failures()
    return report


@functools.lru_cache(maxsize=32)
def _subject(controller, robot, params_key) -> Subject:
    import json

    return Subject(controller, robot, None if params_key is None else json.loads(params_key))


def _check(rule: str, robot, params_key, controller) -> None:
    sub = _subject(controller, robot, params_key)
    result = _run_rule(sub, rule)
    if result.status == "fail":
        raise ControllerCheckError(
            f"controller '{sub.label}' breaks rule '{rule}': {result.detail}", [rule]
        )
    if result.status == "skip":
        import pytest

        pytest.skip(f"rule '{rule}': {result.detail}")


def controller_checks(controller, robot=DEFAULT_ROBOT, *, params=None):
    """``(rule, check)`` pairs: ``check(controller)`` runs one rule, raising on failure.

    The controller is built and its inputs recorded once for all the rules.
    """
    import json

    key = None if params is None else json.dumps(params, sort_keys=True)
    if not isinstance(robot, str):
        raise FsmcError("controller_checks: give the robot by name or path (a str)")
    for rule in RULES:
        check = functools.partial(_check, rule, robot, key)
        check.__name__ = rule  # pytest ids and reprs
        yield rule, check


def parametrize_with_checks(controllers, robot=DEFAULT_ROBOT):
    """A pytest mark: one test per (controller, rule), arguments ``controller, check``.

    Parameters
    ----------
    controllers : list of str or type
        Specs or classes to check.
    robot : str
        The arm, by name or URDF path.

    Examples
    --------
    >>> @parametrize_with_checks(["pd", "fsmc"])  # doctest: +SKIP
    ... def test_contract(controller, check):
    ...     check(controller)
    """
    import pytest

    cases, ids = [], []
    for spec in controllers:
        label = spec if isinstance(spec, str) else spec.__qualname__
        for rule, check in controller_checks(spec, robot):
            cases.append((spec, check))
            ids.append(f"{label}-{rule}")
    return pytest.mark.parametrize("controller, check", cases, ids=ids)
