"""The controller contract (fsmc_pin.testing): every built-in and example keeps it, and
each deliberately broken controller is named by the one rule it breaks.

This is the one test of params(), reset(), the state, the torque's shape, the signals,
the law's compilation and both engines for every controller (it replaces the
per-controller copies); the laws' numbers are checked in tests/control/test_laws.py.
"""

from __future__ import annotations

import json

import pytest

from fsmc_pin.cli import main
from fsmc_pin.control import CONTROLLERS
from fsmc_pin.errors import FsmcError
from fsmc_pin.testing import (
    RULES,
    ControllerCheckError,
    check_controller,
    parametrize_with_checks,
)
from tests.support.paths import DATA, ROOT, load_script

EXAMPLES = [f"{ROOT / 'examples' / 'own_controller' / 'terminal_smc.py'}:TerminalSMC"]
BROKEN_FILE = DATA / "broken_controllers.py"


BROKEN = load_script(BROKEN_FILE).BROKEN


@pytest.mark.slow
@parametrize_with_checks(sorted(CONTROLLERS) + EXAMPLES)
def test_builtins_and_examples_keep_the_contract(controller, check):
    check(controller)


@pytest.mark.slow
@parametrize_with_checks(sorted(CONTROLLERS), robot="ur5")
def test_builtins_keep_the_contract_on_a_six_joint_arm(controller, check):
    check(controller)


# Parameter sets other than the gain rule's: the options each law branches on.
VARIANTS = {
    "sta_levant": ("sta", dict(kp=55.0, kd=22.0, L=200.0, inertia=3.0)),
    "tdc_per_joint_mbar": ("tdc", dict(mbar=[0.5, 0.2], kp=25.0, kd=10.0)),
    "ismc_bl": ("ismc", dict(kp=25.0, kd=10.0, k=30.0, phi=0.2)),
    "fsmc_i_bounded": ("fsmc_i", dict(kp=55.0, kd=22.0, k=50.0, integral_limit=5.0)),
    "fsmc_difference_init": ("fsmc", dict(kp=55.0, kd=22.0, k=50.0, ds_init="difference")),
    "fsmc_unfiltered": ("fsmc", dict(kp=55.0, kd=22.0, k=50.0, ds_cutoff_hz=None)),
}


@pytest.mark.slow
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_option_variants_keep_the_contract(variant):
    name, params = VARIANTS[variant]
    report = check_controller(name, params=params)
    assert [r.status for r in report.results] == ["pass"] * len(RULES), str(report)


@pytest.mark.slow
@pytest.mark.parametrize("cls", list(BROKEN), ids=[c.__name__ for c in BROKEN])
def test_each_broken_controller_is_named_by_the_rule_it_breaks(cls):
    rule = BROKEN[cls]
    report = check_controller(cls, raise_on_failure=False)
    assert [r.rule for r in report.failures] == [rule], str(report)
    failure = report.failures[0]
    assert "\n" not in failure.detail and failure.detail
    with pytest.raises(ControllerCheckError, match=f"'{cls.__name__}' breaks rule '{rule}'"):
        check_controller(cls, rules=[rule])


def test_a_rule_that_needs_a_broken_one_is_skipped_naming_it():
    by_name = {c.__name__: c for c in BROKEN}
    report = check_controller(by_name["DoesNotCompile"], raise_on_failure=False)
    status = {r.rule: (r.status, r.detail) for r in report.results}
    assert status["torque"] == ("skip", "not run: it breaks 'law-compiles'")
    assert status["engines-agree"][0] == "skip"
    # A controller without a law skips the law's rules, saying why.
    report = check_controller(by_name["HiddenFilter"], rules=["law-compiles", "torque"])
    assert report.results[0].status == "skip" and "has no law" in report.results[0].detail
    assert report.results[1].status == "pass"


def test_unknown_rules_and_robots_are_one_line_errors():
    with pytest.raises(FsmcError, match="rule 'speed': not a rule of the contract"):
        check_controller("pd", rules=["speed"])
    with pytest.raises(FsmcError, match="no_such_arm"):
        check_controller("pd", robot="no_such_arm")


def test_cli_check_controller_names_the_rules(capsys):
    spec = f"{BROKEN_FILE}:OneTorque"
    assert main(["check-controller", "pd", spec]) == 1
    out = capsys.readouterr().out
    assert "pass  engines-agree" in out
    assert "fail  torque" in out and "returned a torque of shape (1,)" in out
    assert out.rstrip().endswith(f"1 of 2 controllers keep the contract; broken: {spec}")
    assert main(["check-controller", "pd", "--rule", "torque", "--json"]) == 0
    (report,) = json.loads(capsys.readouterr().out)
    assert report["ok"] and [r["rule"] for r in report["results"]] == ["torque"]


def test_cli_check_controller_refusals_are_exit_2(capsys):
    assert main(["check-controller"]) == 2
    assert "give a controller SPEC" in capsys.readouterr().err
    assert main(["check-controller", "pd", "--params", "[1, 2]"]) == 2
    assert "must be a JSON object" in capsys.readouterr().err
    assert main(["check-controller", "no_such_controller"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no_such_controller" in err
