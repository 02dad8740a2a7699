"""``fsmc-pin scenarios``: the bundled scenarios listed, one printed as a file to edit and run."""

import importlib.resources
import json
import sys

import pytest

from fsmc_pin.cli import main
from fsmc_pin.cli import scenarios as cmd
from fsmc_pin.studies.scenarios import bundled_scenario_text, bundled_scenarios, load_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def _package_text(name: str) -> str:
    """The scenario file as the installed package holds it (its data, not the repository)."""
    files = importlib.resources.files("fsmc_pin.studies.scenarios")
    return (files / f"{name}.toml").read_text(encoding="utf-8")


def test_listing_has_one_line_per_bundled_scenario_with_its_description(capsys):
    assert main(["scenarios"]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert not err
    assert [ln.split()[0] for ln in lines] == bundled_scenarios()
    for line, name in zip(lines, bundled_scenarios()):
        assert line.split(None, 1)[1] == load_scenario(name).description


def test_listing_as_json(capsys):
    assert main(["scenarios", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == bundled_scenarios()
    two = next(r for r in rows if r["name"] == "paper_two_link")
    assert two["robot"] == "two_link_payload" and two["duration"] == 20.0
    assert {"fsmc", "smc", "pd"} <= set(two["controllers"])
    assert all(r["description"] for r in rows)


def test_an_empty_description_is_replaced_by_robot_and_controllers(tmp_path):
    text = _package_text("paper_two_link").replace(load_scenario("paper_two_link").description, "")
    path = tmp_path / "blank.toml"
    path.write_text(text)
    summary = cmd._summary(load_scenario(path))
    assert summary.startswith("robot two_link_payload, controllers fsmc, smc, smc_bl")


@pytest.mark.parametrize("name", bundled_scenarios())
def test_a_name_prints_its_toml_file_verbatim(name, capsys):
    assert main(["scenarios", name]) == 0
    out, err = capsys.readouterr()
    assert out == _package_text(name) == bundled_scenario_text(name) and not err
    assert tomllib.loads(out)["name"] == name


def test_the_printed_file_runs_as_a_scenario_of_its_own(tmp_path, monkeypatch, capsys):
    # fsmc-pin scenarios paper_two_link > my.toml; edit; fsmc-pin run my.toml
    monkeypatch.chdir(tmp_path)
    assert main(["scenarios", "paper_two_link"]) == 0
    text = capsys.readouterr().out.replace("duration = 20.0 ", "duration = 0.05 ")
    (tmp_path / "my.toml").write_text(text)
    sc = load_scenario("my.toml")
    assert sc.duration == 0.05 and sc.source == "my.toml"
    assert list(sc.controllers) == list(load_scenario("paper_two_link").controllers)
    argv = ["run", "my.toml", "--controller", "pd", "--out", "out", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["source"] == "my.toml" and summary["duration"] == 0.05
    assert (tmp_path / "out" / "paper_two_link_pd.npz").is_file()


def test_an_unknown_name_is_one_line_naming_the_known_ones(capsys):
    assert main(["scenarios", "paper_three_link"]) == 2
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert not out and len(lines) == 1, err
    assert lines[0].startswith("fsmc-pin scenarios: error: no bundled scenario 'paper_three_link'")
    assert all(name in lines[0] for name in bundled_scenarios())


def test_json_with_a_name_is_refused(capsys):
    assert main(["scenarios", "ur5", "--json"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("fsmc-pin scenarios: error: --json")


def test_the_scenario_files_are_package_data_of_the_wheel():
    # They are read with importlib.resources; a wheel has them only if pyproject
    # declares them as the package's data.
    from pathlib import Path

    import fsmc_pin

    root = Path(fsmc_pin.__file__).parent.parent
    pyproject = tomllib.loads((root / "pyproject.toml").read_text())
    data = pyproject["tool"]["setuptools"]["package-data"]["fsmc_pin.studies.scenarios"]
    assert "*.toml" in data
    assert "fsmc_pin.studies.scenarios" in pyproject["tool"]["setuptools"]["packages"]
