"""`fsmc-pin compare`: the leaderboard, its files, resuming after a kill, bad inputs.

Also the after-start high-frequency share that the leaderboard reports, in
the metrics and in `fsmc-pin run --json`.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fsmc_pin.cli import main
from fsmc_pin.sim import metrics
from fsmc_pin.studies.compare import LEADERBOARD_KEYS, compare
from tests.support.one_joint_scenario import one_joint_scenario
from tests.support.two_link_scenario import two_link_scenario

SHORT = two_link_scenario(
    name="compare_test",
    description="two-link arm, short runs",
    duration=1.0,
    controllers="""
[controllers.pd]
kp = 55.0
kd = 22.0

[controllers.smc_bl]
kp = 55.0
kd = 22.0
k = 50.0
phi = 0.234
""",
)


@pytest.fixture()
def scenario(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


@pytest.mark.slow
def test_compare_writes_the_leaderboard_and_figures(tmp_path, scenario):
    out = tmp_path / "cmp"
    doc = tmp_path / "docs" / "bench.md"
    board = compare(
        [str(scenario)],
        out,
        controllers=["pd", "smc_bl", "ctc"],
        samples=2,
        workers=1,
        progress=False,
        doc=doc,
    )
    rows = json.loads((out / "leaderboard.json").read_text())
    assert rows == json.loads(json.dumps(board["rows"]))
    assert [r["controller"] for r in rows] and len(rows) == 3
    for r in rows:
        assert set(LEADERBOARD_KEYS) <= set(r)
        assert r["scenario"] == "compare_test" and r["diverged"] == 0 and r["samples"] == 2
        assert 0 < r["iae_mean"] and r["iae_p95"] > 0
        assert 0.0 <= r["hf_power_share_max"] <= 1.0
        assert r["chattering_index"] > 0 and r["effort"] > 0
        assert r["limit_excursion_max"] == 0.0 and r["beyond_limits"] == 0  # well inside +-pi
    by = {r["controller"]: r for r in rows}
    assert by["ctc"]["model_based"] and not by["pd"]["model_based"]
    # ctc has no table in the scenario: the rule's gains, recorded.
    assert by["ctc"]["gains"] == "auto" and by["pd"]["gains"] == "scenario"
    assert sorted(r["rank"] for r in rows) == [1, 2, 3]
    table = [x for x in (out / "leaderboard.md").read_text().splitlines() if x.startswith("|")]
    counts = {x.replace("\\|", "").count("|") for x in table}
    assert len(table) == 2 + 3 and len(counts) == 1
    for name in ("iae_vs_chattering.png", "iae_boxplots.png"):
        assert (out / name).stat().st_size > 1000
        assert (doc.parent / "img" / f"bench_{name}").exists()
    assert "| compare_test |" in doc.read_text()
    assert f"fsmc-pin compare {scenario} --samples 2 --seed 0 --out DIR --doc" in doc.read_text()
    # The figures redraw from the folder, as Figures (fsmc_pin.plots): one colour and
    # one legend entry per controller, log axes, a unit on every axis.
    from fsmc_pin import plots

    data = plots.compare_figure_data(out)
    fig = plots.compare_scatter(data)
    (ax,) = [a for a in fig.axes if a.get_visible()]
    assert ax.get_xscale() == ax.get_yscale() == "log"
    assert "[N m/s]" in ax.get_xlabel() and "[rad s]" in ax.get_ylabel()
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend == ["pd (model-free)", "smc_bl (model-based)", "ctc (model-based)"]
    box = plots.compare_boxplots(data)
    assert all(a.get_xlabel() and a.get_ylabel() for a in box.axes if a.get_visible())


def test_compare_auto_gains_from_the_command_line(tmp_path, scenario, capsys):
    argv = ["compare", str(scenario), "-c", "pd", "-c", "ctc", "--gains", "auto", "-n", "1"]
    argv += ["--duration", "0.5", "--workers", "1", "--out", str(tmp_path / "c"), "--json"]
    argv += ["--no-figures", "--no-progress"]
    assert main(argv) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["gains"] for r in rows} == {"auto"}
    assert all(r["params"]["kp"] for r in rows)
    # --no-figures: no PNG anywhere, the sweep folders' boxplots and histograms included.
    assert sorted((tmp_path / "c").rglob("*.png")) == []


@pytest.mark.parametrize(
    "extra, what",
    [
        (["no_such_scenario"], "no_such_scenario"),
        (["-c", "no_such_controller"], "no_such_controller"),
        (["-n", "0"], "--samples 0"),
        (["-n", "x"], "--samples"),
        (["--gains", "auto", "-c", "terminal_smc_missing"], "terminal_smc_missing"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, scenario, capsys, extra, what):
    argv = ["compare"]
    argv += extra if extra[0] == "no_such_scenario" else [str(scenario), *extra]
    assert main([*argv, "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and what in err[0] and err[0].startswith("fsmc-pin compare: error:")
    assert not (tmp_path / "c").exists()


def _wait_until(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


@pytest.mark.slow
@pytest.mark.subprocess
def test_compare_resumes_after_a_kill_without_recomputing(tmp_path):
    scen = tmp_path / "kill.toml"
    scen.write_text(
        two_link_scenario(
            name="kill_compare",
            description="two-link, one controller",
            duration=2.0,
            controllers="[controllers.smc]\nkp = 55.0\nkd = 22.0\nk = 50.0",
        )
    )
    n = 300
    cmd = [sys.executable, "-m", "fsmc_pin.cli", "compare", str(scen), "--samples", str(n)]
    cmd += ["--workers", "2", "--no-progress", "--no-figures", "--out", str(tmp_path / "out")]
    samples = tmp_path / "out" / "kill_compare" / "samples.jsonl"
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_until(lambda: samples.exists() and samples.read_bytes().count(b"\n") >= 5, 120, "5")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
        proc.wait()
    before = samples.read_bytes()
    before = before[: before.rfind(b"\n") + 1]
    assert 5 <= before.count(b"\n") < n, "the compare must be killed part-way"
    assert not (tmp_path / "out" / "leaderboard.json").exists()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    after = samples.read_bytes()
    # The finished samples are kept as they were, the others run once each.
    assert after.startswith(before)
    indices = [json.loads(x)["index"] for x in after.splitlines()]
    assert sorted(indices) == list(range(n))
    rows = json.loads((tmp_path / "out" / "leaderboard.json").read_text())
    assert rows[0]["samples"] == n


def test_after_start_share_ignores_the_start_and_matches_the_accumulator():
    t = np.arange(0, 3.0 + 1e-9, 1e-3)
    tau = np.sin(2 * np.pi * 0.5 * t)[:, None] * np.ones((1, 2))
    tau[:200] += np.where(np.arange(200) % 2, 5.0, -5.0)[:, None]  # chattering at the start only
    whole = metrics.high_frequency_share(t, tau)
    after = metrics.after_start_share(t, tau)
    assert np.all(whole > 0.5) and np.all(after < 0.1)
    acc = metrics.SummaryAccumulator(t.size, 2)
    acc.add(t[:1000], np.zeros((1000, 2)), tau[:1000])
    acc.add(t[1000:], np.zeros((t.size - 1000, 2)), tau[1000:])
    np.testing.assert_allclose(acc.summary()["hf_power_share_after_start"], after, rtol=1e-9)


def test_run_json_reports_the_after_start_share(tmp_path, capsys):
    argv = ["run", "paper_two_link", "--controller", "pd", "--duration", "1.5"]
    argv += ["--out", str(tmp_path)]
    assert main([*argv, "--json"]) == 0
    pd = json.loads(capsys.readouterr().out)["controllers"]["pd"]
    assert len(pd["hf_power_share_after_start"]) == len(pd["hf_power_share"]) == 2
    assert pd["model_based"] is False


@pytest.mark.slow
def test_versus_smc_follows_from_the_samples(tmp_path, scenario):
    # pd, smc_bl and smc (the rule's gains, no table) on the short scenario: the
    # per-joint ratios are recomputed here from the stored samples themselves.
    out = tmp_path / "vs"
    compare([str(scenario)], out, controllers=["pd", "smc_bl", "smc"], samples=2, workers=1,
            progress=False)  # fmt: skip
    versus = json.loads((out / "compare.json").read_text())["versus_smc"]
    entries = {e["controller"]: e for e in versus["scenarios"]["compare_test"]}
    assert set(entries) == {"pd", "smc_bl"}
    lines = (out / "compare_test" / "samples.jsonl").read_text().splitlines()
    samples = [json.loads(x) for x in lines if x.strip()]
    for label, e in entries.items():
        for joint in ("joint1", "joint2"):
            mine = np.mean([s["runs"][label]["metrics"][f"iae.{joint}"] for s in samples])
            ref = np.mean([s["runs"]["smc"]["metrics"][f"iae.{joint}"] for s in samples])
            assert e["iae_ratio_to_smc"][joint] == pytest.approx(mine / ref, rel=1e-12)
        better = max(e["iae_ratio_to_smc"].values()) < 1.0
        assert e["better_on_every_joint"] == better
        assert e["passes"] == (not e["model_based"] and e["chattering_free"] and better)
    assert entries["smc_bl"]["model_based"] and not entries["smc_bl"]["passes"]
    assert versus["everywhere"] == [n for n in ("pd",) if entries[n]["passes"]]
    assert "## Against the model-based SMC" in (out / "leaderboard.md").read_text()


def test_compare_lock_applies_to_every_scenario_and_flags_runs_beyond_the_limits(tmp_path, capsys):
    one = tmp_path / "one.toml"
    one.write_text(one_joint_scenario())
    out, doc = tmp_path / "cmp", tmp_path / "docs" / "lock.md"
    argv = ["compare", str(one), "-c", "stiff", "-c", "soft", "-n", "2", "--workers", "1"]
    argv += ["--no-figures", "--no-progress", "--out", str(out)]
    assert main([*argv, "--lock", "joint2", "--doc", str(doc)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert "beyond limits" in printed[0]
    table = {line.split()[2]: line for line in printed[2:4]}
    assert table["soft"].rstrip().endswith("in 2/2 (!)  0/2") and " ok " in table["stiff"]
    # The rows follow from the stored samples: the largest excursion, how many runs.
    samples = [
        json.loads(x) for x in (out / "one_joint" / "samples.jsonl").read_text().splitlines()
    ]
    rows = {r["controller"]: r for r in json.loads((out / "leaderboard.json").read_text())}
    for label in ("stiff", "soft"):
        exc = [s["runs"][label]["metrics"]["limit_excursion.max"] for s in samples]
        assert rows[label]["limit_excursion_max"] == max(exc)
        assert rows[label]["beyond_limits"] == sum(x > 0 for x in exc)
    assert rows["soft"]["limit_excursion_max"] > 1.0 and rows["soft"]["beyond_limits"] == 2
    assert rows["stiff"]["limit_excursion_max"] == 0.0 and rows["stiff"]["beyond_limits"] == 0
    md = (out / "leaderboard.md").read_text()
    assert "| beyond limits [rad or m] |" in md and "joints locked on every arm: joint2" in md
    soft_md = next(x for x in md.splitlines() if "| soft |" in x)
    assert f"| {rows['soft']['limit_excursion_max']:.3g} in 2/2 (!) |" in soft_md
    assert "--lock joint2 --out DIR" in doc.read_text()
    # The lock travels in each scenario's sweep parameters and in compare.json.
    manifest = json.loads((out / "one_joint" / "manifest.json").read_text())
    assert manifest["params"]["lock"] == ["joint2"]
    assert json.loads((out / "compare.json").read_text())["lock"] == ["joint2"]
    # Every scenario takes the lock: the one whose robot lacks the joint is named (ur5's
    # joints have other names), nothing is written.
    own = tmp_path / "own.toml"
    own.write_text(one_joint_scenario(locked_joints='["joint2"]'))
    argv[1:2] = [str(own), "ur5"]
    assert main([*argv, "--lock", "joint2=0.2", "--out", str(tmp_path / "c2")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ur5" in err[0] and "own.toml" not in err[0], err
    assert "locked joint 'joint2' does not exist" in err[0], err
    assert not (tmp_path / "c2").exists()
