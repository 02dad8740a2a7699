"""Monte Carlo sweeps: durable store, resume after a real kill, Dask = local pool, divergence."""

import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fsmc_pin import InputError, ScenarioError, load_robot
from fsmc_pin.cli import main
from fsmc_pin.studies.sweep import (
    SAMPLES,
    load_records,
    open_store,
    params_hash,
    resolve_params,
    run_sample,
    run_sweep,
    sample_seed,
    sweep_params,
)
from tests.support import urdfs
from tests.support.one_joint_scenario import one_joint_scenario
from tests.support.paths import ROOT
from tests.support.two_link_scenario import two_link_scenario

# A two-link scenario with the full schema: a sane PD and a PD whose damping is
# far beyond what a 1 kHz zero-order hold can take (kd dt / M >> 2), so that
# every one of its runs blows up numerically while the sane one tracks; and the
# paper's SMC.
SCENARIO = two_link_scenario(
    name="sweep_test",
    description="two-link arm, short runs, one sane and one unstable controller",
    duration="{duration}",
    controllers="""
[controllers.pd]
kp = 55.0
kd = 22.0

[controllers.pd_wild]
controller = "pd"
kp = 55.0
kd = 20000.0

[controllers.smc]
kp = 55.0
kd = 22.0
k = 50.0
""",
)


def _scenario(tmp_path, duration=0.5, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(SCENARIO.format(duration=duration))
    return str(path)


def _lines(path):
    return Path(path, SAMPLES).read_bytes().splitlines()


def _metrics_only(records):
    """Everything of a record that the computation determines (not wall time)."""
    return [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")} for r in records]


def test_sample_seed_depends_on_seed_and_index_only():
    seeds = {sample_seed(7, i) for i in range(100)}
    assert len(seeds) == 100
    assert sample_seed(7, 3) == sample_seed(7, 3)
    assert sample_seed(7, 3) != sample_seed(8, 3)


def test_record_metrics_belong_to_the_recorded_plant(tmp_path, two_link_robot):
    """Rebuild sample 3's plant from its recorded factors and recompute IAE by hand."""
    from fsmc_pin.control import make_controller
    from fsmc_pin.sim.simulate import SineDisturbance, simulate
    from fsmc_pin.sim.trajectories import paper_two_link_reference

    params = resolve_params(_scenario(tmp_path), samples=5, controllers=["pd"], seed=11)
    rec = run_sample(params, 3)
    assert rec["index"] == 3 and rec["seed"] == sample_seed(11, 3)
    fm = np.array(rec["plant"]["mass_factors"])
    ff = np.array(rec["plant"]["friction_factors"])
    # Each body's factor is drawn in [1 - 0.15, 1 + 0.15], inertia with its mass.
    assert np.all(np.abs(fm - 1) <= 0.15) and np.all(np.abs(ff - 1) <= 0.15)
    assert rec["plant"]["inertia_factors"] == rec["plant"]["mass_factors"]
    assert not np.allclose(fm, 1.15)

    nominal = two_link_robot.with_friction(viscous=0.1, coulomb=0.1)
    plant = nominal.perturbed(mass=fm - 1, friction=ff - 1)  # unseeded: factors 1 + p exactly
    res = simulate(
        plant,
        make_controller("pd", nominal, kp=55.0, kd=22.0, dt=1e-3),
        paper_two_link_reference(),
        0.5,
        disturbance=SineDisturbance(5.0, 3.0),
        saturate=False,
    )
    e = np.abs(res.qd - res.q)
    iae = ((e[1:] + e[:-1]) / 2 * np.diff(res.t)[:, None]).sum(axis=0)
    m = rec["runs"]["pd"]["metrics"]
    np.testing.assert_allclose([m["iae.joint1"], m["iae.joint2"]], iae, rtol=1e-9)
    np.testing.assert_allclose(m["iae.total"], iae.sum(), rtol=1e-9)
    effort = (((res.tau[1:] ** 2 + res.tau[:-1] ** 2) / 2) * np.diff(res.t)[:, None]).sum(0)
    np.testing.assert_allclose(m["effort.total"], effort.sum(), rtol=1e-9)
    # Computed alone, in another order, the sample is the same.
    again = run_sample(params, 3)
    assert _metrics_only([again]) == _metrics_only([rec])


@pytest.mark.slow
def test_divergence_is_recorded_not_retried_and_the_sweep_completes(tmp_path):
    params = resolve_params(_scenario(tmp_path), samples=4, seed=0)
    assert params["controllers"] == ["pd", "pd_wild", "smc"]
    params = resolve_params(_scenario(tmp_path), samples=4, seed=0, controllers=["pd", "pd_wild"])
    out = tmp_path / "out"
    summary = run_sweep(params, out, workers=1, progress=False)
    wild = summary["controllers"]["pd_wild"]
    sane = summary["controllers"]["pd"]
    assert wild["failures"] == 4 and wild["samples"] == 4 and wild["metrics"] == {}
    assert all("diverged" in f["reason"] for f in wild["diverged"])
    assert sane["failures"] == 0 and sane["metrics"]["iae.total"]["n"] == 4
    _, records = load_records(out)
    for rec in records:
        run = rec["runs"]["pd_wild"]
        assert run["diverged"] and run["joint"] in ("joint1", "joint2") and run["time"] > 0
    # Running the same command again recomputes nothing: diverged samples count as done.
    before = Path(out, SAMPLES).read_bytes()
    again = run_sweep(params, out, workers=1, progress=False)
    assert Path(out, SAMPLES).read_bytes() == before
    assert again == summary
    md = Path(out, "summary.md").read_text()
    assert "**4 diverged**" in md and "sample 0:" in md
    assert Path(out, "boxplots.png").read_bytes()[:4] == b"\x89PNG"
    assert Path(out, "histograms.png").read_bytes()[:4] == b"\x89PNG"


def test_summary_statistics_match_the_records(tmp_path):
    params = resolve_params(_scenario(tmp_path), samples=6, controllers=["pd"], seed=3)
    summary = run_sweep(params, tmp_path / "out", workers=1, progress=False)
    _, records = load_records(tmp_path / "out")
    vals = [r["runs"]["pd"]["metrics"]["iae.total"] for r in records]
    s = summary["controllers"]["pd"]["metrics"]["iae.total"]
    assert s["n"] == 6
    assert s["mean"] == pytest.approx(statistics.fmean(vals), rel=1e-12)
    assert s["std"] == pytest.approx(statistics.stdev(vals), rel=1e-9)
    assert s["p50"] == pytest.approx(statistics.median(vals), rel=1e-12)
    assert s["worst"] == max(vals) and vals[s["worst_index"]] == max(vals)
    # Linear-interpolation percentiles, written out: p5 of 6 values is at rank 0.25.
    v = sorted(vals)
    assert s["p5"] == pytest.approx(v[0] + 0.25 * (v[1] - v[0]), rel=1e-12)
    assert s["p95"] == pytest.approx(v[4] + 0.75 * (v[5] - v[4]), rel=1e-12)


@pytest.mark.slow
def test_torn_last_line_is_cut_and_that_sample_recomputed(tmp_path):
    params = resolve_params(_scenario(tmp_path), samples=3, controllers=["pd"], seed=5)
    ref_dir, out = tmp_path / "ref", tmp_path / "out"
    reference = run_sweep(params, ref_dir, workers=1, progress=False)
    lines = _lines(ref_dir)
    # A sweep killed while writing sample 1's line: sample 0 whole, half of sample 1.
    out.mkdir()
    Path(ref_dir, "manifest.json").replace(out / "manifest.json")
    torn = lines[0] + b"\n" + lines[1][: len(lines[1]) // 2]
    Path(out, SAMPLES).write_bytes(torn)
    # A reader (which may look while a sweep writes) sees sample 0 only and cuts nothing.
    assert [r["index"] for r in load_records(out)[1]] == [0]
    assert Path(out, SAMPLES).read_bytes() == torn
    resumed = run_sweep(params, out, workers=1, progress=False)
    assert resumed == reference
    got = _lines(out)
    assert got[0] == lines[0]
    assert sorted(json.loads(x)["index"] for x in got) == [0, 1, 2]


@pytest.mark.slow
@pytest.mark.subprocess
def test_changed_command_on_the_same_folder_is_refused(tmp_path):
    scen = _scenario(tmp_path)
    out = tmp_path / "out"
    run_sweep(resolve_params(scen, samples=2, controllers=["pd"]), out, workers=1, progress=False)
    changed = resolve_params(scen, samples=2, controllers=["pd"], seed=1)
    with pytest.raises(InputError, match=r"different sweep .*seed: 0 in DIR, 1 now"):
        open_store(out, changed)
    changed = resolve_params(scen, samples=2, controllers=["pd"], perturb={"mass": 0.3})
    with pytest.raises(InputError, match=r"perturb: .*0\.3"):
        run_sweep(changed, out, workers=1, progress=False)
    # An edited scenario file is a changed command too.
    Path(scen).write_text(SCENARIO.format(duration=0.5).replace("kd = 22.0", "kd = 23.0"))
    with pytest.raises(InputError, match="scenario file's content changed"):
        run_sweep(resolve_params(scen, samples=2, controllers=["pd"]), out, workers=1)
    # The CLI reports it in one line, exit status 2.
    proc = subprocess.run(
        [sys.executable, "-m", "fsmc_pin.cli", "sweep", scen, "-n", "2", "-c", "pd", "--seed", "4"]
        + ["--out", str(out), "--no-progress"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "different sweep" in proc.stderr and "seed: 0 in DIR, 4 now" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_an_edited_urdf_is_refused_on_resume_naming_the_file(tmp_path, two_link_robot):
    urdf = Path(two_link_robot.urdf_path)
    (tmp_path / "arm.urdf").write_text(urdf.read_text())
    scen = tmp_path / "scenario.toml"
    scen.write_text(SCENARIO.format(duration=0.1).replace('"two_link_payload"', '"arm.urdf"'))
    params = resolve_params(str(scen), samples=2, controllers=["pd"])
    assert set(params["inputs"]) == {"urdf", "meshes", "robot", "controller_files"}
    out = tmp_path / "out"
    run_sweep(params, out, workers=1, progress=False)
    # The same inputs resume (nothing to do); the payload's mass edited does not.
    assert resolve_params(str(scen), samples=2, controllers=["pd"]) == params
    text = (tmp_path / "arm.urdf").read_text()
    assert text.count('<mass value="0.5"/>') == 1
    (tmp_path / "arm.urdf").write_text(text.replace('<mass value="0.5"/>', '<mass value="0.7"/>'))
    changed = resolve_params(str(scen), samples=2, controllers=["pd"])
    with pytest.raises(InputError) as err:
        run_sweep(changed, out, workers=1, progress=False)
    msg = str(err.value)
    assert "URDF file arm.urdf changed" in msg and "resolved robot model" in msg, msg
    assert "scenario" not in msg.split("(")[1], msg  # the scenario's text is the same
    assert [r["index"] for r in load_records(out)[1]] == [0, 1]


@pytest.mark.slow
def test_a_changed_built_in_law_is_refused_on_resume_naming_its_file(tmp_path, monkeypatch):
    # tdc began to read the applied torque with the same parameters: a folder of the old
    # law must not take samples of the new one. The law's code is part of the inputs.
    from fsmc_pin.studies.sweep import inputs

    scen = tmp_path / "scenario.toml"
    scen.write_text(SCENARIO.format(duration=0.1))
    params = resolve_params(str(scen), samples=2, controllers=["pd"])
    assert params["inputs"]["controller_files"]["pd"]["origin"] == "built-in"
    out = tmp_path / "out"
    run_sweep(params, out, workers=1, progress=False)
    digest = inputs.code_digest
    monkeypatch.setattr(
        inputs, "code_digest", lambda p: "edited" if p.name == "classic.py" else digest(p)
    )
    changed = resolve_params(str(scen), samples=2, controllers=["pd"])
    with pytest.raises(InputError) as err:
        run_sweep(changed, out, workers=1, progress=False)
    assert "the file of controller 'pd' (classic.py) changed" in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.subprocess
def test_every_controller_is_built_before_the_folder_is_touched(tmp_path):
    scen = tmp_path / "scenario.toml"
    # The second controller has a negative gain: refused, naming it, before any sample.
    scen.write_text(SCENARIO.format(duration=0.1).replace("k = 50.0", "k = -50.0"))
    with pytest.raises(ScenarioError, match=r"controllers\.smc: .*gain 'k'"):
        resolve_params(str(scen), samples=2)
    proc = subprocess.run(
        [sys.executable, "-m", "fsmc_pin.cli", "sweep", str(scen), "-n", "2", "--workers", "1"]
        + ["--out", str(tmp_path / "out"), "--no-progress"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "controllers.smc" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_bad_options_are_one_line_errors(tmp_path):
    scen = _scenario(tmp_path)
    with pytest.raises(ScenarioError, match="no controller 'smx'"):
        resolve_params(scen, samples=2, controllers=["smx"])
    with pytest.raises(InputError, match="unknown quantity 'massx'"):
        resolve_params(scen, samples=2, perturb={"massx": 0.1})
    with pytest.raises(InputError, match=r"fraction in \[0, 1\)"):
        resolve_params(scen, samples=2, perturb={"mass": 1.5})
    with pytest.raises(InputError, match="--samples 0"):
        resolve_params(scen, samples=0)
    with pytest.raises(InputError, match="whole number of samples"):
        resolve_params(scen, samples=2, duration=0.0005)


def _cli(scen, out, *extra):
    return [
        sys.executable,
        "-m",
        "fsmc_pin.cli",
        "sweep",
        scen,
        "--samples",
        "40",
        "--controller",
        "smc",  # Python-engine SMC: slow enough (tens of ms a run) to be killed part-way
        "--seed",
        "9",
        "--out",
        str(out),
        *extra,
    ]


@pytest.mark.slow
@pytest.mark.subprocess
def test_killed_sweep_resumes_to_the_same_summary_each_sample_once(tmp_path):
    scen = _scenario(tmp_path, duration=1.0)
    killed, whole = tmp_path / "killed", tmp_path / "whole"
    proc = subprocess.Popen(
        _cli(scen, killed, "--workers", "2"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its own process group: the kill takes the pool too
    )
    store = killed / SAMPLES
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if store.exists() and store.read_bytes().count(b"\n") >= 4:
            break
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    assert proc.wait(timeout=30) == -signal.SIGKILL
    survived = store.read_bytes()
    n_before = survived.count(b"\n")
    assert 4 <= n_before < 40, "the sweep must be killed part-way"
    assert not Path(killed, "summary.json").exists()

    # The same command again finishes the missing samples only.
    argv = _cli(scen, killed, "--workers", "2")
    argv.insert(argv.index("sweep"), "--progress")  # stderr is a pipe: progress only if asked
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "40/40 samples" in proc.stderr and "left" in proc.stderr
    after = store.read_bytes()
    complete = survived[: survived.rfind(b"\n") + 1]
    assert after.startswith(complete), "finished samples are never rewritten"
    indices = [json.loads(x)["index"] for x in after.splitlines()]
    assert sorted(indices) == list(range(40)), "each sample exactly once"

    # An uninterrupted sweep, in this process, sequentially: the same summary.
    params = json.loads(Path(killed, "manifest.json").read_text())["params"]
    reference = run_sweep(params, whole, workers=1, progress=False)
    assert json.loads(Path(killed, "summary.json").read_text()) == reference
    assert _metrics_only(load_records(killed)[1]) == _metrics_only(load_records(whole)[1])


@pytest.mark.slow
def test_dask_local_cluster_gives_the_local_pool_metrics(tmp_path):
    from dask import distributed

    params = resolve_params(_scenario(tmp_path, duration=0.3), samples=6, seed=2)
    local = run_sweep(params, tmp_path / "local", workers=2, progress=False)
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        remote = run_sweep(
            params, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
        )
    assert remote == local
    assert _metrics_only(load_records(tmp_path / "dask")[1]) == _metrics_only(
        load_records(tmp_path / "local")[1]
    )
    assert remote["controllers"]["pd_wild"]["failures"] == 6


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_bundled_arm_scenarios_follow_the_documented_gain_rule_and_sweep(name, tmp_path):
    """docs/arms.md: kp = M_ii(q*) wn^2, kd = 2 zeta M_ii wn, k above the gravity torque."""
    from fsmc_pin.studies.scenarios import load_scenario

    sc = load_scenario(name)
    robot = sc.nominal_robot()
    if name == "panda":
        assert robot.nv == 7 and "panda_finger_joint1" not in robot.joint_names
    pose = np.asarray(sc.reference["offset"], dtype=float)
    lo, hi = robot.position_limits
    amp = max(abs(t[1]) for t in sc.reference["terms"])
    assert np.all(pose - amp > lo) and np.all(pose + amp < hi), "pose well inside the limits"
    # Not singular: the 6 x nv tool Jacobian has full rank 6, well conditioned.
    import pinocchio as pin

    m, d = robot.model, robot.data
    J = pin.computeFrameJacobian(m, d, robot.configuration(pose), m.nframes - 1, pin.WORLD)
    sv = np.linalg.svd(J, compute_uv=False)
    assert sv[5] > 0.1 * sv[0]
    M = robot.mass_matrix(pose)
    g = sc.controllers["fsmc"]["params"]
    np.testing.assert_allclose(np.asarray(g["kp"]) / np.diag(M), 400.0, rtol=1e-3)
    np.testing.assert_allclose(np.asarray(g["kd"]) / np.diag(M), 40.0, rtol=1e-3)
    assert np.all(np.asarray(g["k"]) > np.abs(robot.gravity(pose)))
    params = resolve_params(name, samples=2, controllers=["fsmc", "smc"], duration=0.2)
    summary = run_sweep(params, tmp_path / "out", workers=1, progress=False)
    for c in summary["controllers"].values():
        assert c["failures"] == 0
        assert c["metrics"]["iae.total"]["worst"] < 0.1 * robot.nv * 0.2  # < 0.1 rad mean error


@pytest.mark.slow
@pytest.mark.subprocess
def test_own_urdf_example_runs_end_to_end(tmp_path):
    script = ROOT / "examples" / "own_urdf" / "run_my_arm.py"
    proc = subprocess.run(
        [sys.executable, str(script), "--out", str(tmp_path), "--samples", "2"]
        + ["--duration", "0.2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert json.loads((tmp_path / "check.json").read_text())["passed"] is True
    assert len(list((tmp_path / "run").glob("my_arm_*.npz"))) == 7
    summary = json.loads((tmp_path / "sweep" / "summary.json").read_text())
    assert set(summary["controllers"]) == {"fsmc", "smc"}
    assert all(c["failures"] == 0 for c in summary["controllers"].values())


@pytest.mark.slow
@pytest.mark.subprocess
def test_pool_from_a_threaded_caller_uses_the_forkserver_and_gives_the_same_records(tmp_path):
    import threading

    params = resolve_params(_scenario(tmp_path, duration=0.3), samples=4, controllers=["pd"])
    alone = run_sweep(params, tmp_path / "alone", workers=1, progress=False)
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)  # as a GUI or a Dask client would hold
    other.start()
    try:
        from fsmc_pin.studies.runner import pool_context

        assert pool_context(params)[0].get_start_method() == "forkserver"
        pooled = run_sweep(params, tmp_path / "pooled", workers=2, progress=False)
    finally:
        stop.set()
        other.join()
    assert pooled == alone
    assert _metrics_only(load_records(tmp_path / "pooled")[1]) == _metrics_only(
        load_records(tmp_path / "alone")[1]
    )


# -- --lock, and the excursion beyond the joint limits -----------------------


def _one_joint(tmp_path, name="one.toml", **kw):
    path = tmp_path / name
    path.write_text(one_joint_scenario(**kw))
    return str(path)


def _error_line(capsys) -> str:
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1, err
    return err[0]


def test_sweep_lock_reduces_the_joints_and_is_part_of_the_fingerprint(
    tmp_path, capsys, two_link_robot
):
    from fsmc_pin.studies.sweep import robot_fingerprint

    scen = _one_joint(tmp_path)
    out = tmp_path / "locked"
    argv = ["sweep", scen, "-n", "2", "-c", "stiff", "--workers", "1", "--no-progress"]
    # The scenario is sized for one joint: without the lock its robot has two.
    assert main([*argv, "--out", str(out)]) == 2
    assert "the robot has 2 joints" in _error_line(capsys) and not out.exists()
    assert main([*argv, "--lock", "joint2", "--out", str(out)]) == 0
    capsys.readouterr()
    params, records = load_records(out)
    assert params["lock"] == ["joint2"]
    assert [r["index"] for r in records] == [0, 1]
    for rec in records:
        assert len(rec["plant"]["mass_factors"]) == 1  # one moving body left
        keys = set(rec["runs"]["stiff"]["metrics"])
        assert {k.rpartition(".")[2] for k in keys} == {"joint1", "total", "max"}, keys
    # The fingerprint is the locked robot's, computed here independently.
    locked = load_robot("two_link_payload", locked_joints={"joint2": None})
    locked = locked.with_friction(viscous=0.1, coulomb=0.1)
    whole = two_link_robot.with_friction(viscous=0.1, coulomb=0.1)
    assert params["inputs"]["robot"]["sha256"] == robot_fingerprint(locked)
    assert robot_fingerprint(locked) != robot_fingerprint(whole)
    # The Python API gives the same parameters; another lock is another sweep.
    assert resolve_params(scen, samples=2, controllers=["stiff"], lock=["joint2"]) == params
    other = resolve_params(scen, samples=2, controllers=["stiff"], lock={"joint2": 0.5})
    assert other["lock"] == ["joint2=0.5"] and params_hash(other) != params_hash(params)
    assert other["inputs"]["robot"] != params["inputs"]["robot"]
    assert main([*argv, "--lock", "joint2=0.5", "--out", str(out)]) == 2
    err = _error_line(capsys)
    assert "different sweep" in err and "--lock: joint2 in DIR, joint2=0.5 now" in err
    assert [r["index"] for r in load_records(out)[1]] == [0, 1]  # the folder is untouched
    # A joint the robot lacks, or a bad value: one line naming it, no folder.
    bad = tmp_path / "bad"
    for lock, what in (("nope", "locked joint 'nope' does not exist"), ("joint2=x", "'x'")):
        assert main([*argv, "--lock", lock, "--out", str(bad)]) == 2
        err = _error_line(capsys)
        assert what in err and err.startswith("fsmc-pin sweep: error:"), err
        assert lock != "nope" or "one.toml" in err
    assert not bad.exists()


def test_a_lock_on_top_of_the_scenarios_own_is_another_sweep(tmp_path, capsys):
    # The scenario locks joint2 itself (at 0): the sweep without --lock is unlocked by
    # the command; --lock joint2=0.5 replaces the scenario's entry: other plants' runs.
    scen = _one_joint(tmp_path, locked_joints='["joint2"]', duration=0.3)
    plain = resolve_params(scen, samples=2, controllers=["stiff"])
    moved = resolve_params(scen, samples=2, controllers=["stiff"], lock=["joint2=0.5"])
    assert "lock" not in plain and moved["lock"] == ["joint2=0.5"]
    assert params_hash(plain) != params_hash(moved)
    a = run_sweep(plain, tmp_path / "a", workers=1, progress=False, figures=False)
    b = run_sweep(moved, tmp_path / "b", workers=1, progress=False, figures=False)
    iae = [s["controllers"]["stiff"]["metrics"]["iae.total"]["mean"] for s in (a, b)]
    assert iae[0] != pytest.approx(iae[1], rel=1e-6)  # joint2 at 0.5 rad loads joint1 otherwise
    with pytest.raises(InputError, match="--lock: none in DIR, joint2=0.5 now"):
        open_store(tmp_path / "a", moved)
    # No lock leaves the canonical parameters (and so older sweeps' hashes) as they were;
    # the order of the locks given does not matter.
    base = sweep_params("s", samples=1)
    assert "lock" not in base and sweep_params("s", samples=1, lock=[]) == base
    assert sweep_params("s", samples=1, lock=["b=1", "a"])["lock"] == ["a", "b=1.0"]
    with pytest.raises(InputError, match="--lock: .*locked twice"):
        sweep_params("s", samples=1, lock=["a", "a=1"])


@pytest.mark.slow
def test_sweep_records_the_excursion_beyond_the_joint_limits(tmp_path, capsys):
    from fsmc_pin.sim.simulate import simulate
    from fsmc_pin.studies.scenarios import load_scenario

    scen = _one_joint(tmp_path)
    out = tmp_path / "out"
    argv = ["sweep", scen, "-n", "2", "--lock", "joint2", "--workers", "1", "--no-progress"]
    assert main([*argv, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    rows = {tuple(line.split()[:2]): line.split() for line in printed.splitlines() if line}
    assert rows[("stiff", "limit_excursion.max")][7] == "0"  # worst: never beyond
    assert float(rows[("soft", "limit_excursion.max")][7]) > 1.0
    assert "(!) soft: a joint left its position limits in 2/2 runs" in printed
    assert "(!) stiff" not in printed
    params, records = load_records(out)
    # Sample 1 of the soft PD rebuilt from its recorded plant; the excursion by hand.
    sc = load_scenario(scen)
    sc.lock(["joint2"])
    nominal = sc.nominal_robot()
    fm = np.array(records[1]["plant"]["mass_factors"])
    ff = np.array(records[1]["plant"]["friction_factors"])
    options = sc.simulate_options(1)
    res = simulate(
        nominal.perturbed(mass=fm - 1, friction=ff - 1),
        sc.make_controller("soft", nominal),
        sc.make_reference(),
        1.0,
        **options,
    )
    beyond = max(0.0, float(np.max(res.q[:, 0])) - np.pi, -np.pi - float(np.min(res.q[:, 0])))
    assert beyond > 1.0
    m = records[1]["runs"]["soft"]["metrics"]
    assert m["limit_excursion.joint1"] == pytest.approx(beyond, rel=1e-9)
    assert m["limit_excursion.max"] == m["limit_excursion.joint1"]
    for rec in records:
        assert rec["runs"]["stiff"]["metrics"]["limit_excursion.max"] == 0.0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controllers"]["soft"]["beyond_limits"] == 2
    assert summary["controllers"]["stiff"]["beyond_limits"] == 0
    assert summary["units"]["limit_excursion.max"] == "rad"
    md = (out / "summary.md").read_text()
    assert "**2 left the joint limits** (largest excursion" in md
    assert md.count("left the joint limits") == 1


def _triangle_arm(tmp_path) -> Path:
    """A two-joint arm whose second link breaks the triangle inequality by 3.5 %."""

    def joint(name, parent, child, z):
        limits = dict(lower=-2, upper=2, effort=40, velocity=3)
        return urdfs.joint(name, parent, child, xyz=f"0 0 {z}", axis="0 1 0", **limits)

    text = urdfs.robot(
        "tri",
        urdfs.link("base"),
        urdfs.link("l1", urdfs.inertial(2.0, "0 0 0.15", diag=(0.02, 0.02, 0.02))),
        urdfs.link("l2", urdfs.inertial(1.0, "0 0 0.15", diag=(0.01, 0.01, 0.0207))),
        joint("j1", "base", "l1", 0.1),
        joint("j2", "l1", "l2", 0.3),
    )
    return urdfs.write(tmp_path, "tri.urdf", text)


@pytest.mark.slow
def test_sweep_and_compare_take_repair_into_the_sweep_parameters(tmp_path):
    import re
    import warnings

    from fsmc_pin.errors import FsmcError
    from fsmc_pin.studies.compare import compare_plan
    from fsmc_pin.studies.scenarios import scenario_template

    urdf = _triangle_arm(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        text = scenario_template(str(urdf), repairs=["balance_inertia"], controllers=["pd"])
    # the file as a user would keep it for another machine: no repair inside
    text = re.sub(r"(?m)^repair = .*$", "", text)
    scenario = tmp_path / "tri.toml"
    scenario.write_text(text)
    with pytest.raises(ScenarioError, match="triangle inequality.*repair balance_inertia"):
        resolve_params(str(scenario), samples=2, duration=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        params = resolve_params(str(scenario), samples=2, duration=0.05, repair=["balance_inertia"])
        plan = compare_plan([str(scenario)], samples=2, duration=0.05, repair=["balance_inertia"])
    assert params["repair"] == ["balance_inertia"]
    assert plan[0]["params"]["repair"] == ["balance_inertia"]
    with pytest.raises(FsmcError, match="unknown; the repairs are"):
        resolve_params(str(scenario), samples=2, duration=0.05, repair=["balance"])
    # every worker rebuilds the repaired robot: the sweep runs to the end
    out = tmp_path / "sw"
    argv = ["-q", "sweep", str(scenario), "--samples", "2", "--duration", "0.05"]
    assert main([*argv, "--repair", "balance_inertia", "--out", str(out), "--workers", "2"]) == 0
    samples = [json.loads(ln) for ln in (out / "samples.jsonl").read_text().splitlines()]
    assert len(samples) == 2 and all(not s["runs"]["pd"].get("diverged") for s in samples)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["params"]["repair"] == ["balance_inertia"]
