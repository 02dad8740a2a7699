"""Controllers: shapes on real robots, gain checks, and the control laws against
closed-form references written from the paper and its corrections (docs/paper.md)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from fsmc_pin import load_robot
from fsmc_pin.control import (
    CONTROLLERS,
    AdaptiveFSMC,
    FuzzySMC,
    SlidingModeController,
    make_controller,
)
from fsmc_pin.control.fuzzy import fsmc_table, supervisor_gain
from fsmc_pin.errors import GainError, InputError

ROBOTS = {
    "two_link_payload": {},
    "scara3": {},
    "ur5": {},
    "panda": {"locked_joints": ["panda_finger_joint1", "panda_finger_joint2"]},
    "kinova": {},  # continuous joints: nq = 9, nv = 6
}

PARAMS = {
    "fsmc": dict(kp=55.0, kd=22.0, k=50.0),
    "fuzzy_smc": dict(kp=55.0, kd=22.0, kr=25.0),
    "smc": dict(kp=55.0, kd=22.0, k=50.0),
    "smc_bl": dict(kp=55.0, kd=22.0, k=50.0, phi=0.05),
    "pd": dict(kp=55.0, kd=22.0),
    "pd_gravity": dict(kp=55.0, kd=22.0),
    "ctc": dict(kp=55.0, kd=22.0),
    "sta": dict(kp=55.0, kd=22.0, k1=10.0, k2=50.0),
    "tdc": dict(mbar=0.5, kp=55.0, kd=22.0),
    "ismc": dict(kp=55.0, kd=22.0, k=50.0),
    "fsmc_i": dict(kp=55.0, kd=22.0, k=50.0),
    "slotine_li": dict(lam=2.5, kd=22.0, gamma=0.1),
}


@pytest.fixture(scope="module")
def robots():
    return {name: load_robot(name, **kw) for name, kw in ROBOTS.items()}


def _state(n, seed=0, scale=0.4):
    rng = np.random.default_rng(seed)
    return tuple(rng.uniform(-scale, scale, (5, n)))


def test_registry_has_the_fixed_names():
    assert set(CONTROLLERS) == set(PARAMS)


@pytest.mark.parametrize("name", sorted(PARAMS))
@pytest.mark.parametrize("robot_name", list(ROBOTS))
def test_every_controller_returns_n_torques(robots, robot_name, name):
    robot = robots[robot_name]
    n = robot.nv
    assert n in (2, 3, 6, 7) or robot_name == "kinova"
    c = make_controller(name, robot, dt=1e-3, **PARAMS[name])
    assert c.n == n
    q, v, qd, vd, ad = _state(n)
    for k in range(3):
        tau = c(k * 1e-3, q + 0.01 * k, v, qd, vd, ad)
        assert tau.shape == (n,)
        assert np.all(np.isfinite(tau))
    for sig in c.signal_names:
        assert c.signals[sig].shape == (n,)
        assert np.all(np.isfinite(c.signals[sig]))
    # params(), reset() and the state: the contract check (tests/testing/test_contract.py).


@pytest.mark.parametrize("name", ["fsmc", "fuzzy_smc", "pd"])
def test_model_free_controllers_read_no_model(name):
    # A bare object with a joint count and names only: any model access fails.
    fake = SimpleNamespace(nv=3, joint_names=["a", "b", "c"])
    c = make_controller(name, fake, **PARAMS[name])
    assert not c.model_based
    tau = c(0.0, *_state(3))
    assert tau.shape == (3,)


# Gains for which 0 is meaningful: Slotine-Li's adaptation gain 0 freezes the estimate.
ZERO_ALLOWED = {("slotine_li", "gamma")}


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_bad_gains_name_the_gain(robots, name):
    robot = robots["scara3"]  # n = 3
    for gain in [g for g in PARAMS[name]]:
        for bad in ([1.0, 2.0], 0.0, -1.0, math.nan, [1.0, math.inf, 1.0], "x"):
            if bad == 0.0 and (name, gain) in ZERO_ALLOWED:
                continue
            p = dict(PARAMS[name], **{gain: bad})
            with pytest.raises(GainError, match=f"'{gain}'"):
                make_controller(name, robot, **p)
    with pytest.raises(GainError, match="'dt'"):
        make_controller(name, robot, dt=0.0, **PARAMS[name])


def test_bad_options_and_names(robots):
    robot = robots["two_link_payload"]
    base = PARAMS["fsmc"]
    for opt, bad in [
        ("s_scale", 0.0),
        ("ds_scale", [1.0, 2.0, 3.0]),
        ("s_sup_scale", -2.0),
        ("ds_cutoff_hz", 0.0),
        ("ds_cutoff_hz", math.nan),
        ("ds_cutoff_hz", "fast"),
        ("ds_init", "previous"),
    ]:
        with pytest.raises(GainError, match=f"'{opt}'"):
            make_controller("fsmc", robot, **base, **{opt: bad})
    with pytest.raises(GainError, match="'s_sup_scale'"):
        make_controller("fuzzy_smc", robot, **PARAMS["fuzzy_smc"], s_sup_scale=1.0)
    with pytest.raises(GainError, match="'phi'"):
        make_controller("smc_bl", robot, kp=1.0, kd=1.0, k=1.0, phi=None)
    with pytest.raises(GainError, match="controller 'smc_bl'"):
        make_controller("smc_bl", robot, kp=1.0, kd=1.0, k=1.0)  # phi missing
    with pytest.raises(GainError, match="unknown controller 'lqr'.*fsmc"):
        make_controller("lqr", robot)
    with pytest.raises(GainError, match="'k'"):
        make_controller("fsmc", robot, kp=1.0, kd=1.0, k=np.zeros((2, 2)))


def test_bad_state_vectors(robots):
    robot = robots["two_link_payload"]
    z = np.zeros(2)
    for name in sorted(set(PARAMS) - {"pd"}):  # PD is kept as it was (no check)
        c = make_controller(name, robot, **PARAMS[name])
        with pytest.raises(InputError, match="q"):
            c(0.0, np.zeros(3), z, z, z, z)
    c = make_controller("fsmc", robot, **PARAMS["fsmc"])
    with pytest.raises(InputError, match="q: joint 'joint2' is NaN"):
        c(0.0, np.array([0.0, np.nan]), z, z, z, z)


# -- the fuzzy controllers --------------------------------------------------
def test_fsmc_law_on_the_first_call(robots):
    robot = robots["scara3"]
    kp, kd, k = np.array([55.0, 30.0, 500.0]), np.array([22.0, 10.0, 30.0]), 50.0
    c = AdaptiveFSMC(robot, kp, kd, k, dt=1e-3, s_scale=0.7, ds_scale=5.0, s_sup_scale=0.4)
    q, v, qd, vd, ad = _state(3, seed=4)
    tau = c(0.0, q, v, qd, vd, ad)
    E, dE = qd - q, vd - v
    s = kp / kd * E + dE  # eq. (13)-(15), C = kd^-1 kp
    np.testing.assert_allclose(kp * E + kd * dE, kd * s, rtol=1e-12)  # docs/paper.md: = kd s
    table = fsmc_table(s / 0.7, 0.0)  # first call: s' = 0
    kf = supervisor_gain(s / 0.4)
    sig = c.signals
    np.testing.assert_allclose(sig["s"], s, rtol=1e-14)
    np.testing.assert_array_equal(sig["ds"], 0.0)
    np.testing.assert_allclose(sig["kf"], kf, rtol=1e-14)
    np.testing.assert_allclose(sig["kr"], k * kf, rtol=1e-14)
    np.testing.assert_allclose(sig["u_f"], -table, rtol=1e-14)
    np.testing.assert_allclose(sig["u_eq"], kd * s, rtol=1e-12)
    np.testing.assert_allclose(tau, kd * s + k * kf * table, rtol=1e-12)
    # eq. (27) on s' = 0: s_i u_fi < 0, the robust torque pushes along s
    assert np.all(s * sig["u_f"] < 0)
    assert np.all(s * (tau - sig["u_eq"]) > 0)
    assert np.all((k / 9 - 1e-12 <= sig["kr"]) & (sig["kr"] <= 8 * k / 9 + 1e-12))


@pytest.mark.parametrize("ds_init", ["zero", "difference"])
def test_ds_estimate_is_a_filtered_backward_difference(ds_init):
    # qd = a t (and qd' = a), q = q' = 0: s = C a t + a, so s' = C a exactly.
    fake = SimpleNamespace(nv=2, joint_names=["a", "b"])
    kp, kd, dt, fc = np.array([55.0, 8.0]), np.array([22.0, 4.0]), 1e-3, 20.0
    a = np.array([0.3, -0.7])
    c = AdaptiveFSMC(fake, kp, kd, 10.0, dt=dt, ds_cutoff_hz=fc, ds_init=ds_init)
    z = np.zeros(2)
    rate = kp / kd * a
    for step in range(60):
        t = step * dt
        c(t, z, z, a * t, a, z)
        if step == 0:
            expect = z
        elif ds_init == "difference":
            expect = rate
        else:
            # step response of the continuous first-order lag, sampled exactly
            expect = rate * (1.0 - math.exp(-2.0 * math.pi * fc * t))
        np.testing.assert_allclose(c.signals["ds"], expect, rtol=1e-9, atol=1e-12)
    # no filter: the plain backward difference
    c = AdaptiveFSMC(fake, kp, kd, 10.0, dt=dt, ds_cutoff_hz=None)
    c(0.0, z, z, z, a, z)
    c(dt, z, z, a * dt, a, z)
    np.testing.assert_allclose(c.signals["ds"], rate, rtol=1e-9)


def test_fuzzy_smc_has_a_fixed_kr(robots):
    robot = robots["two_link_payload"]
    c = FuzzySMC(robot, 55.0, 22.0, [25.0, 40.0], ds_scale=3.0)
    q, v, qd, vd, ad = _state(2, seed=6)
    c(0.0, q, v, qd, vd, ad)
    tau = c(1e-3, q - 0.01, v, qd, vd, ad)
    s, ds = c.signals["s"], c.signals["ds"]
    np.testing.assert_array_equal(c.signals["kr"], [25.0, 40.0])
    np.testing.assert_allclose(tau, 22.0 * s + np.array([25.0, 40.0]) * fsmc_table(s, ds / 3.0))


# -- model-based controllers against the corrected closed-form two-link arm ----
M1 = M2 = 1.0
L1 = L2 = 1.0
LC1 = LC2 = 0.5
I1 = I2 = 0.2
MP = 0.5  # payload assumed in the URDF (docs/paper.md, U9)
FV = FC = 0.1
GRAV = 9.81


def two_link(q, v):
    """M, N, G, H of eq. (33)-(38) with the corrections E7-E9 of docs/paper.md."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    a11 = (
        I1
        + I2
        + M1 * LC1**2
        + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
        + MP * (L1**2 + 2 * L1 * L2 * c2 + L2**2)
    )
    a12 = I2 + M2 * (L1 * LC2 * c2 + LC2**2) + MP * (L1 * L2 * c2 + L2**2)
    a22 = I2 + M2 * LC2**2 + MP * L2**2
    b = (M2 * LC2 + MP * L2) * L1 * s2
    M = np.array([[a11, a12], [a12, a22]])
    N = np.array([[-b * v[1], -b * (v[0] + v[1])], [b * v[0], 0.0]])
    g12 = (M2 * LC2 + MP * L2) * GRAV * math.cos(q[0] + q[1])
    G = np.array([(M1 * LC1 + M2 * L1 + MP * L1) * GRAV * math.cos(q[0]) + g12, g12])
    H = FV * v + FC * np.sign(v)
    return M, N, G, H


@pytest.mark.parametrize("seed", range(5))
def test_smc_equals_the_closed_form_equivalent_control(robots, seed):
    robot = robots["two_link_payload"]
    kp, kd, k, phi = np.array([55.0, 40.0]), np.array([22.0, 10.0]), np.array([50.0, 7.0]), 0.05
    q, v, qd, vd, ad = _state(2, seed=seed, scale=1.2)
    C = kp / kd
    E, dE = qd - q, vd - v
    s = C * E + dE
    qr_d, qr_dd = vd + C * E, ad + C * dE
    M, N, G, H = two_link(q, v)
    u_eq = M @ qr_dd + N @ qr_d + G + H
    smc = SlidingModeController(robot, kp, kd, k)
    np.testing.assert_allclose(smc(0.0, q, v, qd, vd, ad) - k * np.sign(s), u_eq, atol=1e-9)
    bl = make_controller("smc_bl", robot, kp=kp, kd=kd, k=k, phi=phi)
    sat = np.clip(s / phi, -1, 1)
    np.testing.assert_allclose(bl(0.0, q, v, qd, vd, ad) - k * sat, u_eq, atol=1e-9)
    np.testing.assert_allclose(bl.signals["u_eq"], u_eq, atol=1e-9)
    # sgn(0) = 0: on the surface the switching term vanishes
    on = SlidingModeController(robot, kp, kd, k)
    np.testing.assert_allclose(on(0.0, q, v, q, v, ad), on.signals["u_eq"], atol=0)


@pytest.mark.parametrize("seed", range(3))
def test_ctc_and_pd_gravity_equal_the_closed_form(robots, seed):
    robot = robots["two_link_payload"]
    kp, kd = np.array([55.0, 40.0]), np.array([22.0, 10.0])
    q, v, qd, vd, ad = _state(2, seed=10 + seed, scale=1.2)
    E, dE = qd - q, vd - v
    M, N, G, H = two_link(q, v)
    ctc = make_controller("ctc", robot, kp=kp, kd=kd)
    expect = M @ (ad + kd * dE + kp * E) + N @ v + G + H
    np.testing.assert_allclose(ctc(0.0, q, v, qd, vd, ad), expect, atol=1e-9)
    pdg = make_controller("pd_gravity", robot, kp=kp, kd=kd)
    np.testing.assert_allclose(pdg(0.0, q, v, qd, vd, ad), kp * E + kd * dE + G, atol=1e-9)
    pd = make_controller("pd", robot, kp=kp, kd=kd)
    np.testing.assert_allclose(pd(0.0, q, v, qd, vd, ad), kp * E + kd * dE, atol=1e-12)


def test_model_based_controllers_on_continuous_joints(robots):
    """kinova (nq != nv): joint coordinates in, Pinocchio on the nq configuration."""
    robot = robots["kinova"]
    assert (robot.nq, robot.nv) == (9, 6)
    n = robot.nv
    q, v, qd, vd, ad = _state(n, seed=7, scale=1.0)
    kp, kd, k = 30.0, 10.0, 5.0
    C = kp / kd
    s = C * (qd - q) + (vd - v)
    model = robot.model
    data = model.createData()
    cfg = pin.integrate(model, pin.neutral(model), q)
    M = pin.crba(model, data, cfg)
    M = np.triu(M) + np.triu(M, 1).T
    N = pin.computeCoriolisMatrix(model, data, cfg, v)
    G = pin.computeGeneralizedGravity(model, data, cfg)
    H = robot.viscous * v + robot.coulomb * np.sign(v)
    expect = M @ (ad + C * (vd - v)) + N @ (vd + C * (qd - q)) + G + H + k * np.sign(s)
    smc = make_controller("smc", robot, kp=kp, kd=kd, k=k)
    np.testing.assert_allclose(smc(0.0, q, v, qd, vd, ad), expect, atol=1e-9)
    # A full turn of a continuous joint (same error) is the same configuration.
    turn = np.zeros(n)
    turn[[i for i, t in enumerate(robot.joint_types) if t == "continuous"][0]] = 2 * np.pi
    np.testing.assert_allclose(smc(0.0, q + turn, v, qd + turn, vd, ad), expect, atol=1e-9)
