"""The tuning study's criterion and normalization, on hand-made records (no simulation)."""

import math

import pytest

from fsmc_pin import tuning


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
