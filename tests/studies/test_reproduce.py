"""``fsmc-pin reproduce``: the files it writes, and numbers recomputed from its saved runs.

The IAE, effort and chattering index of the JSON tables are recomputed here
from the saved ``.npz`` runs with plain numpy (trapezoid rule written out,
not through fsmc_pin.sim.metrics), so a wrong bookkeeping in the study
(a run filed under the wrong controller, a metric on the wrong array) fails.
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fsmc_pin.studies import reproduce as rp
from fsmc_pin.studies.reproduce.runs import scenario_for


def _trapz(t, y):
    return np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)[:, None], axis=0)


def _saved_iae(path):
    """IAE of a saved run: recomputed if kept whole, else the whole run's stored metrics."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["metadata_json"]))
        if meta["simulate"]["record_every"] == 1:
            return _trapz(z["t"], np.abs(z["qd"] - z["q"]))
        return meta["metrics"]["iae"]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    # `fsmc-pin reproduce --quick` from a fresh folder: the default DIR; progress asked
    # for, since stderr is a pipe here (tests/core/test_logging.py: none unless asked).
    cwd = tmp_path_factory.mktemp("fresh")
    proc = subprocess.run(
        [sys.executable, "-m", "fsmc_pin.cli", "--progress", "reproduce", "--quick"],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return cwd / "reproduction", proc


@pytest.mark.slow
def test_quick_writes_every_file(quick_run):
    out, proc = quick_run
    for name in (
        "table3.md",
        "table3.json",
        "context.md",
        "context.json",
        "claims.md",
        "claims.json",
        "sensitivity.md",
        "sensitivity.json",
        "vs_boundary_layer.md",
        "vs_boundary_layer.json",
        "report.md",
        "summary.json",
        "two_link_animation.html",
        "scara_animation.html",
    ):
        assert (out / name).stat().st_size > 0, name
    pngs = [
        "fig4_two_link_joint1.png",
        "fig5_two_link_joint2.png",
        "fig_scara_joint1.png",
        "fig_scara_joint2.png",
        "fig_scara_joint3.png",
        "fig_kr_two_link.png",
        "fig_kr_scara.png",
        "fig_iae.png",
    ]
    for name in pngs:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    report = (out / "report.md").read_text()
    for name in pngs:
        assert f"]({name})" in report
    # Progress went to stderr, the tables to stdout.
    assert "1/" in proc.stderr and "figures" in proc.stderr
    assert "| robot | joint | IAE FSMC | IAE SMC" in proc.stdout
    assert "| claim |" in proc.stdout


def _check_saved_metrics(c, z, meta):
    """The table's metrics ``c`` against the saved run: recomputed when it was kept whole;
    else (stored at STORE_DT) its stored whole-run metrics, and the recorded samples agree."""
    t, q, qd, tau = z["t"], z["q"], z["qd"], z["tau"]
    every = meta["simulate"]["record_every"]
    if every == 1:
        np.testing.assert_allclose(c["iae"], _trapz(t, np.abs(qd - q)), rtol=1e-10)
        np.testing.assert_allclose(c["effort"], _trapz(t, tau**2), rtol=1e-10)
        tv = np.abs(np.diff(tau, axis=0)).sum(axis=0) / (t[-1] - t[0])
        np.testing.assert_allclose(c["chattering_index"], tv, rtol=1e-10)
        return
    assert np.diff(t) == pytest.approx(rp.STORE_DT)
    assert every * meta["simulate"]["dt"] == pytest.approx(rp.STORE_DT)
    for key in ("iae", "effort", "chattering_index"):
        np.testing.assert_allclose(c[key], meta["metrics"][key], rtol=1e-12, err_msg=key)
    # the 100 Hz samples are those of the run: their IAE is the run's to a few per cent
    np.testing.assert_allclose(c["iae"], _trapz(t, np.abs(qd - q)), rtol=0.05)


def test_json_metrics_equal_those_recomputed_from_the_saved_runs(quick_run):
    out, _ = quick_run
    checked = whole = 0
    for table in ("table3.json", "context.json"):
        data = json.loads((out / table).read_text())
        for key, rob in data["robots"].items():
            for label, c in rob["controllers"].items():
                assert c["diverged"] is None, (key, label)
                with np.load(out / c["file"], allow_pickle=False) as z:
                    meta = json.loads(str(z["metadata_json"]))
                    assert meta["controller"]["name"] == label
                    assert meta["reproduce"]["robot"] == key
                    assert meta["reproduce"]["plant"] == "perturbed"
                    assert z["t"][-1] == pytest.approx(rp.QUICK_DURATION)
                    _check_saved_metrics(c, z, meta)
                whole += meta["simulate"]["record_every"] == 1
                checked += 1
    n_controllers = len(rp.MAIN_CONTROLLERS) + len(rp.CONTEXT_CONTROLLERS)
    assert checked == 2 * n_controllers
    assert whole == 2 * len(rp.MAIN_CONTROLLERS)  # the figures' runs are kept whole
    # Every run of the study (sensitivity included) is on disk with its IAE.
    summary = json.loads((out / "summary.json").read_text())
    for run in summary["runs"]:
        with np.load(out / run["file"], allow_pickle=False) as z:
            meta = json.loads(str(z["metadata_json"]))
            _check_saved_metrics(run, z, meta) if "effort" in run else None
            stored = meta.get("metrics", {}).get("iae")
            iae = _trapz(z["t"], np.abs(z["qd"] - z["q"])) if stored is None else stored
        np.testing.assert_allclose(run["iae"], iae, rtol=1e-10)


def test_claims_follow_from_the_saved_runs(quick_run):
    out, _ = quick_run
    claims = json.loads((out / "claims.json").read_text())["claims"]
    assert list(claims) == list(rp.CLAIMS)
    for c in claims.values():
        v = c["verdict"]
        assert v in ("confirmed", "refuted") or v.startswith("depends on "), v
    table = json.loads((out / "table3.json").read_text())["robots"]
    for key in rp.ROBOTS:
        f, s = table[key]["controllers"]["fsmc"], table[key]["controllers"]["smc"]
        with np.load(out / f["file"]) as zf, np.load(out / s["file"]) as zs:
            iae_f = _trapz(zf["t"], np.abs(zf["qd"] - zf["q"]))
            iae_s = _trapz(zs["t"], np.abs(zs["qd"] - zs["q"]))
        assert claims["iae"]["per_robot"][key]["holds"] == bool(np.all(iae_f < iae_s))
    # The sensitivity table has the baseline and the payload / Coulomb variants.
    sens = json.loads((out / "sensitivity.json").read_text())["sensitivity"]
    variants = {(row["variant"], row["robot"]) for row in sens}
    assert {("baseline", "two_link"), ("baseline", "scara")} <= variants
    assert ("mp=1", "two_link") in variants and ("Fc=1.2", "scara") in variants
    assert {("dt=0.1ms", "two_link"), ("dt=0.1ms", "scara")} <= variants


def test_boundary_layer_comparison_and_fast_rate_runs_follow_from_the_saved_runs(quick_run):
    out, _ = quick_run
    bl = json.loads((out / "vs_boundary_layer.json").read_text())["vs_boundary_layer"]
    table = json.loads((out / "context.json").read_text())["robots"]
    t3 = json.loads((out / "table3.json").read_text())["robots"]
    for key in rp.ROBOTS:
        f = t3[key]["controllers"]["fsmc"]
        b = table[key]["controllers"]["smc_bl"]
        ratio = np.array(_saved_iae(out / f["file"])) / np.array(_saved_iae(out / b["file"]))
        np.testing.assert_allclose(bl[key]["iae_ratio"], ratio, rtol=1e-10)
        assert bl[key]["fsmc_better_iae"] == bool(np.all(ratio < 1))
    # The 10 kHz runs are sampled at 0.1 ms, with the controller built at that rate.
    summary = json.loads((out / "summary.json").read_text())
    fast = [r for r in summary["runs"] if r["dt"] == rp.FAST_DT]
    assert {r["label"] for r in fast} == set(rp.FAST_CONTROLLERS)
    assert {r["robot"] for r in fast} == set(rp.ROBOTS)
    for run in fast:
        with np.load(out / run["file"], allow_pickle=False) as z:
            meta = json.loads(str(z["metadata_json"]))
            assert np.diff(z["t"]) == pytest.approx(rp.STORE_DT)  # stored at 100 Hz
        assert meta["simulate"]["dt"] == pytest.approx(rp.FAST_DT)
        assert meta["simulate"]["record_every"] == round(rp.STORE_DT / rp.FAST_DT)
        if "dt" in meta["controller"].get("params", {}):
            assert meta["controller"]["params"]["dt"] == pytest.approx(rp.FAST_DT)


def test_fast_substeps_keep_the_integration_step():
    # SCARA: 8 RK4 steps per 1 ms sample -> 0.125 ms; at 0.1 ms one step is finer.
    assert rp.fast_substeps(1e-3, 8, 1e-4) == 1
    assert rp.fast_substeps(1e-3, 1, 1e-4) == 1
    assert rp.fast_substeps(1e-3, 20, 1e-4) == 2  # 0.05 ms steps need 2 per 0.1 ms


def test_settling_time_of_an_exponential():
    # |e| = exp(-t) stays below b from t = -ln b on: the first grid point after.
    t = np.linspace(0.0, 5.0, 5001)
    e = np.exp(-t)[:, None] * np.array([1.0, -1.0])
    ts = rp.settling_time(t, e, 0.1)
    assert ts == pytest.approx([-math.log(0.1)] * 2, abs=1.5e-3)
    assert rp.settling_time(t, 0.01 * np.ones_like(t), 0.1)[0] == 0.0
    assert math.isinf(rp.settling_time(t, np.cos(t), 0.1)[0])  # |cos 5| > 0.1 at the end


def _m(iae, settle, eff_late, eff_start, hf, ci=(1.0, 1.0)):
    return {
        "iae": list(iae),
        "settling_time": list(settle),
        "effort_late": list(eff_late),
        "effort_start": list(eff_start),
        "hf_power_share_late": list(hf),
        "chattering_index_late": list(ci),
    }


def test_claim_rules_on_hand_made_metrics():
    th = dict(rp.CLAIM_THRESHOLDS, effort_tol=0.2, hf_max=0.05, robust_max=1.2)
    fsmc = _m([1.0, 2.0], [0.5, None], [110.0, 85.0], [500.0, 10.0], [0.01, 0.04])
    smc = _m([1.5, 2.5], [0.7, None], [100.0, 100.0], [50.0, 10.0], [0.9, 0.9])
    nominal = _m([1.0, 1.4], [0.1, 0.1], [1, 1], [1, 1], [0, 0])
    c = rp.evaluate_claims(fsmc, smc, nominal, th)
    assert c["iae"]["holds"] is True
    assert c["response"]["holds"] is True  # earlier on joint 1; both never on joint 2
    assert c["effort"]["holds"] is True  # +10 %, -15 % after the start; start ignored
    assert c["chattering"]["holds"] is True
    assert c["robust"]["holds"] is False  # IAE sum 3.0 / 2.4 = 1.25 > 1.2
    assert c["robust"]["numbers"]["robust_ratio_fsmc"] == pytest.approx(1.25)
    worse = _m([1.0, 2.6], [0.8, 0.2], [130.0, 85.0], [1, 1], [0.01, 0.06])
    c = rp.evaluate_claims(worse, smc, nominal, th)
    assert c["iae"]["holds"] is False
    assert c["response"]["holds"] is False
    assert c["effort"]["holds"] is False
    assert c["chattering"]["holds"] is False


def test_variant_plants():
    base = scenario_for(rp.RunSpec("two_link", "smc"))
    m_base = sum(base.nominal_robot().model.inertias[i].mass for i in range(1, 3))
    for mp in (0.0, 1.0):
        sc = scenario_for(rp.RunSpec("two_link", "smc", payload=mp))
        m = sum(sc.nominal_robot().model.inertias[i].mass for i in range(1, 3))
        assert m - m_base == pytest.approx(mp - 0.5, abs=1e-12)
    sc = scenario_for(rp.RunSpec("scara", "smc", coulomb=1.2))
    assert sc.plant().coulomb == pytest.approx([1.2 * 1.14] * 3)
    sc = scenario_for(rp.RunSpec("scara", "smc", plant="nominal"))
    nom, plant = sc.nominal_robot(), sc.plant()
    q = np.array([0.3, -0.2, 0.1])
    np.testing.assert_allclose(plant.mass_matrix(q), nom.mass_matrix(q), rtol=1e-14)
    np.testing.assert_allclose(plant.coulomb, nom.coulomb)


def test_beyond_the_paper_answers_from_the_numbers(monkeypatch):
    # Synthetic summary: 'a' is model-free, smooth and better everywhere; 'b' chatters;
    # 'c' is worse on one SCARA joint; 'ctc' is model-based. Only 'a' passes.
    from fsmc_pin.studies.reproduce import beyond as repro_beyond

    def ctrl(iae, hf):
        return {"iae": iae, "hf_power_share_late": hf}

    smc = {"two_link": ctrl([1.0, 1.0], [0.9, 0.9]), "scara": ctrl([1.0, 1.0, 1.0], [0.9] * 3)}
    runs = {
        "a": ([0.5, 0.5], [0.5, 0.5, 0.5], 0.01),
        "b": ([0.5, 0.5], [0.5, 0.5, 0.5], 0.2),
        "c": ([0.5, 0.5], [0.5, 0.5, 1.5], 0.01),
        "ctc": ([0.5, 0.5], [0.5, 0.5, 0.5], 0.01),
    }
    robots = {k: {"controllers": {"smc": smc[k]}} for k in ("two_link", "scara")}
    for label, (two, scara, hf) in runs.items():
        robots["two_link"]["controllers"][label] = ctrl(two, [hf, hf])
        robots["scara"]["controllers"][label] = ctrl(scara, [hf] * 3)
    summary = {"robots": robots, "thresholds": {"hf_max": 0.05, "t_start": 1.0}}
    monkeypatch.setattr(repro_beyond, "_model_based", lambda key, label: label == "ctc")
    rows = {r["controller"]: r for r in repro_beyond.beyond_rows(summary)}
    assert set(rows) == set(runs)
    assert repro_beyond.beyond_answer(rows.values()) == ["a"]
    assert rows["c"]["iae_ratio"]["scara"] == [0.5, 0.5, 1.5]
    text = repro_beyond.render_beyond(summary)
    assert "**Yes**: `a` is model-free" in text and "`c`" in text


def test_the_full_plan_is_hashable_and_has_the_active_s_prime_variant():
    # Every spec keys the records (a dict), the per-joint ds_scale of `ds_active` included.
    specs = rp.plan_runs()
    assert len(set(specs)) == len(specs)
    active = [s for s in specs if s.variant == "ds_active"]
    assert {s.robot for s in active} == set(rp.ROBOTS)
    for s in active:
        ((name, value),) = s.params
        assert name == "ds_scale" and len(value) == (2 if s.robot == "two_link" else 3)
