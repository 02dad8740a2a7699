"""Scenario validation: the checks behind the catalogue's scenario cases.

The catalogue (tests/support/bad_inputs/cases_models.py) proves the one-line
CLI refusals; these tests pin the library side: values and vectors of a
scenario checked on load, named by their key.
"""

import pytest

from fsmc_pin.errors import ScenarioError
from fsmc_pin.studies.scenarios import load_scenario
from tests.support.bad_inputs.cases_models import SCENARIO


def _file(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- scenarios -----------------------------------------------------------------------


def _scenario(tmp_path, old, new):
    assert old in SCENARIO
    return load_scenario(_file(tmp_path, SCENARIO.replace(old, new, 1), "s.toml"))


def test_the_catalogue_scenario_is_valid(tmp_path):
    sc = _scenario(tmp_path, "kp = 55.0", "kp = 55")
    assert sc.controllers["pd"]["params"]["kp"] == 55.0
    assert sc.plant().nv == 2


@pytest.mark.parametrize(
    "old, new, pattern",
    [
        ("kp = 55.0", "kp = true", r"'controllers\.pd\.kp' must be a number .*got true or false"),
        ("kp = 55.0", 'kp = "high"', r"'controllers\.pd\.kp' must be a number .*got a string"),
        ("viscous = 0.1", "viscous = -5", r"'robot\.viscous' must be >= 0, got -5"),
        ("dt = 0.001", "dt = 0", r"'simulation\.dt' must be > 0"),
        ("substeps = 1", "substeps = true", r"'simulation\.substeps' must be an integer"),
        ("duration = 0.01", "duration = -1", r"'duration' must be > 0"),
    ],
)
def test_scenario_values_are_checked_on_load(tmp_path, old, new, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        _scenario(tmp_path, old, new)


def test_a_string_parameter_declared_as_str_is_accepted(tmp_path):
    text = SCENARIO + '[controllers.fsmc]\nkp = 55.0\nkd = 22.0\nk = 50.0\nds_init = "zero"\n'
    sc = load_scenario(_file(tmp_path, text, "s.toml"))
    assert sc.controllers["fsmc"]["params"]["ds_init"] == "zero"


def test_scenario_vectors_of_the_wrong_length_are_named(tmp_path):
    sc = _scenario(tmp_path, "viscous = 0.1", "viscous = [0.1, 0.2, 0.3]")
    with pytest.raises(ScenarioError, match=r"'robot\.viscous' has 3 values.*2 joints"):
        sc.nominal_robot()
    sc = _scenario(tmp_path, "inertia = 0.15", "inertia = [0.1]")
    with pytest.raises(ScenarioError, match=r"'perturbation\.inertia' has 1 values"):
        sc.plant()
