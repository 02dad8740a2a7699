"""A controller plugin's own code failing: a refusal naming its file and line, never a bug.

Each plugin is written to a temporary folder, as a user would, and run by
the real command line (``python -m fsmc_pin.cli``, a process of its own, so
that its exit status is the one a shell sees). Every failure must end with
status 2 and exactly one line on stderr naming the controller, the plugin's
file and the line at fault: an exception at import, in ``__init__``, in
``params()`` or during the run, a ``sys.exit`` anywhere, an ``__init__``
that skips ``super().__init__``, a ``params()`` that is not JSON. Only an
exception whose innermost frame is fsmc_pin's own is "a bug in fsmc-pin".
"""

import os
import subprocess
import sys
import textwrap

import pytest

from fsmc_pin import cli, errors, load_robot, simulate, suggest_gains
from fsmc_pin.cli import EXIT_CODES
from fsmc_pin.control import Controller
from fsmc_pin.control.registry import checked_params, resolve_controller
from fsmc_pin.errors import ControllerError, PluginError, plugin_fault
from fsmc_pin.sim.trajectories import paper_two_link_reference
from tests.support.paths import ROOT
from tests.support.two_link_scenario import two_link_scenario

HEAD = """\
import sys

import numpy as np

from fsmc_pin.control import Controller

"""

#: A plugin's class body: (test id, code, what the one line says after "(mine.py:LINE)").
#: ``# <-`` marks the line the message must name.
CASES = [
    (
        "exception-at-import",
        """
        TABLE = {"kp": 1.0}["kd"]  # <-


        class Mine(Controller):
            pass
        """,
        "controller 'mine.py:Mine' (mine.py:{line}): cannot be imported: KeyError: 'kd'",
    ),
    (
        "exception-in-init",
        """
        class Mine(Controller):
            name = "mine"

            def __init__(self, robot, dt=1e-3):
                super().__init__(robot, dt)
                self.k = 1 / 0  # <-

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(self.n)
        """,
        "controller 'mine' (mine.py:{line}): ZeroDivisionError: division by zero",
    ),
    (
        "exception-in-reset",  # called by the simulator, outside any of the registry's checks
        """
        class Mine(Controller):
            name = "mine"

            def reset(self):
                super().reset()
                self.memory = {}["memory"]  # <-

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(self.n)
        """,
        "controller 'mine' (mine.py:{line}): KeyError: 'memory'",
    ),
    (
        "exit-at-import",
        """
        sys.exit(0)  # <-
        """,
        "controller 'mine.py:Mine' (mine.py:{line}) called sys.exit(0)",
    ),
    (
        "exit-in-init",
        """
        class Mine(Controller):
            name = "mine"

            def __init__(self, robot, dt=1e-3):
                super().__init__(robot, dt)
                sys.exit(0)  # <-

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(self.n)
        """,
        "controller 'mine' (mine.py:{line}) called sys.exit(0)",
    ),
    (
        "no-super-init",
        """
        class Mine(Controller):
            name = "mine"

            def __init__(self, robot, dt=1e-3):  # <-
                self.robot = robot

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(2)
        """,
        "controller 'mine' (mine.py:{line}): __init__ did not call super().__init__(robot, dt)",
    ),
    (
        "params-not-json",
        """
        class Mine(Controller):
            name = "mine"

            def params(self):  # <-
                return {"dt": self.dt, "kp": np.ones(self.n)}

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(self.n)
        """,
        "controller 'mine' (mine.py:{line}): params() gives 'kp' as ndarray, which is not JSON",
    ),
    (
        "params-not-a-dict",
        """
        class Mine(Controller):
            name = "mine"

            def params(self):  # <-
                return [self.dt]

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(self.n)
        """,
        "controller 'mine' (mine.py:{line}): params() returned list, not a dict",
    ),
    (
        "params-raises",
        """
        class Mine(Controller):
            name = "mine"

            def params(self):
                return {"dt": self.dt, "kp": self.kp}  # <-

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(self.n)
        """,
        "controller 'mine' (mine.py:{line}): params(): AttributeError: ",
    ),
]


EXIT_IN_COMPUTE = """
class Mine(Controller):
    name = "mine"

    def _compute(self, t, q, v, qd, vd, ad):
        if t > 0.005:
            sys.exit(0)  # <-
        return np.zeros(self.n)
"""


def _names_the_exit(line: str, at: int, label: str = "mine") -> bool:
    """Whether ``line`` refuses mine.py's sys.exit(0) at line ``at`` during the run.

    In the words of every other plugin's ``sys.exit`` (``called sys.exit(0)``),
    whichever part of fsmc_pin caught it; the Python engine adds the time.
    """
    return f"controller '{label}' (mine.py:{at}) called sys.exit(0)" in line


def _plugin(folder, body: str) -> int:
    """Write mine.py (HEAD + body); the line marked ``# <-``."""
    text = HEAD + textwrap.dedent(body).lstrip("\n")
    (folder / "mine.py").write_text(text)
    return next(i for i, line in enumerate(text.splitlines(), 1) if line.endswith("# <-"))


def _cli(folder, *argv):
    """Run ``fsmc-pin ARGV`` in ``folder``: (status, the non-blank lines of stderr)."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.run(
        [sys.executable, "-m", "fsmc_pin.cli", *argv],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    return proc.returncode, [ln for ln in proc.stderr.splitlines() if ln.strip()]


def _run(folder, spec="mine.py:Mine", *extra):
    return _cli(
        folder,
        *extra,
        "run",
        "paper_two_link",
        "--controller",
        spec,
        "--duration",
        "0.02",
        "--out",
        "out",
    )


@pytest.mark.slow
@pytest.mark.parametrize("body, expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_plugin_s_failure_is_one_line_naming_its_file_and_line(tmp_path, body, expected):
    line = _plugin(tmp_path, body)
    code, err = _run(tmp_path)
    assert code == 2, err
    assert len(err) == 1, err
    assert err[0].startswith("fsmc-pin run: error: "), err
    assert expected.format(line=line) in err[0], err
    assert "bug in fsmc-pin" not in err[0] and str(tmp_path) not in err[0]
    assert not (tmp_path / "out").exists()  # no results, as after any refusal


def test_an_exception_in_compute_stays_a_refusal_naming_the_controller(tmp_path):
    _plugin(
        tmp_path,
        """
        class Mine(Controller):
            name = "mine"

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(self.n) / 0 if t > 0.005 else np.zeros(self.n)  # <-

        class Worse(Mine):
            def _compute(self, t, q, v, qd, vd, ad):
                return 1 / 0
        """,
    )
    code, err = _run(tmp_path, "mine.py:Worse")
    assert code == 2 and len(err) == 1, err
    assert "controller 'mine' failed at t=0 s: ZeroDivisionError: division by zero" in err[0]


def test_a_plugin_in_a_subfolder_is_named_relative_to_the_working_directory(tmp_path):
    (tmp_path / "plugins").mkdir()
    line = _plugin(tmp_path / "plugins", CASES[1][1])
    code, err = _run(tmp_path, "plugins/mine.py:Mine")
    assert code == 2 and len(err) == 1, err
    assert f"(plugins/mine.py:{line}): ZeroDivisionError" in err[0]


def _package(folder, ctrl: str, helper: str) -> int:
    """Write the package mypkg (ctrl.py: HEAD + ctrl, helper.py); helper.py's marked line."""
    (folder / "mypkg").mkdir()
    (folder / "mypkg" / "__init__.py").write_text("")
    (folder / "mypkg" / "ctrl.py").write_text(HEAD + textwrap.dedent(ctrl).lstrip("\n"))
    text = textwrap.dedent(helper).lstrip("\n")
    (folder / "mypkg" / "helper.py").write_text(text)
    return next(i for i, line in enumerate(text.splitlines(), 1) if line.endswith("# <-"))


def test_a_module_plugin_s_failure_at_import_names_its_file(tmp_path):
    line = _package(tmp_path, "import mypkg.helper\n", "\nRATIO = 1 / 0  # <-\n")
    code, err = _run(tmp_path, "mypkg.ctrl:Mine")
    assert code == 2 and len(err) == 1, err
    assert (
        f"controller 'mypkg.ctrl:Mine' (mypkg/helper.py:{line}): module 'mypkg.ctrl' cannot be "
        "imported: ZeroDivisionError: division by zero" in err[0]
    ), err


def test_a_module_plugin_s_helper_failing_in_the_run_is_named(tmp_path):
    ctrl = """
    from mypkg import helper


    class Mine(Controller):
        name = "mine"

        def reset(self):
            super().reset()
            helper.check(self.n)

        def _compute(self, t, q, v, qd, vd, ad):
            return np.zeros(self.n)
    """
    helper = """
    def check(n):
        if n == 2:
            raise ValueError("two joints are not enough")  # <-
    """
    line = _package(tmp_path, ctrl, helper)
    code, err = _run(tmp_path, "mypkg.ctrl:Mine")
    assert code == 2 and len(err) == 1, err
    assert f"controller 'mine' (mypkg/helper.py:{line}): ValueError: two joints" in err[0], err


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("command", ["run", "sweep"])
def test_exit_in_compute_is_a_refusal_not_done(tmp_path, command):
    line = _plugin(tmp_path, EXIT_IN_COMPUTE)
    if command == "run":
        code, err = _run(tmp_path)
    else:  # in worker processes: the exception comes back to the parent
        code, err = _cli(tmp_path, "sweep", "paper_two_link", "-n", "2", "-j", "2",
                         "-c", "mine.py:Mine", "--duration", "0.02", "--out", "sw")  # fmt: skip
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"fsmc-pin {command}: error: "), err
    assert _names_the_exit(err[0], line), err
    assert not (tmp_path / "out").exists()


def test_exit_with_debug_shows_the_traceback_and_is_no_success(tmp_path):
    line = _plugin(tmp_path, EXIT_IN_COMPUTE)
    code, err = _run(tmp_path, "mine.py:Mine", "--debug")
    assert code not in (0, 3), err
    assert "Traceback (most recent call last):" in err, err
    assert f"(mine.py:{line}) called sys.exit(0) at t=" in err[-1], err


@pytest.mark.subprocess
def test_exit_in_a_gain_rule_is_a_refusal(tmp_path):
    line = _plugin(
        tmp_path,
        """
        class Mine(Controller):
            name = "mine"

            def __init__(self, robot, kp=1.0, dt=1e-3):
                super().__init__(robot, dt)
                self.kp = kp

            @classmethod
            def suggest_params(cls, scales):
                sys.exit(3)  # <-

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(self.n)
        """,
    )
    code, err = _cli(tmp_path, "gains", "two_link_payload", "-c", "mine.py:Mine")
    assert code == 2 and len(err) == 1, err
    assert f"controller 'mine.py:Mine' (mine.py:{line}) called sys.exit(3)" in err[0]


def test_ctrl_c_in_a_plugin_stays_an_interrupt(tmp_path):
    _plugin(
        tmp_path,
        """
        class Mine(Controller):
            def __init__(self, robot, dt=1e-3):
                raise KeyboardInterrupt  # <-
        """,
    )
    code, err = _run(tmp_path)
    assert code == 130 and err == ["fsmc-pin run: interrupted"], err


FAULTS = """\
from fsmc_pin.control import Controller
from fsmc_pin.errors import note_plugin_code


class Mine(Controller):
    pass


def raises():
    return {}["x"]  # line 10


def misuses_fsmc_pin():
    note_plugin_code("mine", 123)  # fsmc_pin raises the TypeError: its frame is innermost
"""


def _caught(fn):
    try:
        fn()
    except BaseException as exc:  # noqa: BLE001 - SystemExit too
        return exc
    raise AssertionError("did not raise")


def test_whose_code_raised(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "faults.py").write_text(FAULTS)
    module = sys.modules[resolve_controller("faults.py:Mine").cls.__module__]
    assert (
        plugin_fault(_caught(module.raises))
        == "controller 'faults.py:Mine' (faults.py:10): KeyError: 'x'"
    )
    assert plugin_fault(_caught(module.misuses_fsmc_pin)) is None  # fsmc_pin's: a bug
    assert plugin_fault(_caught(lambda: {}["y"])) is None  # no plugin on the way: not the user's
    assert plugin_fault(_caught(lambda: sys.exit(0))) is None


def test_checked_params_accepts_what_results_store():
    class Fine:
        name = "fine"

        def params(self):
            return {"dt": 0.001, "kp": [1.0, 2.0], "table": {"a": [None, True, "x"]}}

    class Nested(Fine):
        def params(self):
            return {"table": {"a": [1.0, {1, 2}]}}

    assert checked_params(Fine())["kp"] == [1.0, 2.0]
    with pytest.raises(PluginError, match=r"params\(\) gives 'table'\['a'\]\[1\] as set"):
        checked_params(Nested())


# -- the label a controller is given, a params() that fails when simulate records it,
# -- a gain rule's own bug, and the documents that say so.


def _labelled_scenario(folder, label: str = "custom") -> str:
    """scenario.toml in ``folder``: mine.py:Mine under ``[controllers.LABEL]``; its name."""
    controllers = f'[controllers.{label}]\ncontroller = "mine.py:Mine"\n'
    text = two_link_scenario(
        name="labelled", description="a plugin under a label", duration=0.02,
        controllers=controllers,
    )  # fmt: skip
    (folder / "scenario.toml").write_text(text)
    return "scenario.toml"


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("command", ["run", "sweep"])
def test_an_exit_in_the_run_names_the_scenario_s_label(tmp_path, command):
    line = _plugin(tmp_path, EXIT_IN_COMPUTE)  # its class's name is "mine"
    scenario = _labelled_scenario(tmp_path)
    if command == "run":
        code, err = _cli(tmp_path, "run", scenario, "--controller", "custom", "--out", "out")
    else:  # in worker processes, which are given no metadata: the plugin's noted label
        code, err = _cli(tmp_path, "sweep", scenario, "-n", "2", "-j", "2", "-c", "custom",
                         "--out", "sw")  # fmt: skip
    assert code == 2 and len(err) == 1, err
    assert _names_the_exit(err[0], line, "custom"), err
    assert "'mine'" not in err[0], err


@pytest.mark.subprocess
def test_an_exception_in_the_run_names_the_scenario_s_label(tmp_path):
    line = _plugin(
        tmp_path,
        """
        class Mine(Controller):
            name = "mine"

            def _compute(self, t, q, v, qd, vd, ad):
                return np.zeros(self.n) + {}["gain"]  # <-
        """,
    )
    code, err = _cli(tmp_path, "run", _labelled_scenario(tmp_path), "--out", "out")
    assert code == 2 and len(err) == 1, err
    assert f"controller 'custom' failed at t=0 s: KeyError: 'gain' (mine.py:{line})" in err[0], err


class _Unnoted(Controller):
    """A controller of no plugin file: its errors name the label given, else its name."""

    name = "unnoted"

    def _compute(self, t, q, v, qd, vd, ad):
        raise ValueError("no torque")


@pytest.mark.parametrize(
    "metadata, named", [(None, "unnoted"), ({"controller_label": "lab"}, "lab")]
)
def test_simulate_names_the_controller_by_its_label_when_given(metadata, named, two_link_robot):
    robot = two_link_robot
    ctrl = _Unnoted(load_robot("two_link_payload"))
    ref = paper_two_link_reference()
    with pytest.raises(
        ControllerError, match=rf"^controller '{named}' failed at t=0 s: ValueError"
    ):
        simulate(robot, ctrl, ref, 0.01, engine="python", metadata=metadata)


PARAMS_FAIL_AFTER_THE_RUN = """
class Mine(Controller):
    name = "mine"

    def __init__(self, robot, dt=1e-3):
        super().__init__(robot, dt)
        self.steps = 0

    def params(self):
        return {"dt": self.dt, "gain": 1.0 / (1 - bool(self.steps))}  # <-

    def _compute(self, t, q, v, qd, vd, ad):
        self.steps += 1
        return np.zeros(self.n)
"""


def test_a_params_that_fails_after_the_run_is_a_refusal_not_lost_gains(tmp_path):
    line = _plugin(tmp_path, PARAMS_FAIL_AFTER_THE_RUN)  # passes make_controller's check
    code, err = _run(tmp_path)
    assert code == 2 and len(err) == 1, err
    assert (
        f"controller 'mine' (mine.py:{line}): params(): ZeroDivisionError: float division by zero"
        in err[0]
    ), err
    assert not (tmp_path / "out").exists()


def test_simulate_refuses_a_params_that_is_not_json(tmp_path, monkeypatch, two_link_robot):
    monkeypatch.chdir(tmp_path)
    line = _plugin(tmp_path, CASES[6][1])  # params-not-json
    cls = resolve_controller("mine.py:Mine").cls
    robot = two_link_robot
    ctrl = cls(load_robot("two_link_payload"))  # built directly: no registry check before
    expected = rf"^controller 'lab' \(mine.py:{line}\): params\(\) gives 'kp' as ndarray"
    with pytest.raises(PluginError, match=expected):
        simulate(robot, ctrl, paper_two_link_reference(), 0.01, engine="python",
                 metadata={"controller_label": "lab"})  # fmt: skip


GAIN_RULE = """
class Mine(Controller):
    name = "mine"

    def __init__(self, robot, kp=1.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kp = kp

    @classmethod
    def suggest_params(cls, scales):
        {body}  # <-

    def _compute(self, t, q, v, qd, vd, ad):
        return np.zeros(self.n)
"""


@pytest.mark.subprocess
def test_an_exception_in_a_gain_rule_names_its_file_and_line(tmp_path):
    line = _plugin(tmp_path, GAIN_RULE.format(body='return {"kp": {}["kp"]}'))
    code, err = _cli(tmp_path, "gains", "two_link_payload", "-c", "mine.py:Mine")
    assert code == 2 and len(err) == 1, err
    assert (
        f"controller 'mine.py:Mine' (mine.py:{line}): suggest_params: KeyError: 'kp'" in err[0]
    ), err


def test_an_exit_in_a_gain_rule_is_a_plugin_error_in_python(tmp_path, monkeypatch, two_link_robot):
    monkeypatch.chdir(tmp_path)
    line = _plugin(tmp_path, GAIN_RULE.format(body="sys.exit(3)"))
    robot = two_link_robot
    with pytest.raises(PluginError, match=rf"\(mine.py:{line}\) called sys.exit\(3\)"):
        suggest_gains(robot, "mine.py:Mine", samples=10)


def _readme_row(status: int) -> str:
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        return next(line for line in f if line.startswith(f"| {status} |"))


def test_the_exit_statuses_are_documented_alike():
    checks = EXIT_CODES[1].partition("(")[2].rstrip(")").split(", ")  # fsmc-pin check, ...
    commands = [c.removeprefix("fsmc-pin ") for c in checks]
    assert commands == ["check", "check-controller"]
    for command in commands:
        assert f"`fsmc-pin {command}`" in _readme_row(1)
        assert f"``{command}``" in cli.__doc__
    assert "``check``\nonly" not in cli.__doc__ and "only" not in _readme_row(1)
    assert "`PluginError`" in _readme_row(2) and "PluginError" in cli.__doc__


def test_every_error_kind_and_exit_status_is_in_the_troubleshooting_page():
    with open(os.path.join(ROOT, "docs", "troubleshooting.md"), encoding="utf-8") as f:
        text = f.read()
    kinds = [n for n in errors.__all__ if isinstance(getattr(errors, n), type)]
    assert "PluginError" in kinds
    for name in kinds:
        assert f"`{name}`" in text, name
    for status in EXIT_CODES:
        assert f"| {status} |" in text, status
    assert "docs/troubleshooting.md" in open(os.path.join(ROOT, "README.md")).read()
