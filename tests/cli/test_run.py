"""``fsmc-pin run``: tables, JSON summary, result files, the names it writes, checks first."""

import json
from pathlib import Path

import numpy as np
import pytest

from fsmc_pin.cli import main
from fsmc_pin.cli.run import output_names
from fsmc_pin.control import CONTROLLERS
from fsmc_pin.errors import InputError
from fsmc_pin.sim.result import Result
from fsmc_pin.studies.scenarios import Scenario
from tests.support.paths import ROOT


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


def test_a_diverging_controller_is_recorded_and_the_others_still_run(tmp_path, capsys):
    # The paper's two-link arm, unsaturated, with one PD whose gains the 1 kHz loop
    # cannot hold (kd dt / inertia >> 2: the sampled loop is unstable).
    scenario = tmp_path / "s.toml"
    text = main(["scenarios", "paper_two_link"]) == 0 and capsys.readouterr().out
    text = text.replace("saturate = true", "saturate = false")
    controllers = text.index("[controllers.")
    scenario.write_text(
        text[:controllers]
        + '[controllers.pd]\ncontroller = "pd"\nkp = 55.0\nkd = 22.0\n\n'
        + '[controllers.stiff]\ncontroller = "pd"\nkp = 1e4\nkd = 1e5\n\n'
        + '[controllers.ctc]\ncontroller = "ctc"\nkp = 100.0\nkd = 20.0\n'
    )
    out = tmp_path / "out"
    argv = ["run", str(scenario), "--duration", "0.5", "--out", str(out)]
    assert main([*argv, "--json"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)["controllers"]
    assert list(summary) == ["pd", "stiff", "ctc"]
    stiff = summary["stiff"]
    assert stiff["diverged"] is True and stiff["result_file"] is None
    assert 0 < stiff["diverged_at_s"] < 0.5 and stiff["joint"] in ("joint1", "joint2")
    assert summary["pd"]["diverged"] is False and summary["ctc"]["diverged"] is False
    files = sorted(p.name for p in out.glob("*.npz"))
    assert files == sorted(Path(summary[k]["result_file"]).name for k in ("pd", "ctc"))
    warning = [line for line in captured.err.splitlines() if "diverged" in line]
    assert len(warning) == 1 and "controller 'stiff' diverged" in warning[0]
    assert "controller 'pd'" not in warning[0]  # named by its label, not its class's name
    # The table says it in the controller's row.
    assert main(argv) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line}
    assert "diverged at t=" in rows["stiff"] and "diverged" not in rows["pd"]


def test_run_locks_a_joint_at_a_value_and_its_mimic_follows(tmp_path, capsys):
    # The bundled panda scenario locks both fingers at 0; --lock moves the leader to
    # 0.03 m and replaces the scenario's entry; the <mimic> finger follows it.
    argv = ["panda", "--controller", "pd", "--duration", "0.05", "--out", str(tmp_path)]
    run_json(capsys, *argv, "--lock", "panda_finger_joint1=0.03")
    res = Result.load(tmp_path / "panda_pd.npz")
    locked = res.metadata["robot"]["locked_joints"]
    assert locked == {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03}
    assert main(["run", *argv, "--lock", "panda_finger_joint1=0.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "locked joint 'panda_finger_joint1' at 0.5 is outside its limits" in err


# -- the names run writes ----------------------------------------------------------


def _scenario(tmp_path: Path, name: str, labels=("pd",)) -> Path:
    text = (ROOT / "fsmc_pin/studies/scenarios/paper_two_link.toml").read_text()
    text = text.replace('name = "paper_two_link"', f"name = {json.dumps(name)}", 1)
    for label in labels:
        text += f'\n[controllers."{label}"]\ncontroller = "pd"\nkp = 10.0\nkd = 5.0\n'
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "name, label, stem, summary_name",
    [
        ("../../../x", "../up/pd", "x_up_pd", "x_summary.json"),
        ("/tmp/fsmc-abs", "a/b", "tmp_fsmc-abs_a_b", "tmp_fsmc-abs_summary.json"),
        ("ok", ".hidden", "ok_hidden", "ok_summary.json"),
    ],
)
def test_run_writes_flat_files_inside_out(
    tmp_path, capsys, monkeypatch, name, label, stem, summary_name
):
    work = tmp_path / "a" / "b" / "c" / "work"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    scenario = _scenario(work, name, labels=[label])
    assert main(["run", str(scenario), "--controller", label, "--duration", "0.02",
                 "--out", "o", "--json"]) == 0  # fmt: skip
    captured = capsys.readouterr()
    assert "warning: names changed" in captured.err
    summary = json.loads(captured.out)
    files = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file())
    assert [f for f in files if not f.startswith("a/b/c/work/")] == []
    written = sorted(p.name for p in (work / "o").iterdir())
    assert written == sorted([f"{stem}.npz", summary_name])
    assert [p.is_file() for p in (work / "o").iterdir()] == [True, True]
    assert summary["controllers"][label]["result_file"] == f"o/{stem}.npz"
    assert Result.load(work / "o" / f"{stem}.npz").t[-1] == pytest.approx(0.02)


def test_output_names_refuse_collisions():
    assert output_names("s", ["pd", "a/b"]) == (
        "s_summary.json",
        {"pd": "s_pd.npz", "a/b": "s_a_b.npz"},
    )
    with pytest.raises(InputError, match="'a/b' and 'a_b' both give the result file s_a_b.npz"):
        output_names("s", ["a/b", "a_b"])
    with pytest.raises(InputError, match="controller label '/': not usable"):
        output_names("s", ["/"])


def test_every_controller_is_built_before_the_first_runs(tmp_path, monkeypatch, capsys):
    text = (ROOT / "fsmc_pin/studies/scenarios/paper_two_link.toml").read_text()
    text += '\n[controllers.bad]\ncontroller = "pd"\nkp = -1.0\nkd = 5.0\n'
    (tmp_path / "s.toml").write_text(text)
    runs = []
    monkeypatch.setattr(Scenario, "run", lambda self, label, **kw: runs.append(label))
    out = tmp_path / "o"
    argv = ["--controller", "pd", "--controller", "bad", "--duration", "0.02"]
    assert main(["run", str(tmp_path / "s.toml"), *argv, "--out", str(out)]) == 2
    assert main(["view", str(tmp_path / "s.toml"), *argv, "--html", str(out / "x.html")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all("controllers.bad" in line for line in err)
    assert runs == [] and not out.exists()
