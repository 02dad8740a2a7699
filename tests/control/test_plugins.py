"""Controllers from outside the library: by path, module:Class and entry point, compiled.

The plugin of these tests is written to a temporary file, as a user would
write one, against the public API only; its kernel is model-based (it asks
the engine for the nominal gravity) and keeps a state, so that the whole
kernel protocol is exercised. References: the Python engine (the controller's
own ``_compute``) for the compiled runs, the closed form of the law for the
Python engine.
"""

import json
import os
import subprocess
import sys
import textwrap
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

import fsmc_pin
from fsmc_pin.cli import main
from fsmc_pin.control import (
    AdaptiveFSMC,
    available_controllers,
    make_controller,
    resolve_controller,
)
from fsmc_pin.control.kernel import kernel_status
from fsmc_pin.errors import ControllerError, GainError, KernelError, ScenarioError
from fsmc_pin.sim.result import Result
from fsmc_pin.studies.scenarios import load_scenario
from tests.support.paths import ROOT

EXAMPLE = ROOT / "examples" / "own_controller"

PLUGIN = '''
"""A user's controller: PD plus the nominal gravity, and an integral of E kept as state."""
import numpy as np

from fsmc_pin.control import Controller, as_gain, control_law

SCALE = {scale}


@control_law
def law(q, v, qd, vd, G, kp, kd, tau, integral, e):
    for i in range(q.size):
        e[i] = qd[i] - q[i]
        integral[i] += e[i] * 0.001
        tau[i] = SCALE * (kp[i] * e[i] + kd[i] * (vd[i] - v[i])) + G[i]


class MyPD(Controller):
    """PD plus nominal gravity, scaled by SCALE.

    Parameters
    ----------
    robot : Robot
        The nominal model.
    kp : float
        Gain [N m/rad].
    kd : float
        Gain [N m s/rad].
    dt : float
        Sample time [s].
    """

    name = "my_pd"
    model_based = True
    signal_names = ("e",)
    state_names = ("integral",)
    law = law

    def __init__(self, robot, kp=55.0, kd=22.0, dt=1e-3):
        super().__init__(robot, dt)
        self.robot = robot
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")
        self.reset()

    def reset(self):
        super().reset()
        self.integral = np.zeros(self.n)
'''

BROKEN = """
from fsmc_pin.control import Controller, control_law
import numpy as np


@control_law
def bad_law(q, tau):
    tau[0] = "not a number"


class Broken(Controller):
    name = "broken"
    law = bad_law
"""


def _scenario_text(controllers: str, duration: float = 2.0) -> str:
    text = (files("fsmc_pin.studies.scenarios") / "paper_two_link.toml").read_text()
    head = text[: text.index("# Controllers.")]
    head = head.replace('name = "paper_two_link"', 'name = "plugin_test"')
    head = head.replace("duration = 20.0", f"duration = {duration}")
    return head + textwrap.dedent(controllers)


@pytest.fixture
def plugin_dir(tmp_path):
    (tmp_path / "my_pd.py").write_text(PLUGIN.format(scale=1.0))
    (tmp_path / "scenario.toml").write_text(
        _scenario_text(
            """
            [controllers.mine]
            controller = "my_pd.py:MyPD"
            kp = 55.0
            kd = 22.0

            [controllers.pd]
            kp = 55.0
            kd = 22.0
            """
        )
    )
    return tmp_path


@pytest.mark.slow
def test_plugin_by_path_compiled_equals_python_engine(plugin_dir):
    sc = load_scenario(plugin_dir / "scenario.toml")
    comp = sc.run("mine")
    py = sc.run("mine", engine="python")
    assert comp.metadata["simulate"]["engine"] == "compiled"
    assert py.metadata["simulate"]["engine"] == "python"
    for name in ("q", "v", "tau", "tau_cmd"):
        a, b = getattr(py, name), getattr(comp, name)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * max(1.0, np.abs(a).max()))
    np.testing.assert_allclose(comp.signals["e"], py.signals["e"], rtol=0, atol=1e-9)
    # The law itself, from the recorded states (closed form, nominal gravity).
    nominal = sc.nominal_robot()
    k = 700
    g = nominal.gravity(nominal.configuration(py.q[k]))
    expect = 55.0 * (py.qd[k] - py.q[k]) + 22.0 * (py.vd[k] - py.v[k]) + g
    np.testing.assert_allclose(py.tau_cmd[k], expect, rtol=1e-12)


def test_plugin_state_is_written_back(plugin_dir):
    sc = load_scenario(plugin_dir / "scenario.toml")
    from fsmc_pin.sim.simulate import simulate

    states = {}
    for engine in ("compiled", "python"):
        c = sc.make_controller("mine")
        nominal = sc.nominal_robot()
        simulate(sc.plant(nominal), c, sc.make_reference(), 0.5, engine=engine)
        states[engine] = c.get_state()["integral"]
    assert np.all(states["python"] != 0)
    np.testing.assert_allclose(states["compiled"], states["python"], rtol=1e-12)


@pytest.mark.slow
def test_plugin_in_run_sweep_and_view(plugin_dir, capsys, monkeypatch):
    monkeypatch.chdir(plugin_dir)
    out = plugin_dir / "out"
    argv = ["run", "scenario.toml", "--json", "--out", str(out), "--duration", "0.5"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    mine = summary["controllers"]["mine"]
    assert mine["engine"] == "compiled" and mine["wall_time_s"] > 0
    assert Result.load(out / "plugin_test_mine.npz").metadata["controller"]["name"] == "my_pd"
    # sweep with 2 workers: the workers load the plugin themselves.
    argv = ["sweep", "scenario.toml", "--samples", "4", "--workers", "2", "--out", "sw"]
    assert main(argv + ["--duration", "0.3", "--controller", "mine"]) == 0
    capsys.readouterr()
    lines = (plugin_dir / "sw" / "samples.jsonl").read_text().splitlines()
    records = [json.loads(x) for x in lines]
    assert sorted(r["index"] for r in records) == [0, 1, 2, 3]
    assert all(not r["runs"]["mine"]["diverged"] for r in records)
    # view --html
    argv = ["view", "scenario.toml", "--controller", "mine", "--duration", "0.3"]
    assert main(argv + ["--html", "v.html"]) == 0
    assert (plugin_dir / "v.html").stat().st_size > 10_000


def test_spec_on_the_command_line_runs_with_defaults(plugin_dir, capsys, monkeypatch):
    monkeypatch.chdir(plugin_dir)
    argv = ["run", "paper_two_link", "--controller", "my_pd.py:MyPD", "--duration", "0.2"]
    assert main(argv + ["--json", "--out", "o"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["controllers"]["my_pd"]["engine"] == "compiled"


def test_module_class_spec(plugin_dir, monkeypatch, two_link_robot):
    monkeypatch.syspath_prepend(str(plugin_dir))
    info = resolve_controller("my_pd:MyPD")
    assert info.origin == "module" and info.cls.__name__ == "MyPD"
    robot = two_link_robot
    c = make_controller("my_pd:MyPD", robot, kp=10.0)
    assert c.kp.tolist() == [10.0, 10.0]


def test_errors_name_the_label_and_parameter(plugin_dir, two_link_robot):
    robot = two_link_robot
    spec = f"{plugin_dir / 'my_pd.py'}:MyPD"
    with pytest.raises(GainError, match=r"controller 'mine': unknown parameter 'kq'"):
        make_controller(spec, robot, label="mine", kq=1.0)
    with pytest.raises(GainError, match=r"controller 'fsmc': missing parameter 'k'") as exc:
        make_controller("fsmc", robot, kp=1.0, kd=1.0)
    assert "_FuzzySliding" not in str(exc.value)
    with pytest.raises(GainError, match=r"unknown parameter 's_sup_scale'"):
        make_controller("fuzzy_smc", robot, kp=1.0, kd=1.0, kr=1.0, s_sup_scale=1.0)
    with pytest.raises(ControllerError, match="has no attribute 'Nope'"):
        resolve_controller(f"{plugin_dir / 'my_pd.py'}:Nope")
    with pytest.raises(ControllerError, match="does not exist"):
        resolve_controller("missing.py:X", base_dir=plugin_dir)
    with pytest.raises(ControllerError, match="not a subclass"):
        resolve_controller("numpy:ndarray")
    (plugin_dir / "s2.toml").write_text(
        _scenario_text('[controllers.x]\ncontroller = "my_pd.py:MyPD"\nkq = 1.0\n')
    )
    with pytest.raises(ScenarioError, match=r"controllers\.x\.kq.*my_pd\.py:MyPD"):
        load_scenario(plugin_dir / "s2.toml")


def test_broken_kernel_is_a_clear_error(tmp_path, capsys, monkeypatch, two_link_robot):
    (tmp_path / "broken.py").write_text(BROKEN)
    monkeypatch.chdir(tmp_path)
    argv = ["run", "paper_two_link", "--controller", "broken.py:Broken", "--duration", "0.1"]
    assert main(argv + ["--out", "o"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "controller 'broken'" in err and "bad_law" in err and "does not compile" in err
    robot = two_link_robot
    ctrl = make_controller("broken.py:Broken", robot, base_dir=tmp_path)
    ref = load_scenario("paper_two_link").make_reference()
    for engine in ("python", "compiled"):  # one law, both engines: the same refusal
        with pytest.raises(KernelError, match="controller .broken.*bad_law.*broken.py:8"):
            fsmc_pin.simulate(robot, ctrl, ref, 0.01, engine=engine)


def test_controllers_json_lists_builtins_and_plugins(plugin_dir, capsys, monkeypatch, tmp_path):
    # A new cache folder: no law has compiled there, so none is listed as compiled.
    monkeypatch.setenv("FSMC_PIN_CACHE_DIR", str(tmp_path / "cache"))
    spec = f"{plugin_dir / 'my_pd.py'}:MyPD"
    assert main(["controllers", "--json", spec]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    for name in ("fsmc", "fuzzy_smc", "smc", "smc_bl", "pd", "pd_gravity", "ctc"):
        assert rows[name]["origin"] == "built-in" and rows[name]["compiled"] is None
        assert "not been compiled yet" in rows[name]["compiled_why_not"]
    assert rows["smc"]["model_based"] is True and rows["fsmc"]["model_based"] is False
    mine = rows[spec]
    assert mine["origin"] == "path" and mine["compiled"] is None and mine["model_based"]
    # --compile with a SPEC compiles that one only; then it (and only it) is "compiled".
    assert main(["controllers", "--json", "--compile", spec]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows[spec]["compiled"] is True and rows["pd"]["compiled"] is None
    # An edited law has no record: not compiled yet, until it compiles again.
    file = plugin_dir / "my_pd.py"
    file.write_text(file.read_text() + "\n# edited\n")
    assert main(["controllers", "--json", spec]) == 0
    assert {r["name"]: r for r in json.loads(capsys.readouterr().out)}[spec]["compiled"] is None
    params = {p["name"]: p for p in mine["parameters"]}
    assert params["kp"] == {"name": "kp", "required": False, "default": 55.0, "unit": "N m/rad"}
    fsmc = {p["name"]: p for p in rows["fsmc"]["parameters"]}
    assert fsmc["k"]["required"] and fsmc["k"]["unit"] == "N m or N"
    assert all(r["doc"] for r in rows.values())


def _installed_example() -> bool:
    return any(i.name == "terminal_smc" for i in available_controllers())


def test_entry_point_plugin_found_by_short_name(capsys, tmp_path):
    if not _installed_example():
        if os.environ.get("CI"):
            pytest.fail("CI installs examples/own_controller: the entry point is missing")
        pytest.skip("pip install ./examples/own_controller to run this test")
    info = resolve_controller("terminal_smc")
    assert info.origin == "entry point" and info.cls.__name__ == "TerminalSMC"
    assert main(["controllers", "--json", "--compile", "terminal_smc"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["terminal_smc"]["origin"] == "entry point"
    assert rows["terminal_smc"]["compiled"] is True
    argv = ["run", "paper_two_link", "--controller", "terminal_smc", "--duration", "0.5"]
    assert main(argv + ["--json", "--out", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["controllers"]["terminal_smc"]["engine"] == "compiled"


def test_example_terminal_smc_beats_the_pd_on_paper_two_link():
    sc = load_scenario(EXAMPLE / "scenario.toml")
    tsmc, pd = sc.run("terminal_smc"), sc.run("pd")
    assert tsmc.metadata["simulate"]["engine"] == "compiled"
    iae_t, iae_pd = tsmc.metrics()["iae"], pd.metrics()["iae"]
    assert all(a < b for a, b in zip(iae_t, iae_pd)), (iae_t, iae_pd)
    py = sc.run("terminal_smc", engine="python", duration=2.0)
    comp = sc.run("terminal_smc", duration=2.0)
    np.testing.assert_allclose(comp.q, py.q, rtol=0, atol=1e-9)


def test_subclasses_of_builtins(two_link_robot):
    robot = two_link_robot

    class Defaults(AdaptiveFSMC):  # changes the defaults, not the law: compiled
        def __init__(self, robot, dt=1e-3):
            super().__init__(robot, 55.0, 22.0, 50.0, dt)

    class NewLaw(AdaptiveFSMC):  # changes the law only: must not run the old kernel
        def _compute(self, t, q, v, qd, vd, ad):
            return 2.0 * super()._compute(t, q, v, qd, vd, ad)

    assert kernel_status(Defaults) == (True, None)
    ok, why = kernel_status(NewLaw)
    assert not ok and "overrides _compute" in why
    ref = load_scenario("paper_two_link").make_reference()
    r = fsmc_pin.simulate(robot, Defaults(robot), ref, 0.2)
    assert r.metadata["simulate"]["engine"] == "compiled"
    r = fsmc_pin.simulate(robot, NewLaw(robot, 55.0, 22.0, 50.0), ref, 0.2)
    assert r.metadata["simulate"]["engine"] == "python"
    assert "overrides _compute" in r.metadata["simulate"]["engine_fallback"]


RUN = """
import json, sys
import fsmc_pin
from fsmc_pin.sim.compiled import loop
from fsmc_pin.studies.scenarios import load_scenario
sc = load_scenario(sys.argv[1])
r = sc.run("mine", duration=0.2)
fn = loop._LOOP
print(json.dumps({
    "engine": r.metadata["simulate"]["engine"],
    "tau": r.tau_cmd[50].tolist(),
    "loop_hits": sum(fn.stats.cache_hits.values()),
    "loop_misses": sum(fn.stats.cache_misses.values()),
}))
"""


def _fresh_process(scenario: Path) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", RUN, str(scenario)], capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.subprocess
def test_edited_kernel_never_runs_stale_and_the_loop_is_cached(plugin_dir):
    scenario = plugin_dir / "scenario.toml"
    first = _fresh_process(scenario)
    again = _fresh_process(scenario)
    assert first["engine"] == again["engine"] == "compiled"
    assert again["tau"] == first["tau"]
    # The closed loop is loaded from numba's disk cache in a new process.
    assert again["loop_hits"] >= 1 and again["loop_misses"] == 0
    # The user edits the kernel's file: the next process runs the new code.
    (plugin_dir / "my_pd.py").write_text(PLUGIN.format(scale=2.0))
    edited = _fresh_process(scenario)
    sc = load_scenario(scenario)
    py = sc.run("mine", duration=0.2, engine="python")
    np.testing.assert_allclose(edited["tau"], py.tau_cmd[50], rtol=1e-9)
    assert not np.allclose(edited["tau"], first["tau"])


HELPER = """
import numba

@numba.njit(cache=True)
def gain(x):
    return {factor} * x
"""

USES_HELPER = """
import helper
from fsmc_pin.control import Controller, control_law


@control_law(sources=[helper])
def law(q, qd, tau):
    for i in range(q.size):
        tau[i] = helper.gain(qd[i] - q[i])


class Mine(Controller):
    name = "mine"
    law = law
"""

RUN_HELPER = """
import json, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import fsmc_pin
from fsmc_pin.control import make_controller
robot = fsmc_pin.load_robot("two_link_payload")
c = make_controller("uses_helper.py:Mine", robot, base_dir=sys.argv[1])
ref = lambda t: (np.ones(2), np.zeros(2), np.zeros(2))
r = fsmc_pin.simulate(robot, c, ref, 0.01, check_reference=False)
print(json.dumps(r.tau_cmd[0].tolist()))
"""


@pytest.mark.slow
@pytest.mark.subprocess
def test_an_edited_helper_file_listed_in_sources_recompiles_the_step(tmp_path):
    (tmp_path / "helper.py").write_text(HELPER.format(factor=3.0))
    (tmp_path / "uses_helper.py").write_text(USES_HELPER)

    def run():
        out = subprocess.run(
            [sys.executable, "-c", RUN_HELPER, str(tmp_path)],
            capture_output=True,
            text=True,
            check=True,
        )
        return json.loads(out.stdout.strip().splitlines()[-1])

    assert run() == [3.0, 3.0]
    (tmp_path / "helper.py").write_text(HELPER.format(factor=5.0))
    assert run() == [5.0, 5.0]


@pytest.mark.slow
def test_example_scenario_runs_in_sweep_and_view(tmp_path, capsys):
    scen = str(EXAMPLE / "scenario.toml")
    argv = ["sweep", scen, "--samples", "2", "--workers", "2", "--duration", "0.2"]
    assert main(argv + ["--out", str(tmp_path / "sw")]) == 0
    summary = json.loads((tmp_path / "sw" / "summary.json").read_text())
    assert "terminal_smc" in json.dumps(summary)
    argv = ["view", scen, "--controller", "terminal_smc", "--duration", "0.2"]
    assert main(argv + ["--html", str(tmp_path / "t.html")]) == 0
    assert (tmp_path / "t.html").stat().st_size > 10_000


# -- fingerprints of plugin controllers (a sweep resumed after an edit is refused) --

MODULE_PLUGIN = '''
"""A PD without a kernel (the Python engine runs it: no compilation in these tests)."""
from fsmc_pin.control import Controller, as_gain

SCALE = {scale}


class ModPD(Controller):
    """A scaled PD.

    Parameters
    ----------
    robot : Robot
        The joint count.
    kp : float
        Gain [N m/rad].
    kd : float
        Gain [N m s/rad].
    dt : float
        Sample time [s].
    """

    name = "mod_pd"

    def __init__(self, robot, kp=55.0, kd=22.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")

    def _compute(self, t, q, v, qd, vd, ad):
        return SCALE * (self.kp * (qd - q) + self.kd * (vd - v))
'''


@pytest.fixture
def module_plugin(tmp_path, monkeypatch):
    """``fp_module_plugin:ModPD`` importable from a folder on sys.path, forgotten afterwards."""
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "fp_module_plugin.py").write_text(MODULE_PLUGIN.format(scale=1.0))
    (tmp_path / "scenario.toml").write_text(
        _scenario_text("[controllers.pd]\nkp = 55.0\nkd = 22.0\n", duration=0.1)
    )
    monkeypatch.syspath_prepend(str(folder))
    yield folder
    sys.modules.pop("fp_module_plugin", None)


@pytest.mark.slow
def test_an_edited_module_plugin_is_refused_on_resume(module_plugin, tmp_path, capsys):
    from fsmc_pin.errors import InputError
    from fsmc_pin.studies.sweep import resolve_params, run_sweep

    scen, out, spec = str(tmp_path / "scenario.toml"), tmp_path / "out", "fp_module_plugin:ModPD"
    params = resolve_params(scen, samples=2, controllers=[spec])
    entry = params["inputs"]["controller_files"]["mod_pd"]
    assert entry["origin"] == "module" and entry["file"] == "fp_module_plugin.py"
    assert set(entry["files"]) == {"fp_module_plugin.py"} and "distribution" not in entry
    run_sweep(params, out, workers=1, progress=False)
    assert resolve_params(scen, samples=2, controllers=[spec]) == params  # resumes as is
    # The module stays imported (Python caches it): the fingerprint is the file on disk.
    (module_plugin / "fp_module_plugin.py").write_text(MODULE_PLUGIN.format(scale=2.0))
    changed = resolve_params(scen, samples=2, controllers=[spec])
    with pytest.raises(InputError) as err:
        run_sweep(changed, out, workers=1, progress=False)
    msg = str(err.value)
    assert "the file of controller 'mod_pd' (fp_module_plugin.py) changed" in msg, msg
    assert "scenario" not in msg.split("(")[1], msg
    # The command line refuses it in one line, exit status 2.
    capsys.readouterr()
    argv = ["sweep", scen, "-n", "2", "-c", spec, "--workers", "1", "--out", str(out)]
    assert main(argv) == 2
    err_lines = capsys.readouterr().err.strip().splitlines()
    assert len(err_lines) == 1 and err_lines[0].startswith("fsmc-pin sweep: error:"), err_lines
    assert "controller 'mod_pd' (fp_module_plugin.py) changed" in err_lines[0]


def test_the_entry_point_plugin_s_fingerprint_has_its_file_and_version():
    import hashlib
    import importlib.metadata
    import inspect

    from fsmc_pin.studies.sweep import controller_fingerprint

    if not _installed_example():
        if os.environ.get("CI"):
            pytest.fail("CI installs examples/own_controller: the entry point is missing")
        pytest.skip("pip install ./examples/own_controller to run this test")
    info = resolve_controller("terminal_smc")
    fp = controller_fingerprint(info)
    source = Path(inspect.getsourcefile(info.cls))
    assert fp["origin"] == "entry point" and fp["file"] == source.name == "terminal_smc.py"
    assert fp["files"] == {"terminal_smc.py": hashlib.sha256(source.read_bytes()).hexdigest()}
    assert fp["distribution"] == "fsmc-pin-terminal-smc"
    assert fp["version"] == importlib.metadata.version("fsmc-pin-terminal-smc")
    # Built-ins are not plugins, whichever way they are named: their code is fingerprinted.
    builtin = controller_fingerprint(resolve_controller("fsmc"))
    assert builtin["origin"] == "built-in" and builtin["file"] == "fsmc.py"
    assert controller_fingerprint(resolve_controller("fsmc_pin.control:AdaptiveFSMC")) == builtin


PACKAGE_INIT = "from .law import PkgPD\n"
PACKAGE_LAW = """
import numpy as np

from fsmc_pin.control import Controller
from fp_pkg_plugin.gains import SCALE
from . import unused_sibling  # noqa: F401


class PkgPD(Controller):
    name = "pkg_pd"

    def _compute(self, t, q, v, qd, vd, ad):
        return SCALE * (qd - q)
"""


@pytest.mark.slow
def test_a_package_plugin_is_fingerprinted_by_the_files_it_imports(tmp_path, monkeypatch):
    from fsmc_pin.studies.sweep import controller_changes, controller_fingerprint

    pkg = tmp_path / "fp_pkg_plugin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(PACKAGE_INIT)
    (pkg / "law.py").write_text(PACKAGE_LAW)
    (pkg / "gains.py").write_text("SCALE = 1.0\n")
    (pkg / "unused_sibling.py").write_text("")
    (pkg / "not_imported.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        info = resolve_controller("fp_pkg_plugin:PkgPD")
        first = controller_fingerprint(info)
        assert first["origin"] == "module" and first["file"] == "law.py"
        expect = {"__init__.py", "law.py", "gains.py", "unused_sibling.py"}
        assert set(first["files"]) == {f"fp_pkg_plugin/{n}" for n in expect}
        (pkg / "not_imported.py").write_text("X = 1\n")
        assert controller_fingerprint(info) == first
        (pkg / "gains.py").write_text("SCALE = 2.0\n")
        second = controller_fingerprint(info)
        assert controller_changes("p", first, second) == [
            "the file of controller 'p' (gains.py) changed"
        ]
    finally:
        for name in [m for m in sys.modules if m.split(".")[0] == "fp_pkg_plugin"]:
            del sys.modules[name]


def test_a_file_plugin_is_fingerprinted_with_the_helper_beside_it(tmp_path, monkeypatch):
    from fsmc_pin.studies.sweep import controller_fingerprint

    (tmp_path / "helper.py").write_text(HELPER.format(factor=3.0))
    (tmp_path / "uses_helper.py").write_text(USES_HELPER)
    monkeypatch.syspath_prepend(str(tmp_path))  # where `import helper` finds it
    monkeypatch.delitem(sys.modules, "helper", raising=False)
    try:
        info = resolve_controller("uses_helper.py:Mine", base_dir=tmp_path)
        fp = controller_fingerprint(info)
    finally:
        sys.modules.pop("helper", None)
    assert fp["origin"] == "path" and set(fp["files"]) == {"uses_helper.py", "helper.py"}
    assert "distribution" not in fp


def test_each_change_of_a_plugin_fingerprint_is_named_in_one_phrase():
    from fsmc_pin.studies.sweep import controller_changes

    old = {"origin": "entry point", "file": "t.py", "files": {"t.py": "a", "u.py": "b"}}
    old |= {"distribution": "fsmc-pin-x", "version": "0.1.0"}
    assert controller_changes("x", old, dict(old)) == []
    assert controller_changes("x", old, old | {"version": "0.2.0"}) == [
        "the version of controller 'x' (distribution fsmc-pin-x) changed (0.1.0 in DIR, 0.2.0 now)"
    ]
    both = old | {"files": {"t.py": "c", "u.py": "d"}}
    assert controller_changes("x", old, both) == [
        "the files of controller 'x' (t.py, u.py) changed"
    ]
    assert controller_changes("x", old, old | {"origin": "module"}) == [
        "the origin of controller 'x' (t.py) changed (entry point in DIR, module now)"
    ]
    assert controller_changes("x", {"file": "t.py", "sha256": "a"}, old) == [
        "controller 'x' (t.py) was fingerprinted by an older fsmc-pin"
    ]
    assert controller_changes("x", None, old) == ["controller 'x' is a plugin (t.py)"]


def test_a_built_in_is_fingerprinted_by_the_code_of_its_law(tmp_path):
    from fsmc_pin.studies.sweep import builtin_fingerprint, controller_changes, inputs

    fp = builtin_fingerprint(resolve_controller("fsmc").cls)
    # the class's module, its (lazily imported) kernel and the fuzzy engine it calls,
    # the protocol; not the gain rule (its values are the sweep's parameters)
    assert {"fsmc.py", "fsmc_kernel.py", "fuzzy_kernel.py", "kernel.py", "base.py"} <= set(
        fp["files"]
    )
    assert "gain_rule.py" not in fp["files"] and "smc.py" not in fp["files"]
    assert builtin_fingerprint(resolve_controller("tdc").cls)["files"].keys() >= {"tdc.py"}
    assert builtin_fingerprint(int) is None
    # The digest is of the code: a docstring or a comment edited leaves it, code does not.
    mod = tmp_path / "m.py"
    mod.write_text('"""Doc."""\n\ndef f(x):\n    """Doc."""\n    return 2 * x\n')
    first = inputs.code_digest(mod)
    mod.write_text('"""Other doc."""\n\n\ndef f(x):  # a comment\n    return 2 * x\n')
    assert inputs.code_digest(mod) == first
    mod.write_text('"""Doc."""\n\ndef f(x):\n    return 3 * x\n')
    assert inputs.code_digest(mod) != first
    # A sweep run before built-ins were fingerprinted, or with another law, is named.
    assert controller_changes("tdc", None, fp) == [
        "controller 'tdc' (fsmc.py) was run by an older fsmc-pin, which did not fingerprint "
        "its built-in controllers"
    ]
    other = fp | {"files": fp["files"] | {"fsmc_kernel.py": "x"}}
    assert controller_changes("fsmc", fp, other) == [
        "the file of controller 'fsmc' (fsmc_kernel.py) changed"
    ]
