"""The controllers beyond the paper (sta, tdc, ismc, fsmc_i) against independent references.

Each law is checked against what the literature says it must do on a plant
whose answer is known in closed form, never against its own code:

* super-twisting: finite-time sliding with the second-order accuracy
  ``|s| = O(dt^2)`` of a sampled 2-sliding mode (Levant 1993), and ``z``
  equal to the unmodelled torque on the surface;
* time-delay control: the error follows the designed ``E'' + kd E' + kp E
  = 0`` with a deviation that shrinks linearly with dt;
* integral SMC: ``s(0) = 0``, sliding from the first sample, and the
  nominal error dynamics in closed form despite model error;
* fsmc_i: no standing gravity error on ``paper_two_link`` where fsmc has one;
* both engines give the same run, and bad parameters give one-line errors.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fsmc_pin import load_robot, load_scenario
from fsmc_pin.control import CONTROLLERS, make_controller, resolve_controller
from fsmc_pin.control.gain_rule import DS_CUTOFF_PER_BANDWIDTH, LAYER_RATE_PER_OMEGA, GainScales
from fsmc_pin.control.kernel import kernel_status
from fsmc_pin.errors import GainError
from fsmc_pin.sim.simulate import simulate
from fsmc_pin.sim.trajectories import MultiSine
from tests.support import urdfs

NEW = ("sta", "tdc", "ismc", "fsmc_i")

# A rod swinging about a horizontal axis: gravity m g lc cos-like torque on one joint.
PENDULUM = urdfs.robot(
    "pendulum",
    urdfs.link("base"),
    urdfs.joint(
        "swing",
        "base",
        "rod",
        axis="0 1 0",
        lower=-3,
        upper=3,
        effort=1000,
        velocity=10,
        damping=0.2,
        friction=0,
    ),
    urdfs.link("rod", urdfs.inertial(1.5, "0.25 0 0", diag=(0.001, 0.03, 0.03))),
)


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    folder = tmp_path_factory.mktemp("arms")
    out = {}
    for name, text in {
        "mass2": urdfs.slider(mass=2.0, damping=0.0, friction=0, effort=1000),
        "mass2_damped": urdfs.slider(mass=2.0, damping=0.8, friction=0, effort=1000),
        "pendulum": PENDULUM,
    }.items():
        out[name] = urdfs.write(folder, f"{name}.urdf", text)
    return out


# --- super-twisting -------------------------------------------------------------------------


def _sta_run(path, dt, duration=3.0, d=1.5):
    # m q'' = tau - d: a double integrator with a constant disturbance (simulator's sign).
    plant = load_robot(path)
    ctrl = make_controller("sta", plant, kp=20.0, kd=10.0, L=20.0, inertia=2.0, dt=dt)
    res = simulate(
        plant, ctrl, MultiSine([0.0]), duration, dt=dt, q0=[0.2], disturbance=lambda t: d
    )
    return res, ctrl


def test_sta_slides_in_finite_time_with_second_order_accuracy(arms):
    m, C, d, k2 = 2.0, 2.0, 1.5, 1.1 * 20.0
    bands = []
    for dt in (2e-3, 1e-3):
        res, ctrl = _sta_run(arms["mass2"], dt)
        s = res.signals["s"][:, 0]
        assert abs(s[0]) == pytest.approx(C * 0.2)  # s(0) = C E(0), far from the surface
        # The time bound (generous: with the PD alone s would still decay as exp(-kd t / m)).
        after = res.t >= 0.5
        bands.append(np.abs(s[after]).max())
        # On s = 0: m s' = m C E' + d - z, so z = d + m C E' (-> d as E -> 0), to the
        # sampled z's own step k2 dt.
        z, de = res.signals["z"][:, 0], res.vd[:, 0] - res.v[:, 0]
        np.testing.assert_allclose(z[after], d + m * C * de[after], atol=2 * k2 * dt)
        late = res.t >= 2.5
        assert abs(z[late].mean() - d - m * C * de[late].mean()) < k2 * dt
        assert abs(ctrl.get_state()["z_next"][0] - d) < 2 * k2 * dt + 0.01
    # 2-sliding under sampling: |s| = O(dt^2) (Levant 1993), not O(dt) as first-order SMC.
    assert bands[1] < 2e-5
    assert 3.0 < bands[0] / bands[1] < 5.0, bands


def test_sta_needs_gains_or_the_bound(two_link_robot):
    robot = two_link_robot
    with pytest.raises(GainError, match=r"^controller 'sta': gain 'k1': give it, or 'L'"):
        make_controller("sta", robot, kp=55.0, kd=22.0)
    c = make_controller("sta", robot, kp=55.0, kd=22.0, L=[40.0, 10.0], inertia=[4.0, 1.0])
    np.testing.assert_allclose(c.k1, 1.5 * np.sqrt([160.0, 10.0]))  # Levant: 1.5 sqrt(m L)
    np.testing.assert_allclose(c.k2, [44.0, 11.0])  # 1.1 L


# --- time-delay control ---------------------------------------------------------------------


def _tdc_deviation(path, dt):
    # m q'' + b q' = tau - d(t) with mbar = 0.6 m: TDC must impose E'' + 2 w E' + w^2 E = 0.
    plant = load_robot(path)
    w = 10.0
    ctrl = make_controller("tdc", plant, mbar=1.2, kp=w * w, kd=2 * w, dt=dt)
    ref = MultiSine([0.0], [(0, 0.3, 2.0, 0.0)])
    res = simulate(
        plant,
        ctrl,
        ref,
        2.0,
        dt=dt,
        q0=[0.1],
        disturbance=lambda t: 0.5 * math.sin(2.0 * t) + 0.4,
    )
    e0, de0 = -0.1, 0.6  # E(0) = qd(0) - q0, E'(0) = qd'(0) - 0
    t = res.t
    closed_form = (e0 + (de0 + w * e0) * t) * np.exp(-w * t)
    return np.abs(res.error[:, 0] - closed_form).max(), ctrl


def test_tdc_imposes_the_error_dynamics_with_an_o_dt_error(arms):
    devs = []
    for dt in (2e-3, 1e-3, 5e-4):
        dev, ctrl = _tdc_deviation(arms["mass2_damped"], dt)
        devs.append(dev)
        assert ctrl.samples == round(2.0 / dt) + 1
    assert devs[-1] < 1e-3
    for coarse, fine in zip(devs, devs[1:]):
        assert 1.6 < coarse / fine < 2.5, devs  # first order in dt


def test_tdc_first_sample_is_mbar_a(two_link_robot):
    robot = two_link_robot
    c = make_controller("tdc", robot, mbar=[0.5, 0.2], kp=25.0, kd=10.0)
    q, v, qd, vd, ad = (
        np.array(x) for x in ([0.1, 0.2], [0.3, -0.1], [0.4, 0.1], [0.0, 0.2], [1, 2])
    )
    a = ad + 10.0 * (vd - v) + 25.0 * (qd - q)
    np.testing.assert_allclose(c(0.0, q, v, qd, vd, ad), [0.5, 0.2] * a, rtol=1e-15)
    # Second sample: + tau_prev - mbar (v1 - v0) / dt, tau_prev the torque applied, which the
    # simulator writes into tau_applied after every sample (here: the first command).
    c.tau_applied[:] = [0.5, 0.2] * a
    v1 = v + [0.002, -0.001]
    a1 = ad + 10.0 * (vd - v1) + 25.0 * (qd - q)
    want = [0.5, 0.2] * a1 + [0.5, 0.2] * a - [0.5, 0.2] * (v1 - v) / 1e-3
    np.testing.assert_allclose(c(1e-3, q, v1, qd, vd, ad), want, rtol=1e-12)


# --- integral SMC ---------------------------------------------------------------------------


def test_ismc_slides_from_the_start_with_the_nominal_error_dynamics(arms):
    plant = load_robot(arms["pendulum"]).perturbed(mass=0.3, inertia=0.3, friction=0.3)
    w, q0 = 8.0, 0.25
    ref = MultiSine([0.0], [(0, 0.2, 1.5, 0.0)])
    runs = {}
    for name, extra in (("ismc", {"k": 4.0}), ("ctc", {})):
        ctrl = make_controller(name, load_robot(arms["pendulum"]), kp=w * w, kd=2 * w, **extra)
        runs[name] = simulate(
            plant, ctrl, ref, 1.5, q0=[q0], disturbance=lambda t: 0.8 * math.cos(3 * t)
        )
    res = runs["ismc"]
    s = res.signals["s"][:, 0]
    assert s[0] == 0.0  # no reaching phase
    # Sliding everywhere: one sample moves s by at most (K + |Delta|) dt / m <= 2 K dt / m,
    # m = 1.5 * 0.25^2 + 0.03 (the nominal rod about its axis).
    assert np.abs(s).max() < 2 * 4.0 * 1e-3 / 0.12375
    e0, de0 = -q0, 0.3
    closed_form = (e0 + (de0 + w * e0) * res.t) * np.exp(-w * res.t)
    dev_ismc = np.abs(res.error[:, 0] - closed_form).max()
    dev_ctc = np.abs(runs["ctc"].error[:, 0] - closed_form).max()
    assert dev_ismc < 1e-3 and dev_ismc < dev_ctc / 100  # ctc alone feels the model error


# --- fsmc_i ---------------------------------------------------------------------------------


def test_fsmc_i_removes_the_gravity_offset_of_fsmc():
    sc = load_scenario("paper_two_link")
    # the bundled table is the same: the FSMC's gains and filter, ki by default
    assert sc.controllers["fsmc_i"]["params"] == sc.controllers["fsmc"]["params"]
    runs = {label: sc.run(label, duration=8.0) for label in ("fsmc", "fsmc_i")}
    late = {k: (r.qd - r.q)[r.t >= 5.0] for k, r in runs.items()}
    offset = {k: np.abs(e.mean(axis=0)) for k, e in late.items()}
    assert offset["fsmc"][0] > 0.1  # the standing error of the plain FSMC on joint 1
    assert np.all(offset["fsmc_i"] < offset["fsmc"] / 5)
    assert np.abs(late["fsmc_i"]).max() < 0.05
    # Chattering not traded for it: torque total variation within 25 %.
    tv = {k: np.abs(np.diff(r.tau, axis=0)).sum(axis=0) for k, r in runs.items()}
    assert np.all(tv["fsmc_i"] < 1.25 * tv["fsmc"])
    c = make_controller("fsmc_i", sc.nominal_robot(), kp=55.0, kd=22.0, k=50.0)
    np.testing.assert_allclose(c.ki, 55.0**2 / 88.0)  # default: critically damped surface


# --- both engines ---------------------------------------------------------------------------


def _assert_same(a, b, atol=1e-9):
    for name in ("q", "v", "tau"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(y, x, rtol=0, atol=atol * max(1.0, np.abs(x).max()))
    for name in a.signals:
        x, y = a.signals[name], b.signals[name]
        np.testing.assert_allclose(y, x, rtol=0, atol=atol * max(1.0, np.abs(x).max()))


@pytest.mark.parametrize(
    "name, params",
    [
        ("sta", dict(kp=20.0, kd=10.0, L=20.0, inertia=0.2)),
        ("tdc", dict(mbar=0.1, kp=1e2, kd=20.0)),
    ],
)
def test_sta_and_tdc_engines_agree_over_a_whole_run_on_one_joint(arms, name, params):
    ctrls, runs = {}, {}
    for engine in ("python", "compiled"):
        plant = load_robot(arms["pendulum"]).perturbed(mass=0.2, inertia=0.2)
        ctrls[engine] = make_controller(name, load_robot(arms["pendulum"]), **params)
        ref = MultiSine([0.0], [(0, 0.2, 1.5, 0.0)])
        runs[engine] = simulate(
            plant, ctrls[engine], ref, 2.0, q0=[0.2], engine=engine, disturbance=math.sin
        )
    assert runs["compiled"].metadata["simulate"]["engine"] == "compiled"
    _assert_same(runs["python"], runs["compiled"])
    p, c = ctrls["python"].get_state(), ctrls["compiled"].get_state()
    for key in p:
        np.testing.assert_allclose(c[key], p[key], rtol=1e-9, atol=1e-12, err_msg=key)


# --- registry, errors, the gain rule --------------------------------------------------------


def test_registry_lists_them_with_units_and_kernels():
    for name in NEW:
        cls = CONTROLLERS[name]
        assert kernel_status(cls) == (True, None)
        assert cls.model_based == (name == "ismc")
        params = resolve_controller(name).describe()["parameters"]
        assert all(p["unit"] for p in params), [p["name"] for p in params if not p["unit"]]


@pytest.mark.parametrize(
    "name, params, bad",
    [
        ("sta", dict(kp=55.0, kd=22.0, L=10.0), ("kd", -1.0)),
        ("sta", dict(kp=55.0, kd=22.0, k1=3.0, k2=4.0), ("k2", [1.0, 2.0, 3.0])),
        ("tdc", dict(mbar=1.0, kp=25.0, kd=10.0), ("mbar", 0.0)),
        ("ismc", dict(kp=25.0, kd=10.0, k=30.0), ("phi", -0.1)),
        ("fsmc_i", dict(kp=55.0, kd=22.0, k=50.0), ("ki", math.nan)),
        ("fsmc_i", dict(kp=55.0, kd=22.0, k=50.0), ("integral_limit", 0.0)),
    ],
)
def test_bad_parameters_give_a_one_line_gain_error(name, params, bad, two_link_robot):
    robot = two_link_robot
    key, value = bad
    with pytest.raises(GainError) as info:
        make_controller(name, robot, **{**params, key: value})
    msg = str(info.value)
    assert msg.startswith(f"controller '{name}': gain '{key}'") and "\n" not in msg
    with pytest.raises(GainError, match=rf"^controller '{name}': unknown parameter 'kq'"):
        make_controller(name, robot, **params, kq=1.0)


def test_suggest_params_follow_the_documented_formulas(two_link_robot):
    w, dt = 2 * math.pi * 3.0, 1e-3
    scales = GainScales(
        bandwidth_rad_s=w,
        inertia_max=np.array([4.0, 1.0]),
        inertia_min=np.array([0.9, 0.9]),
        gravity_max=np.array([30.0, 8.0]),
        friction_max=np.array([0.5, 0.5]),
        coriolis_max=np.array([2.0, 1.0]),
        dt=dt,
        eig_min=0.15,
    )
    robot = two_link_robot
    m, bound = np.array([4.0, 1.0]), np.array([32.5, 9.5])
    want = {
        "sta": {"kp": m * w**2, "kd": 2 * m * w, "k1": 1.5 * np.sqrt(m * w * bound)},
        "tdc": {"mbar": [0.15, 0.15], "kp": [w**2] * 2, "kd": [2 * w] * 2},
        "ismc": {"kp": [w**2] * 2, "k": 0.5 + 0.15 * np.array([32.0, 9.0])},
        "fsmc_i": {"kp": m * w**2, "k": bound, "ki": m * w**3 / 8},
    }
    for name in NEW:
        got = CONTROLLERS[name].suggest_params(scales)
        for key, value in want[name].items():
            np.testing.assert_allclose(got[key], value, rtol=1e-12, err_msg=f"{name}.{key}")
        make_controller(name, robot, dt=dt, **got)  # usable as they are
    # The boundary layer: the wider of the layer acting at n omega on inertia_max and
    # the sample-time floor 0.7 k dt / eig_min (here the floor on both joints) ...
    k = 0.5 + 0.15 * np.array([32.0, 9.0])
    phi = CONTROLLERS["ismc"].suggest_params(scales)["phi"]
    floor = 0.7 * k * dt / 0.15
    np.testing.assert_allclose(phi, np.maximum(floor, k / (LAYER_RATE_PER_OMEGA * w * m)))
    assert np.all(phi >= floor * (1 - 1e-12))
    # ... and at a low bandwidth the layer at n omega is the wider: phi = k / (n omega m).
    slow = dataclasses.replace(scales, bandwidth_rad_s=1.0)
    phi = CONTROLLERS["ismc"].suggest_params(slow)["phi"]
    np.testing.assert_allclose(phi, k / (LAYER_RATE_PER_OMEGA * 1.0 * m))
    assert CONTROLLERS["fsmc_i"].suggest_params(slow)["ds_cutoff_hz"] == pytest.approx(
        DS_CUTOFF_PER_BANDWIDTH / (2 * math.pi)
    )
