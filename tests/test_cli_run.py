"""``fsmc-pin run``: tables, JSON summary, result files."""

import json

import numpy as np
import pytest

from fsmc_pin.cli import main
from fsmc_pin.control import CONTROLLERS
from fsmc_pin.sim.result import Result


def run_json(capsys, *argv):
    assert main(["run", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_summary_and_result_files(tmp_path, capsys):
    out = tmp_path / "out"
    summary = run_json(
        capsys, "paper_two_link", "--controller", "pd", "--duration", "0.5", "--out", str(out)
    )
    assert summary["scenario"] == "paper_two_link"
    pd = summary["controllers"]["pd"]
    for key in ("iae", "chattering_index", "effort", "wall_time_s"):
        assert key in pd
    assert len(pd["iae"]) == 2 and pd["wall_time_s"] > 0
    res = Result.load(out / "paper_two_link_pd.npz")
    assert res.t[-1] == pytest.approx(0.5)
    # The reported IAE equals the one recomputed from the saved time series.
    e = np.abs(res.qd - res.q)
    by_hand = np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(res.t)[:, None], axis=0)
    np.testing.assert_allclose(pd["iae"], by_hand, rtol=1e-12)
    on_disk = json.loads((out / "paper_two_link_summary.json").read_text())
    assert on_disk["controllers"]["pd"]["iae"] == pd["iae"]


def test_table_output(tmp_path, capsys):
    argv = ["run", "paper_scara", "--controller", "pd", "--duration", "0.2", "--out", str(tmp_path)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "IAE" in text and "pd" in text and "saturated" in text


def test_errors_are_one_line(tmp_path, capsys):
    argv = ["run", "paper_two_link", "--controller", "lqr", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "no controller 'lqr'" in err and len(err.strip().splitlines()) == 1
    assert main(["run", "nowhere.toml", "--out", str(tmp_path)]) == 2
    assert "unknown scenario" in capsys.readouterr().err


@pytest.mark.parametrize("scenario", ["paper_two_link", "paper_scara"])
def test_paper_controllers_run(tmp_path, capsys, scenario):
    if not {"fsmc", "smc"} <= set(CONTROLLERS):
        pytest.fail("the fsmc and smc controllers are not registered")
    summary = run_json(
        capsys,
        scenario,
        "--controller",
        "fsmc",
        "--controller",
        "smc",
        "--duration",
        "0.5",
        "--out",
        str(tmp_path),
    )
    assert set(summary["controllers"]) == {"fsmc", "smc"}
    for entry in summary["controllers"].values():
        assert all(np.isfinite(entry["iae"]))
