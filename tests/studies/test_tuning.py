"""The tuning studies: the criterion and normalization on hand-made records, the smc_bl rule."""

import math

import numpy as np
import pytest

from fsmc_pin.studies import tuning
from fsmc_pin.studies.tuning import smc_bl


def _rec(iae, tv, hf, diverged=False):
    return {"diverged": diverged, "iae": iae, "chattering_index": tv, "hf_power_share": hf}


PD = _rec([2.0, 4.0], [10.0, 20.0], [0.01, 0.02])


def test_evaluate_normalizes_by_the_pd_per_joint():
    e = tuning.evaluate(_rec([1.0, 1.0], [20.0, 20.0], [0.1, 0.3]), PD)
    assert e["nIAE"] == pytest.approx((0.5 + 0.25) / 2)
    assert e["tv_ratio"] == pytest.approx(2.0)  # worst joint: 20 / 10
    assert e["hf_max"] == pytest.approx(0.3)
    assert e["admissible"]


@pytest.mark.parametrize(
    "tv, hf",
    [([10.0 * tuning.TV_RATIO_MAX * 1.01, 1.0], [0.0, 0.0]), ([1.0, 1.0], [0.0, 0.51])],
)
def test_evaluate_rejects_chattering(tv, hf):
    assert not tuning.evaluate(_rec([1.0, 1.0], tv, hf), PD)["admissible"]


def test_diverged_run_is_never_admissible():
    e = tuning.evaluate(_rec(None, None, None, diverged=True), PD)
    assert not e["admissible"] and math.isinf(e["nIAE"])


def _pt(name, n1, n2, tv1=1.0, tv2=1.0, ok=True):
    mk = lambda n, tv: {"nIAE": n, "tv_ratio": tv, "admissible": ok}  # noqa: E731
    return {"name": name, "per_arm": {"a": mk(n1, tv1), "b": mk(n2, tv2)}}


def test_choose_minimizes_the_worst_arm_among_admissible_points():
    pts = [
        _pt("low_on_a_only", 0.1, 0.9),  # worst 0.9
        _pt("balanced", 0.5, 0.6),  # worst 0.6: the choice
        _pt("chatters", 0.05, 0.05, ok=False),
    ]
    assert tuning.choose(pts)["name"] == "balanced"


def test_choose_breaks_ties_by_chattering_and_returns_none_if_nothing_fits():
    pts = [_pt("busier", 0.5, 0.5, tv2=2.5), _pt("calmer", 0.5, 0.5, tv2=1.5)]
    assert tuning.choose(pts)["name"] == "calmer"
    assert tuning.choose([_pt("x", 0.1, 0.1, ok=False)]) is None


def test_si_params_follow_the_documented_normalization():
    # paper_two_link gains: kp 55, kd 22, k 50 -> k/kd = 2.2727, k kp / kd^2 = 5.6818
    g = {"kp": 55.0, "kd": 22.0, "k": 50.0}
    p = {"sigma": 0.2, "delta": 100.0, "ds_cutoff_hz": 50.0, "ds_init": "zero", "sup_ratio": 3.0}
    q = tuning.si_params(p, g)
    assert q["s_scale"] == pytest.approx(0.455)
    assert q["ds_scale"] == pytest.approx(568.0)
    assert q["s_sup_scale"] == pytest.approx(1.36)
    assert (q["ds_cutoff_hz"], q["ds_init"]) == (50.0, "zero")
    assert "s_sup_scale" not in tuning.si_params({**p, "sup_ratio": 1.0}, g)


def test_gains_read_from_the_bundled_scenarios():
    assert tuning.gains("paper_scara") == {"kp": 500.0, "kd": 30.0, "k": 500.0}


# -- smc_bl stage: the boundary-layer width --------------------------------------


def test_phi_rule_is_rho_k_dt_over_m_min():
    # paper_two_link: 0.7 * 50 N m * 1 ms / 0.1495 kg m^2 = 0.2341 rad/s
    assert tuning.phi_rule(0.7, 50.0, 1e-3, 0.1495) == pytest.approx(0.234)
    # Per joint: the same layer gain K_j / phi_j = m_min / (rho dt) on every joint.
    phi = tuning.phi_rule(1.0, [10.0, 2.0], 1e-3, 0.02)
    assert phi == pytest.approx([0.5, 0.1])


def _two_link_m_min(q2):
    # Closed form of M(q) for the two-link arm with payload (docs/paper.md E7, see
    # tests/model/test_paper_arms.py): only cos(q2) enters.
    c2 = np.cos(q2)
    a11 = 0.2 + 0.2 + 0.25 + (1 + 0.25 + c2) + 0.5 * (2 + 2 * c2)
    a12 = 0.2 + (0.5 * c2 + 0.25) + 0.5 * (c2 + 1)
    a22 = 0.2 + 0.25 + 0.5
    tr, det = a11 + a22, a11 * a22 - a12**2
    return tr / 2 - np.sqrt(tr**2 / 4 - det)


def test_mass_scale_is_the_smallest_eigenvalue_along_the_run():
    # q(0) = 0 and qd2 = 0.4 + 0.1 cos t over 20 s: q2 covers {0} and [0.3, 0.5].
    q2 = np.concatenate([[0.0], np.linspace(0.3, 0.5, 2001)])
    expected = float(np.min(_two_link_m_min(q2)))
    assert tuning.mass_scale("paper_two_link") == pytest.approx(expected, rel=1e-6)


def test_bundled_smc_bl_widths_follow_the_chosen_rule():
    from fsmc_pin.studies.scenarios import bundled_scenarios, load_scenario

    checked = 0
    for name in bundled_scenarios():
        sc = load_scenario(name)
        if "smc_bl" not in sc.controllers:
            continue
        p = sc.controllers["smc_bl"]["params"]
        want = tuning.phi_rule(
            tuning.SMC_BL_RHO, p["k"], sc.simulation["dt"], tuning.mass_scale(sc)
        )
        assert p["phi"] == pytest.approx(want, rel=2e-3), name
        checked += 1
    assert checked >= 4


@pytest.mark.slow
def test_smc_bl_quick_study_writes_its_tables(tmp_path):
    study = tuning.run_smc_bl_study(tmp_path, quick=True, jobs=1, log=lambda m: None)
    assert [p["point"]["rho"] for p in study["points"]] == list(smc_bl.QUICK_SMC_BL_RHOS)
    assert study["chosen"]["rho"] in smc_bl.QUICK_SMC_BL_RHOS
    assert study["previous"][0]["point"] == {"phi": smc_bl.SMC_BL_PREVIOUS_PHI}
    # Only smc_bl and its PD reference ran: the FSMC and the SMC never do.
    assert {r["label"] for r in study["records"]} == {"smc_bl"}
    text = (tmp_path / "smc_bl.md").read_text()
    assert "## Grid" in text and "previous: phi = 0.05" in text
    assert (tmp_path / "smc_bl.json").stat().st_size > 0
