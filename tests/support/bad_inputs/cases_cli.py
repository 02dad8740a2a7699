"""The command line itself and the simulation API: usage errors, controllers, run options."""

import numpy as np

import fsmc_pin
from fsmc_pin.errors import ControllerError, InputError, KernelError
from fsmc_pin.studies.scenarios import load_scenario

from .case import Case

_BAD_CTRL = """
import numpy as np
from fsmc_pin.control import Controller, control_law


class Raises(Controller):
    name = "raises"

    def _compute(self, t, q, v, qd, vd, ad):
        raise KeyError("gain table")


class WrongShape(Controller):
    name = "wrong_shape"

    def _compute(self, t, q, v, qd, vd, ad):
        return np.zeros(self.n + 3)


class NotAController:
    pass


@control_law
def law(q, G, tau):
    pass


@control_law
def law_with_gain(q, gain, tau):
    pass


class NeedsNominal(Controller):
    name = "needs_nominal"
    law = law


class NanParams(Controller):
    name = "nan_params"
    law = law_with_gain

    def __init__(self, robot, dt=1e-3):
        super().__init__(robot, dt)
        self.gain = np.nan
"""


def _plugin(work):
    (work / "ctrl.py").write_text(_BAD_CTRL)
    (work / "syntax.py").write_text("def broken(:\n")


def _robot():
    return fsmc_pin.load_robot("two_link_payload")


def _ref():
    return load_scenario("paper_two_link").make_reference()


def _sim(ctrl=None, **kw):
    robot = _robot()
    ctrl = ctrl or fsmc_pin.make_controller("pd", robot, kp=1.0, kd=1.0)
    return fsmc_pin.simulate(robot, ctrl, _ref(), kw.pop("duration", 0.1), **kw)


def _run(*extra, out="o"):
    return ["run", "paper_two_link", "--duration", "0.1", "--out", out, *extra]


CASES = [
    # usage errors: one line, status 2
    Case("cli-unknown-command", ["nope"], match="invalid choice: 'nope'"),
    Case("cli-missing-argument", ["run"], match="required"),
    Case("cli-bad-float", ["run", "paper_two_link", "--duration", "x"], match="invalid float"),
    Case("cli-unknown-option", ["info", "ur5", "--frobnicate"], match="unrecognized"),
    Case("cli-unknown-robot", ["info", "no_such_robot"], match="no_such_robot"),
    Case("cli-unknown-scenario", ["run", "nowhere.toml"], match="unknown scenario"),
    Case(
        "cli-unknown-bundled-scenario",
        ["scenarios", "nowhere"],
        match=r"no bundled scenario 'nowhere' \(bundled: .*paper_two_link",
    ),
    Case(
        "cli-unknown-controller-label",
        _run("--controller", "lqr"),
        match="no controller 'lqr'",
        untouched="o",
    ),
    # controllers from files
    Case(
        "ctrl-raises-in-compute",
        _run("--controller", "ctrl.py:Raises"),
        setup=_plugin,
        match=r"controller 'raises' failed at t=0 s: KeyError",
    ),
    Case(
        "ctrl-wrong-torque-shape",
        _run("--controller", "ctrl.py:WrongShape"),
        setup=_plugin,
        match=r"controller 'wrong_shape' returned a torque of shape \(5,\); expected \(2,\)",
    ),
    Case(
        "ctrl-not-a-controller",
        _run("--controller", "ctrl.py:NotAController"),
        setup=_plugin,
        match="not a subclass of fsmc_pin.control.Controller",
        untouched="o",
    ),
    Case(
        "ctrl-missing-class",
        _run("--controller", "ctrl.py:Nope"),
        setup=_plugin,
        match="has no attribute 'Nope'",
        untouched="o",
    ),
    Case(
        "ctrl-missing-file",
        _run("--controller", "missing.py:X"),
        match="does not exist",
        untouched="o",
    ),
    Case(
        "ctrl-syntax-error",
        _run("--controller", "syntax.py:X"),
        setup=_plugin,
        match="cannot be imported: SyntaxError",
        untouched="o",
    ),
    Case(
        "ctrl-module-missing",
        _run("--controller", "no_such_module:X"),
        match="module 'no_such_module' cannot be imported",
        untouched="o",
    ),
    Case(
        "ctrl-kernel-needs-nominal",
        _run("--controller", "ctrl.py:NeedsNominal"),
        setup=_plugin,
        match="its law uses G but the controller has no nominal model",
    ),
    Case(
        "ctrl-kernel-nan-params",
        _run("--controller", "ctrl.py:NanParams"),
        setup=_plugin,
        match="law 'law_with_gain' argument 'gain': holds NaN",
    ),
    # the simulation API
    Case(
        "api-record-every-zero",
        call=lambda w: _sim(record_every=0),
        error=InputError,
        match="record_every",
    ),
    Case(
        "api-record-every-float",
        call=lambda w: _sim(record_every=2.5),
        error=InputError,
        match="record_every",
    ),
    Case(
        "api-record-every-too-large",
        call=lambda w: _sim(record_every=10**6),
        error=InputError,
        match="only 100 samples",
    ),
    Case(
        "api-memory-guard",
        call=lambda w: _sim(duration=1e9, check_reference=False),
        error=InputError,
        match=r"would hold about .* more than the .* available",
    ),
    Case(
        "api-bad-engine",
        call=lambda w: _sim(engine="numba"),
        error=InputError,
        match="engine='numba'",
    ),
    Case(
        "api-duration-nan",
        call=lambda w: _sim(duration=float("nan")),
        error=InputError,
        match="duration",
    ),
    Case("api-substeps-zero", call=lambda w: _sim(substeps=0), error=InputError, match="substeps"),
    Case(
        "api-dt-mismatch",
        call=lambda w: _sim(dt=2e-3),
        error=InputError,
        match="has dt=0.001 s but the simulation samples every dt=0.002 s",
    ),
    Case(
        "api-q0-wrong-length",
        call=lambda w: _sim(q0=[0.0]),
        error=InputError,
        match="q0: expected 2 finite values",
    ),
    Case(
        "api-v0-nan",
        call=lambda w: _sim(v0=[np.nan, 0.0]),
        error=InputError,
        match="v0: expected 2 finite values",
    ),
    Case(
        "api-unknown-controller",
        call=lambda w: fsmc_pin.make_controller("lqr", _robot()),
        error=ControllerError,
        match="unknown controller 'lqr'",
    ),
    Case(
        "api-unknown-parameter",
        call=lambda w: fsmc_pin.make_controller("pd", _robot(), kp=1, kd=1, ki=1),
        error=InputError.__mro__[1],
        match="controller 'pd': unknown parameter 'ki'",
    ),
    Case(
        "api-compiled-engine-without-kernel",
        call=lambda w: _sim(
            fsmc_pin.make_controller(f"{w}/ctrl.py:Raises", _robot()), engine="compiled"
        ),
        setup=_plugin,
        error=InputError,
        match="has no law",
    ),
    Case(
        "api-broken-kernel-named",
        call=lambda w: _sim(fsmc_pin.make_controller(f"{w}/ctrl.py:NanParams", _robot())),
        setup=_plugin,
        error=KernelError,
        match="controller 'nan_params'",
    ),
]
