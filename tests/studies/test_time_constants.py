"""The rule's time constants: the FSMC's layer for every sliding family, the s' filter's study."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fsmc_pin import suggest_gains
from fsmc_pin.analysis.gains import gain_scales
from fsmc_pin.cli import main
from fsmc_pin.control import make_controller
from fsmc_pin.control.fsmc import S_SCALE_PER_GAIN
from fsmc_pin.control.gain_rule import (
    DS_CUTOFF_PER_BANDWIDTH,
    LAYER_RATE_PER_OMEGA,
    LAYER_WIDTH_PER_GAIN,
    boundary_layer,
    derivative_cutoff_hz,
    torque_gains,
)
from fsmc_pin.studies.tuning.time_constants import choose_ratio


def test_the_layer_width_is_the_fsmc_normalization():
    assert S_SCALE_PER_GAIN == LAYER_WIDTH_PER_GAIN
    assert LAYER_RATE_PER_OMEGA == pytest.approx(2.0 / LAYER_WIDTH_PER_GAIN)


def test_inside_the_layer_smc_bl_and_fuzzy_smc_have_the_same_gain_on_s(two_link_robot):
    # With s' = 0 (first sample, ds_init "zero") Table 1 is sat(s / s_scale): the fuzzy
    # term is (kr / s_scale) s = 5 kd s inside it, and smc_bl's k sat(s / phi) with the
    # rule's phi = 0.2 k / kd (the omega part wins at 0.5 Hz) is the same 5 kd s.
    robot = two_link_robot
    scales = gain_scales(robot, bandwidth=0.5, dt=1e-3)
    _, kd = torque_gains(scales)
    bl = make_controller("smc_bl", robot, **suggest_gains(robot, "smc_bl", scales=scales))
    fz = make_controller("fuzzy_smc", robot, **suggest_gains(robot, "fuzzy_smc", scales=scales))
    np.testing.assert_allclose(bl.phi, 0.2 * bl.k / kd, rtol=1e-12)
    q = np.array([0.1, -0.2])
    e = np.array([1e-5, -2e-5])  # a small error: s inside both layers
    zero = np.zeros(2)
    bl(0.0, q, zero, q + e, zero, zero)
    fz(0.0, q, zero, q + e, zero, zero)
    s_bl, s_fz = bl.signals["s"], fz.signals["s"]
    assert np.all(np.abs(s_bl) < bl.phi) and np.all(np.abs(s_fz) < fz.s_scale)
    np.testing.assert_allclose(bl.signals["u_r"] / s_bl, 5 * kd, rtol=1e-9)
    np.testing.assert_allclose(np.abs(fz.signals["u_r"] / s_fz), 5 * kd, rtol=1e-9)


def test_the_layer_is_never_narrower_than_the_sample_time_floor(two_link_robot):
    for bw in (0.5, 3.0, 50.0):
        scales = gain_scales(two_link_robot, bandwidth=bw, dt=1e-3)
        k = np.array([40.0, 10.0])
        floor = boundary_layer(k, scales, rate_per_omega=None)
        phi = boundary_layer(k, scales)
        want = np.maximum(
            floor, k / (LAYER_RATE_PER_OMEGA * scales.bandwidth_rad_s * scales.inertia_max)
        )
        np.testing.assert_allclose(phi, want, rtol=1e-12)
    # at 50 Hz the omega part is below the floor on this arm: the floor decides
    np.testing.assert_allclose(phi, floor, rtol=1e-12)


def test_the_filter_cut_off_follows_the_bandwidth_and_stays_below_nyquist(two_link_robot):
    scales = gain_scales(two_link_robot, bandwidth=2.0, dt=1e-3)
    assert derivative_cutoff_hz(scales) == pytest.approx(DS_CUTOFF_PER_BANDWIDTH * 2.0)
    assert derivative_cutoff_hz(scales, 10.0) == pytest.approx(20.0)
    assert derivative_cutoff_hz(scales, 1e6) == pytest.approx(450.0)  # 0.45 / dt
    fsmc = suggest_gains(two_link_robot, "fsmc", scales=scales)
    assert fsmc["ds_cutoff_hz"] == pytest.approx(DS_CUTOFF_PER_BANDWIDTH * 2.0)


def _rec(arm, bw, ratio, iae, controller="fsmc", diverged=False):
    return {
        "arm": arm,
        "bandwidth_hz": bw,
        "controller": controller,
        "family": "filter",
        "ratio": ratio,
        "diverged": diverged,
        "iae": iae,
    }


def test_choose_ratio_takes_the_smallest_n_from_which_every_case_passes():
    ratios = (1.0, 2.0, 3.0, 5.0)
    recs = [_rec("a", 1.0, None, [1.0, 1.0]), _rec("b", 1.0, None, [2.0])]
    recs += [_rec("a", 1.0, n, [1.05, 1.0]) for n in ratios]  # passes everywhere
    # b: fails at 1, passes at 2, fails at 3 (worst joint 1.2 > 1.1), passes at 5
    recs += [_rec("b", 1.0, n, [2.0 * f]) for n, f in zip(ratios, (1.5, 1.0, 1.2, 1.0))]
    c = choose_ratio(recs, "filter", ratios)
    assert c["chosen"] == 5.0  # 2 passes but 3 above it does not
    assert c["per_arm"] == {"a": {1.0: 1.0}, "b": {1.0: 5.0}}
    assert c["cells"][(3.0, 1.0)] == pytest.approx(1.2)
    # a diverged run fails; a case whose reference diverged is left out
    recs[-1] = _rec("b", 1.0, 5.0, None, diverged=True)
    assert choose_ratio(recs, "filter", ratios)["chosen"] is None
    recs[1] = _rec("b", 1.0, None, None, diverged=True)
    c = choose_ratio(recs, "filter", ratios)
    assert c["chosen"] == 1.0 and c["excluded"] == [("b", 1.0, "fsmc")]
    assert math.isnan(c["cells"].get((9.0, 1.0), math.nan))


@pytest.mark.slow
def test_the_quick_stage_writes_its_report(tmp_path, capsys):
    out = tmp_path / "tc"
    assert main(["tune", "--stage", "time_constants", "--quick", "--out", str(out)]) == 0
    study = json.loads((out / "time_constants.json").read_text())
    assert study["format"] == "fsmc_pin.tuning.time_constants/1"
    assert set(study["chosen"]) == {"layer", "filter"}
    # one arm, one bandwidth, 5 controllers, the reference and two ratios each
    assert len(study["records"]) == 5 * 3
    md = (out / "time_constants.md").read_text()
    assert "**Chosen: n =" in md and "Not chosen here" in md
    assert "chosen:" in capsys.readouterr().out


def test_the_stage_refuses_options_of_other_stages(tmp_path, capsys):
    code = main(["tune", "--stage", "time_constants", "--figure", "x.png", "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["fsmc-pin tune: error: --figure: not an option of --stage time_constants"]
