"""Long runs: chunked grids, record_every with exact metrics, the memory guard."""

import numpy as np
import pytest

import fsmc_pin
from fsmc_pin.errors import InputError
from fsmc_pin.sim import recording
from fsmc_pin.sim.metrics import summary
from fsmc_pin.studies.scenarios import load_scenario


def _run(monkeypatch, chunk, **kw):
    monkeypatch.setattr(recording, "CHUNK_SAMPLES", chunk)
    sc = load_scenario("paper_two_link")
    kw.setdefault("duration", 3.0)
    return sc.run("fsmc", noise_std=(1e-4, 1e-3), seed=7, **kw)


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_chunks_are_invisible(monkeypatch, engine):
    # chunks of 700 samples (not a divisor of 3000) against one chunk for the whole run
    whole = _run(monkeypatch, 10**9, engine=engine)
    parts = _run(monkeypatch, 700, engine=engine)
    for name in ("t", "q", "v", "qd", "vd", "ad", "tau", "tau_cmd"):
        np.testing.assert_array_equal(getattr(parts, name), getattr(whole, name), err_msg=name)
    for name in whole.signals:
        np.testing.assert_array_equal(parts.signals[name], whole.signals[name], err_msg=name)
    assert parts.metadata["saturation"] == whole.metadata["saturation"]


def test_noise_is_the_whole_run_stream(monkeypatch):
    # The documented noise: rng = default_rng(seed); NQ then NV for the whole run.
    monkeypatch.setattr(recording, "CHUNK_SAMPLES", 333)
    stream = recording.NoiseStream((np.full(2, 0.1), np.full(2, 0.2)), 5, 1001, 2)
    got = [stream.draw(n) for n in (333, 333, 335)]
    rng = np.random.default_rng(5)
    nq = rng.standard_normal((1001, 2)) * 0.1
    nv = rng.standard_normal((1001, 2)) * 0.2
    np.testing.assert_array_equal(np.vstack([g[0] for g in got]), nq)
    np.testing.assert_array_equal(np.vstack([g[1] for g in got]), nv)


@pytest.mark.parametrize("every", [1, 7, 50])
def test_record_every_keeps_every_nth_sample_and_exact_metrics(monkeypatch, every):
    full = _run(monkeypatch, 900)
    part = _run(monkeypatch, 900, record_every=every)
    for name in ("t", "q", "v", "qd", "tau", "tau_cmd"):
        np.testing.assert_array_equal(getattr(part, name), getattr(full, name)[::every])
    for name in full.signals:
        np.testing.assert_array_equal(part.signals[name], full.signals[name][::every])
    exact = summary(full)
    got = part.metadata.get("metrics") if every > 1 else summary(part)
    for key, value in exact.items():
        np.testing.assert_allclose(got[key], value, rtol=1e-12, atol=1e-15, err_msg=key)
    assert part.metadata["simulate"]["record_every"] == every


def test_bad_record_every(two_link_robot):
    robot = two_link_robot
    ctrl = fsmc_pin.make_controller("pd", robot, kp=1.0, kd=1.0)
    ref = load_scenario("paper_two_link").make_reference()
    for bad in (0, -3, 2.5, True, "10"):
        with pytest.raises(InputError, match="record_every"):
            fsmc_pin.simulate(robot, ctrl, ref, 0.1, record_every=bad)
    with pytest.raises(InputError, match="record_every=1000.*only 100 samples"):
        fsmc_pin.simulate(robot, ctrl, ref, 0.1, record_every=1000)


def test_memory_guard_refuses_with_the_fix(monkeypatch, ur5_robot):
    monkeypatch.setattr(recording, "available_memory", lambda: 2 * 10**9)
    robot = ur5_robot
    ctrl = fsmc_pin.make_controller("pd", robot, kp=1.0, kd=1.0)
    ref = lambda t: (np.zeros(6), np.zeros(6), np.zeros(6))  # noqa: E731
    with pytest.raises(InputError, match=r"about .* GB .* use record_every=\d+") as exc:
        fsmc_pin.simulate(robot, ctrl, ref, 3600.0, check_reference=False)
    need = int(str(exc.value).split("record_every=")[1].split()[0])
    n_sig = sum(np.size(x) for x in ctrl.signals.values())
    assert recording.memory_estimate(3_600_000, need, 6, n_sig)["total"] <= 0.8 * 2e9
    assert recording.memory_estimate(3_600_000, need - 1, 6, n_sig)["total"] > 0.8 * 2e9
    # Ten hours: the torque the metrics need is more than there is, whatever is recorded.
    with pytest.raises(InputError, match="shorter duration"):
        fsmc_pin.simulate(robot, ctrl, ref, 36_000.0, check_reference=False, record_every=1000)


def test_one_hour_estimate_fits_in_one_gigabyte():
    est = recording.memory_estimate(3_600_000, 100, 6, 7 * 6)
    assert est["total"] < 1e9, est


def test_thinned_is_what_record_every_records(monkeypatch, tmp_path):
    # A run recorded whole, then thinned, equals the same run simulated with
    # record_every: the same samples, the whole run's metrics, through a file too.
    whole = _run(monkeypatch, 10**9, duration=1.0)
    direct = _run(monkeypatch, 10**9, duration=1.0, record_every=10)
    thin = recording.thinned(whole, 10)
    for name in ("t", "q", "v", "tau", "tau_cmd"):
        np.testing.assert_array_equal(getattr(thin, name), getattr(direct, name), err_msg=name)
    for name in direct.signals:
        np.testing.assert_array_equal(thin.signals[name], direct.signals[name], err_msg=name)
    assert thin.metadata["simulate"]["record_every"] == 10
    back = fsmc_pin.load_result(thin.save(tmp_path / "thin.npz"))
    exact, stored = summary(whole), direct.metrics()
    for key, value in back.metrics().items():
        np.testing.assert_allclose(value, exact[key], rtol=1e-12, err_msg=key)
        np.testing.assert_allclose(value, stored[key], rtol=1e-12, err_msg=key)
    assert recording.thinned(whole, 1) is whole
    with pytest.raises(InputError, match="every = 0"):
        recording.thinned(whole, 0)
