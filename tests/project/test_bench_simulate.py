"""benchmarks/bench_simulate.py --controller SPEC: any spec, put on a scenario as `run` puts it.

Only the choice of controller and gains is tested here (and the one-line
refusal of a bad spec); the benchmark itself takes minutes.
"""

import pytest

from fsmc_pin import suggest_gains
from fsmc_pin.studies.scenarios import load_scenario
from tests.support.paths import ROOT, load_script

BENCH = ROOT / "benchmarks" / "bench_simulate.py"

PLUGINS = '''
import numpy as np
from fsmc_pin.control import Controller


class Damper(Controller):
    """tau = kd E' (defaults, no gain rule)."""

    name = "damper"

    def __init__(self, robot, kd=5.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kd = kd

    def _compute(self, t, q, v, qd, vd, ad):
        return self.kd * (vd - v)


class Needs(Damper):
    """A required gain and no gain rule."""

    name = "needs"

    def __init__(self, robot, kd, dt=1e-3):
        super().__init__(robot, kd, dt)
'''


@pytest.fixture(scope="module")
def bench():
    return load_script(BENCH)


def _on(name, spec, bench):
    sc = load_scenario(name)
    nominal = sc.nominal_robot()
    label, source = bench.scenario_controller(sc, spec, nominal)
    sc.make_controller(label, nominal)  # it builds
    return sc, nominal, label, source


def test_a_label_of_the_scenario_keeps_the_scenario_gains(bench):
    sc, _, label, source = _on("ur5", "fsmc", bench)
    assert (label, source) == ("fsmc", "scenario")
    assert sc.controllers["fsmc"]["params"] == load_scenario("ur5").controllers["fsmc"]["params"]


def test_a_controller_without_defaults_or_table_takes_the_gain_rule(bench):
    sc, nominal, label, source = _on("ur5", "sta", bench)  # ur5 has no [controllers.sta]
    assert (label, source) == ("sta", "rule")
    assert sc.controllers["sta"]["params"] == suggest_gains(nominal, "sta", dt=1e-3)


def test_a_plugin_file_with_defaults_runs_on_them(bench, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plugins.py").write_text(PLUGINS)
    sc, _, label, source = _on("paper_two_link", "plugins.py:Damper", bench)
    assert (label, source) == ("damper", "defaults")  # its registry name, not the spec
    assert sc.controllers["damper"]["controller"] == "plugins.py:Damper"


def test_a_spec_whose_name_the_scenario_has_is_labelled_by_the_spec(bench):
    spec = "fsmc_pin.control:AdaptiveFSMC"  # "fsmc" is the scenario's own table
    sc, _, label, source = _on("paper_two_link", spec, bench)
    assert (label, source) == (spec, "rule")


@pytest.mark.parametrize(
    "spec, message",
    [
        ("nope", "unknown controller 'nope'"),
        ("missing.py:Nope", "missing.py"),
        ("fsmc_pin.control:Nope", "has no attribute 'Nope'"),
        ("plugins.py:Needs", "missing parameter 'kd'"),
    ],
)
def test_a_bad_spec_is_refused_in_one_line(bench, spec, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plugins.py").write_text(PLUGINS)
    assert bench.main(["--controller", spec, "--duration", "0.01", "--repeat", "1"]) == 2
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert not out and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("bench_simulate.py: error: ") and message in lines[0], lines[0]
