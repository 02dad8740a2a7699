"""``fsmc-pin tune``: the tuning studies' command line (the studies themselves: test_tuning.py)."""

import json

import pytest

from fsmc_pin.cli import tune
from fsmc_pin.studies.tuning import gain_rule_study


@pytest.mark.parametrize(
    "args, option",
    [
        (["--stage", "gain_rule", "--quick"], "--quick"),
        (["--stage", "gain_rule", "--jobs", "2"], "--jobs"),
        (["--stage", "smc_bl", "--figure", "f.png"], "--figure"),
        (["--jobs", "0"], "--jobs 0"),
    ],
)
def test_an_option_of_another_stage_is_refused_in_one_line(cli, tmp_path, args, option):
    run = cli("tune", *args, "--out", tmp_path / "t")
    assert run.code == 2 and len(run.err_lines) == 1 and option in run.err, run.err
    assert not (tmp_path / "t").exists()


def test_the_gain_rule_stage_writes_its_study_and_prints_it(cli, tmp_path, monkeypatch):
    # One arm, two bandwidths: the study's own code, on a grid small enough for a test.
    def small():
        return gain_rule_study.run_gain_rule_study(arms=("paper_two_link",), bandwidths=(1.0, 2.0))

    monkeypatch.setattr(tune, "run_gain_rule_study", small)
    run = cli("tune", "--stage", "gain_rule", "--out", tmp_path / "g")
    assert run.code == 0, run.err
    study = json.loads((tmp_path / "g" / "gain_rule_study.json").read_text())
    md = (tmp_path / "g" / "gain_rule_study.md").read_text()
    assert md.strip() in run.out and study["chosen_hz"] in (1.0, 2.0)
    assert {r["bandwidth_hz"] for r in study["rows"]} == {1.0, 2.0}
