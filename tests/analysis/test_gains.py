"""The blind gain rule: closed forms on a one-joint arm, every rule, the `gains` command."""

from __future__ import annotations

import dataclasses
import inspect
import json
import math
import re
import sys
import warnings

import numpy as np
import pytest

from fsmc_pin import load_robot, suggest_gains
from fsmc_pin.analysis.gains import gain_scales, has_gain_rule
from fsmc_pin.cli import main
from fsmc_pin.control import Controller, available_controllers, make_controller
from fsmc_pin.control.gain_rule import (
    BOUNDARY_LAYER_RHO,
    DS_CUTOFF_PER_BANDWIDTH,
    LAYER_RATE_PER_OMEGA,
    MODEL_ERROR,
    boundary_layer,
)
from fsmc_pin.errors import GainError, InputError
from fsmc_pin.studies.scenarios import load_scenario
from tests.support import urdfs
from tests.support.two_link_scenario import two_link_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

# One revolute joint about y, its body's centre of mass c = 0.5 m along x:
# M = Iyy + m c^2 (constant), G(q) = m g c cos(q), no Coriolis term.
MASS, C, IYY, VLIM = 2.0, 0.5, 0.01, 2.0


@pytest.fixture(scope="module")
def one_joint(tmp_path_factory):
    text = urdfs.one_joint("0 1 0", mass=MASS, com=C, inertia=IYY, velocity=VLIM)
    path = urdfs.write(tmp_path_factory.mktemp("arm"), "one_joint.urdf", text)
    return load_robot(str(path)).with_friction(viscous=0.3, coulomb=0.2)


def test_scales_of_a_one_joint_arm_are_its_closed_forms(one_joint):
    s = gain_scales(one_joint, bandwidth=2.0, dt=1e-3)
    inertia = IYY + MASS * C**2
    assert s.bandwidth_rad_s == pytest.approx(4 * math.pi)
    np.testing.assert_allclose(s.inertia_max, [inertia], rtol=1e-12)
    np.testing.assert_allclose(s.inertia_min, [inertia], rtol=1e-12)
    assert s.eig_min == pytest.approx(inertia, rel=1e-12)
    # max |m g c cos q| over [-1, 1] is at q = 0, approached by the samples.
    np.testing.assert_allclose(s.gravity_max, [MASS * 9.81 * C], rtol=1e-4)
    np.testing.assert_allclose(s.friction_max, [0.3 * VLIM + 0.2], rtol=1e-12)
    np.testing.assert_allclose(s.coriolis_max, [0.0], atol=1e-12)


def test_suggested_gains_on_a_one_joint_arm_are_the_closed_form(one_joint):
    bw, dt = 2.0, 1e-3
    w = 2 * math.pi * bw
    inertia = IYY + MASS * C**2
    g = MASS * 9.81 * C
    h = 0.3 * VLIM + 0.2
    got = {n: suggest_gains(one_joint, n, bandwidth=bw, dt=dt) for n in ("pd", "ctc", "smc_bl")}
    assert got["pd"]["kp"] == pytest.approx(inertia * w**2, rel=1e-12)
    assert got["pd"]["kd"] == pytest.approx(2 * inertia * w, rel=1e-12)
    assert got["ctc"] == pytest.approx({"kp": w**2, "kd": 2 * w}, rel=1e-12)
    k = h + MODEL_ERROR * g
    assert got["smc_bl"]["k"] == pytest.approx(k, rel=1e-4)
    # The wider of the layer at n omega on the inertia and the sample-time floor.
    phi = max(BOUNDARY_LAYER_RHO * k * dt / inertia, k / (LAYER_RATE_PER_OMEGA * w * inertia))
    assert got["smc_bl"]["phi"] == pytest.approx(phi, rel=1e-4)
    fsmc = suggest_gains(one_joint, "fsmc", bandwidth=bw, dt=dt)
    assert fsmc["k"] == pytest.approx(g + h, rel=1e-4)
    assert fsmc["ds_cutoff_hz"] == pytest.approx(DS_CUTOFF_PER_BANDWIDTH * bw, rel=1e-12)
    assert suggest_gains(one_joint, "fuzzy_smc", bandwidth=bw)["kr"] == pytest.approx(fsmc["k"])
    assert "dt" not in got["pd"]


@pytest.mark.parametrize("bw", [0.5, 3.0, 12.0])
def test_ctc_error_dynamics_have_the_requested_bandwidth(one_joint, bw):
    p = suggest_gains(one_joint, "ctc", bandwidth=bw)
    w = 2 * math.pi * bw
    # s^2 + kd s + kp = (s + omega)^2: a double pole at -omega (critically damped).
    assert p["kd"] / 2 == pytest.approx(w, rel=1e-12)
    assert p["kd"] ** 2 - 4 * p["kp"] == pytest.approx(0.0, abs=1e-9 * p["kp"])
    assert -p["kd"] / 2 + math.sqrt(max(p["kd"] ** 2 / 4 - p["kp"], 0.0)) == pytest.approx(-w)


def test_every_controller_with_a_rule_gets_gains_that_build_it(two_link_robot):
    robot = two_link_robot
    with_rule = [i for i in available_controllers() if has_gain_rule(i.cls)]
    assert {"pd", "pd_gravity", "ctc", "smc", "smc_bl", "fsmc", "fuzzy_smc"} <= {
        i.name for i in with_rule
    }
    scales = gain_scales(robot)
    for info in with_rule:
        params = suggest_gains(robot, info.name, scales=scales)
        assert params, info.name
        for value in params.values():
            assert np.all(np.isfinite(np.asarray(value, dtype=float))), info.name
        make_controller(info.name, robot, **params)


class NoRule(Controller):
    name = "no_rule"

    def _compute(self, t, q, v, qd, vd, ad):
        return np.zeros(self.n)


class BadRule(NoRule):
    name = "bad_rule"

    @classmethod
    def suggest_params(cls, scales):
        return {"kq": 1.0}


def test_a_controller_without_a_rule_is_a_gain_error_naming_it(two_link_robot):
    robot = two_link_robot
    with pytest.raises(GainError, match="controller 'no_rule'.*suggest_params"):
        suggest_gains(robot, NoRule)
    with pytest.raises(GainError, match="controller 'bad_rule'.*'kq'"):
        suggest_gains(robot, BadRule)


def test_gains_toml_parses_and_builds_every_controller(capsys, tmp_path, two_link_robot):
    assert main(["gains", "two_link_payload", "--toml"]) == 0
    text = capsys.readouterr().out
    tables = tomllib.loads(text)["controllers"]
    ruled = [i for i in available_controllers() if has_gain_rule(i.cls)]
    # One table per controller with a rule, keyed by its registry name (Controller.name).
    assert set(tables) == {i.cls.name for i in ruled} >= {"pd", "ctc", "smc_bl", "fsmc"}
    robot = two_link_robot
    for label, table in tables.items():
        table = dict(table)
        spec = table.pop("controller")
        make_controller(spec, robot, label=label, **table)
    # The same text is a scenario's [controllers]: it loads and every table builds.
    path = tmp_path / "gains.toml"
    path.write_text(two_link_scenario(name="g", description="g", duration=0.05, controllers=text))
    sc = load_scenario(path)
    assert list(sc.controllers) == list(tables)
    for label in sc.controllers:
        sc.make_controller(label)


def test_gain_scales_name_their_unit_and_the_old_name_is_a_deprecated_alias(one_joint, monkeypatch):
    from fsmc_pin.control import gain_rule

    s = gain_scales(one_joint, bandwidth=2.0)
    assert s.bandwidth_rad_s == pytest.approx(4 * math.pi)  # omega [rad/s] of 2 Hz
    monkeypatch.setattr(gain_rule, "_BANDWIDTH_WARNED", False)
    with pytest.warns(DeprecationWarning, match="bandwidth_rad_s"):
        assert s.bandwidth == s.bandwidth_rad_s
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per process
        assert s.bandwidth == s.bandwidth_rad_s


def test_every_gain_scales_field_is_documented_with_its_unit():
    from fsmc_pin.control.gain_rule import GainScales

    doc = inspect.getdoc(GainScales).split("Attributes\n----------\n", 1)[1]
    entries = {}
    for block in re.split(r"\n(?=\S)", doc.strip()):
        head, _, text = block.partition("\n")
        for name in head.split(":")[0].split(","):
            entries[name.strip()] = text
    for field in dataclasses.fields(GainScales):
        assert field.name in entries, field.name
        assert re.search(r"\[[^\]]+\]", entries[field.name]), f"{field.name}: no [unit]"
    assert "[rad/s]" in entries["bandwidth_rad_s"]


def test_gains_table_json_and_bad_inputs(capsys):
    assert main(["gains", "ur5", "-c", "ctc", "-c", "pd", "--bandwidth", "2"]) == 0
    out = capsys.readouterr().out
    assert "ctc" in out and "kp" in out and "1/s^2" in out
    assert main(["gains", "two_link_payload", "--json", "-c", "smc_bl"]) == 0
    import json

    doc = json.loads(capsys.readouterr().out)
    assert set(doc["controllers"]) == {"smc_bl"} and doc["bandwidth_hz"] > 0
    for argv, what in (
        (["gains", "ur5", "-c", "nope"], "unknown controller 'nope'"),
        (["gains", "ur5", "--bandwidth", "0"], "--bandwidth"),
        (["gains", "ur5", "--dt", "-1"], "--dt"),
        (["gains", "no_such_robot"], "no_such_robot"),
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and what in err[0] and err[0].startswith("fsmc-pin gains: error:")


@pytest.mark.slow
def test_tdc_inertia_estimate_contracts_inside_the_sampled_loop_bound(one_joint, two_link_robot):
    # Mbar = c diag(I_min), c = B / (1/(1+e) + 1/(1-e)) on one joint of constant M, with
    # B = 4 / (2 + kd dt) the sampled TDC loop's bound on mu (B = 2 would minimize the worst
    # spectral radius of I - M_plant^-1 Mbar over plants up to MODEL_ERROR lighter or
    # heavier); on two joints a brute-force minimax over c lies within B / 2 of the rule's.
    e, dt = MODEL_ERROR, 1e-3
    one = gain_scales(one_joint, bandwidth=3.0, dt=dt)
    bound = 4.0 / (2.0 + 2.0 * one.bandwidth_rad_s * dt)
    c_one = bound / (1.0 / (1.0 + e) + 1.0 / (1.0 - e))
    np.testing.assert_allclose(
        suggest_gains(one_joint, "tdc")["mbar"], c_one * one.inertia_min, rtol=1e-9
    )
    # the lighter plant's mu = c / (1 - e) stays below the bound
    assert c_one / (1.0 - e) < bound
    robot = two_link_robot
    s = gain_scales(robot, samples=200)
    mbar = np.asarray(suggest_gains(robot, "tdc", scales=s)["mbar"])
    rng = np.random.default_rng(0)
    lo, hi = robot.position_limits
    Ms = [robot.mass_matrix(robot.configuration(rng.uniform(lo, hi))) for _ in range(200)]
    D = np.diag(s.inertia_min)

    def mus(c):
        return np.concatenate([np.linalg.eigvals(c * np.linalg.solve(f * M, D)).real
                               for M in Ms for f in (1.0 - e, 1.0 + e)])  # fmt: skip

    def worst(c):
        return np.abs(1.0 - mus(c)).max()

    cs = np.linspace(0.05, 1.0, 400)
    best = cs[np.argmin([worst(c) for c in cs])]
    c_rule = float(mbar[0] / s.inertia_min[0])
    np.testing.assert_allclose(mbar, c_rule * s.inertia_min, rtol=1e-12)
    assert abs(c_rule - bound / 2 * best) < 0.02 and worst(c_rule) < 1.0
    assert mus(c_rule).max() < 4.0 / (2.0 + 2.0 * s.bandwidth_rad_s * s.dt)


def test_gains_velocity_limit_sets_the_sampled_speeds(capsys):
    # |N(q, v) v| is quadratic in v and the draws are the same (same seed, scaled box):
    # halving the velocity box quarters the Coriolis bound exactly; the FSMC's k is
    # gravity + friction + Coriolis (gain_rule.model_free_bound).
    def scales_and_k(*extra):
        argv = ["gains", "two_link_payload", "-c", "fsmc", "--json", *extra]
        assert main(argv) == 0
        doc = json.loads(capsys.readouterr().out)
        return doc["scales"], np.asarray(doc["controllers"]["fsmc"]["k"], dtype=float)

    full, _ = scales_and_k("--velocity-limit", "1.0")
    half, k = scales_and_k("--velocity-limit", "0.5")
    np.testing.assert_allclose(half["coriolis_max"], 0.25 * np.asarray(full["coriolis_max"]))
    np.testing.assert_allclose(half["velocity_limit"], [0.5, 0.5])
    expect = np.add(half["gravity_max"], half["friction_max"]) + half["coriolis_max"]
    np.testing.assert_allclose(k, expect, rtol=1e-12)
    assert main(["gains", "two_link_payload", "--velocity-limit", "1,2,3"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--velocity-limit 1,2,3" in err and "2 values" in err


def test_a_disturbance_bound_is_added_to_every_switching_gain(one_joint):
    plain = gain_scales(one_joint, bandwidth=2.0)
    bound = gain_scales(one_joint, bandwidth=2.0, disturbance_bound=0.25)
    np.testing.assert_allclose(bound.disturbance_max, [0.25])
    assert plain.disturbance_max is None
    for name, key in (("smc", "k"), ("smc_bl", "k"), ("ismc", "k"), ("fsmc", "k")):
        a = np.asarray(suggest_gains(one_joint, name, scales=plain)[key], dtype=float)
        b = np.asarray(suggest_gains(one_joint, name, scales=bound)[key], dtype=float)
        np.testing.assert_allclose(b - a, 0.25, rtol=1e-9, err_msg=name)
    for bad in (-1.0, float("nan"), [1.0, 2.0], "x"):
        with pytest.raises(InputError, match="disturbance bound"):
            gain_scales(one_joint, disturbance_bound=bad)


def test_gains_cli_takes_a_disturbance_bound(capfd):
    capfd.readouterr()
    assert main(["gains", "two_link_payload", "-c", "smc", "--json"]) == 0
    plain = json.loads(capfd.readouterr().out)
    argv = ["gains", "two_link_payload", "-c", "smc", "--json", "--disturbance-bound", "5"]
    assert main(argv) == 0
    doc = json.loads(capfd.readouterr().out)
    assert doc["disturbance_bound"] == [5.0, 5.0]
    k0, k1 = plain["controllers"]["smc"]["k"], doc["controllers"]["smc"]["k"]
    np.testing.assert_allclose(np.asarray(k1) - np.asarray(k0), 5.0, rtol=1e-6)
    assert main(["gains", "two_link_payload", "--disturbance-bound", "-3"]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--disturbance-bound -3" in err[0]


def test_the_boundary_layer_holds_the_sampled_bound_in_every_direction(ur5_robot):
    # ur5: joints of unlike inertias (I_min from 0.017 to 1.25 kg m^2). With phi_i =
    # rho k_i dt / m_i, m = GainScales.layer_inertia, dt M(q)^-1 diag(k / phi) has every
    # eigenvalue at most 1 / rho on poses the rule never sampled, and the heavy shoulder's
    # layer follows its own inertia instead of the lightest direction's m_min.
    from fsmc_pin.control.gain_rule import BOUNDARY_LAYER_RHO

    robot = ur5_robot
    s = gain_scales(robot, seed=3)
    params = suggest_gains(robot, "smc_bl", scales=s)
    gain = np.asarray(params["k"]) / np.asarray(params["phi"])
    rng = np.random.default_rng(11)
    lo, hi = robot.position_limits
    worst = 0.0
    for q in rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3), (300, robot.nv)):
        m_inv = np.linalg.inv(robot.mass_matrix(q))
        worst = max(worst, np.linalg.eigvals(s.dt * m_inv @ np.diag(gain)).real.max())
    assert worst <= 1 / BOUNDARY_LAYER_RHO * 1.05
    heavy = int(np.argmax(s.inertia_min))
    assert s.layer_inertia[heavy] >= 5 * s.eig_min
    shared = BOUNDARY_LAYER_RHO * np.asarray(params["k"]) * s.dt / s.eig_min
    floor = boundary_layer(params["k"], s, rate_per_omega=None)
    assert floor[heavy] <= shared[heavy] / 5
    assert np.all(np.asarray(params["phi"]) >= floor * (1 - 1e-12))
    # no joint's layer is thicker than the shared m_min's by more than the rescaling
    assert np.all(s.layer_inertia >= 0.5 * s.eig_min)
