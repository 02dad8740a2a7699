"""`fsmc-pin compare --conditions A,B --bandwidth 1,2`: blocks per condition and bandwidth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fsmc_pin.cli import main
from fsmc_pin.errors import FsmcError
from fsmc_pin.studies.compare import bandwidth_ladder, compare, compare_plan, condition_list
from fsmc_pin.studies.compare.figures import _front  # noqa: PLC2701 - the front's rule
from fsmc_pin.studies.sweep import load_records
from tests.support.two_link_scenario import two_link_scenario

SHORT = two_link_scenario(
    name="ladder_test",
    description="two-link arm, short runs",
    duration=1.2,
    controllers="[controllers.pd]\nkp = 55.0\nkd = 22.0\n",
)


@pytest.fixture()
def scenario(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


def test_the_ladder_and_the_conditions_are_parsed_and_checked():
    assert bandwidth_ladder("1,2,4") == [1.0, 2.0, 4.0]
    assert bandwidth_ladder(3.0) == [3.0]
    for bad in ("1,1", "0", "x", ""):
        with pytest.raises(FsmcError):
            bandwidth_ladder(bad)
    assert condition_list("ideal, lab") == ["ideal", "lab"]
    assert condition_list(None) == [None]
    with pytest.raises(FsmcError, match="--conditions: conditions 'moon'"):
        condition_list("ideal,moon")


def test_the_plan_has_one_block_per_condition_and_bandwidth(scenario):
    plan = compare_plan([str(scenario)], controllers=["pd", "smc"], samples=1, gains="auto",
                        bandwidth=[1.0, 2.0], conditions=["ideal", "field"])  # fmt: skip
    blocks = [(p["folder"], p["condition"], p["bandwidth_hz"], p["title"]) for p in plan]
    assert blocks == [
        ("ladder_test-ideal-1hz", "ideal", 1.0, "ladder_test / ideal / 1 Hz"),
        ("ladder_test-field-1hz", "field", 1.0, "ladder_test / field / 1 Hz"),
        ("ladder_test-ideal-2hz", "ideal", 2.0, "ladder_test / ideal / 2 Hz"),
        ("ladder_test-field-2hz", "field", 2.0, "ladder_test / field / 2 Hz"),
    ]
    # The conditions are part of each sweep's parameters; the gains follow the bandwidth.
    assert [p["params"].get("conditions") for p in plan] == ["ideal", "field"] * 2
    kp = [p["params"]["controller_params"]["pd"]["kp"][0] for p in plan]
    assert kp[0] == kp[1] and kp[2] == pytest.approx(4 * kp[0])  # kp ~ omega^2
    with pytest.raises(FsmcError, match="a ladder of bandwidths needs --gains auto"):
        compare_plan([str(scenario)], samples=1, bandwidth=[1.0, 2.0])


@pytest.mark.slow
def test_compare_ranks_within_each_block_and_draws_the_pareto_figures(tmp_path, scenario):
    out = tmp_path / "cmp"
    board = compare([str(scenario)], out, controllers=["pd", "smc", "tdc"], samples=2,
                    gains="auto", bandwidth=[1.0, 2.0], conditions=["ideal", "lab"],
                    workers=1, progress=False, doc=tmp_path / "bench.md")  # fmt: skip
    rows = board["rows"]
    assert len(rows) == 2 * 2 * 3
    for key in ("condition", "bandwidth", "title", "peak_torque"):
        assert all(key in r for r in rows)
    for title in {r["title"] for r in rows}:
        block = [r for r in rows if r["title"] == title]
        assert sorted(r["rank"] for r in block) == [1, 2, 3]
    # peak torque: the mean over the samples of the largest |tau| over joints, from the records
    _, records = load_records(out / "ladder_test-lab-2hz")
    want = np.mean([rec["runs"]["pd"]["metrics"]["peak_torque.max"] for rec in records])
    row = next(
        r for r in rows if r["title"] == "ladder_test / lab / 2 Hz" and r["controller"] == "pd"
    )
    assert row["peak_torque"] == pytest.approx(want)
    answers = board["versus_smc"]["answers"]
    assert {(a["condition"], a["bandwidth"]) for a in answers} == {
        ("ideal", 1.0), ("ideal", 2.0), ("lab", 1.0), ("lab", 2.0)
    }  # fmt: skip
    assert board["versus_smc"]["everywhere"] is None  # several blocks: see the answers
    # every block's folder, by its title (one scenario, four blocks)
    assert board["folders"] == {
        f"ladder_test / {c} / {bw} Hz": f"ladder_test-{c}-{bw}hz"
        for c in ("ideal", "lab")
        for bw in (1, 2)
    }
    for name in ("pareto_iae_hf.png", "pareto_iae_peak_torque.png"):
        assert (out / name).stat().st_size > 10_000
    text = (tmp_path / "bench.md").read_text()
    assert "--bandwidth 1,2 --conditions ideal,lab" in text
    assert "Under `lab` at 2 Hz, on every scenario" in text
    saved = json.loads((out / "leaderboard.json").read_text())
    assert saved == json.loads(json.dumps(rows))


@pytest.mark.slow
def test_cli_compare_with_conditions_and_a_ladder(tmp_path, scenario, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", str(scenario), "-c", "pd", "-n", "1", "--bandwidth", "1,2",
            "--conditions", "lab", "--out", str(out), "--no-figures", "--json",
            "-j", "1"]  # fmt: skip
    assert main(argv) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["condition"], r["bandwidth"], r["gains"]) for r in rows] == [
        ("lab", 1.0, "auto"), ("lab", 2.0, "auto")
    ]  # fmt: skip
    # A second run resumes: nothing is recomputed, the same rows come out.
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out) == rows
    bad = ["compare", str(scenario), "--gains", "scenario", "--bandwidth", "1,2", "--out",
           str(tmp_path / "x")]  # fmt: skip
    assert main(bad) == 2
    err = capsys.readouterr().err
    assert "needs --gains auto" in err and err.count("\n") == 1


def test_a_sweep_under_conditions_records_them_and_is_another_sweep(tmp_path, scenario, capsys):
    base = ["sweep", str(scenario), "-n", "1", "--controller", "pd", "--no-progress", "-j", "1"]
    assert main([*base, "--out", str(tmp_path / "a"), "--conditions", "lab"]) == 0
    params, records = load_records(tmp_path / "a")
    assert params["conditions"] == "lab"
    capsys.readouterr()
    assert main([*base, "--out", str(tmp_path / "a"), "--conditions", "field"]) == 2
    err = capsys.readouterr().err
    assert 'conditions: "lab" in DIR, "field" now' in err and err.count("\n") == 1


def test_the_pareto_front_keeps_the_non_dominated_points():
    pts = [(0.1, 3.0), (0.2, 1.0), (0.05, 5.0), (0.3, 2.0), (0.4, 0.5)]
    assert _front(pts) == [(0.05, 5.0), (0.1, 3.0), (0.2, 1.0), (0.4, 0.5)]


def test_a_conditions_file_is_the_working_folders_and_part_of_the_sweeps_inputs(
    tmp_path, monkeypatch
):
    from fsmc_pin.studies.sweep import resolve_params

    sub = tmp_path / "studies"
    sub.mkdir()
    (sub / "short.toml").write_text(SHORT)
    bench = 'name = "bench"\ndescription = "ours"\n[actuation]\nlag = 0.001\n'
    (tmp_path / "bench.toml").write_text(bench)
    monkeypatch.chdir(tmp_path)
    plan = compare_plan(["studies/short.toml"], controllers=["pd"], samples=1,
                        conditions=["bench.toml"])  # fmt: skip
    assert [p["condition"] for p in plan] == ["bench"]
    # A scenario's own conditions file (beside it) is an input of its sweeps: editing it
    # makes another sweep.
    (sub / "mine.toml").write_text(bench.replace('"bench"', '"mine"'))
    (sub / "own.toml").write_text('conditions = "mine.toml"\n' + SHORT)
    first = resolve_params("studies/own.toml", samples=1, controllers=["pd"])
    (sub / "mine.toml").write_text(bench.replace('"bench"', '"mine"').replace("0.001", "0.002"))
    second = resolve_params("studies/own.toml", samples=1, controllers=["pd"])
    assert first["inputs"]["conditions_file"] != second["inputs"]["conditions_file"]
