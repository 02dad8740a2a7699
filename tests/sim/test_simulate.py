"""Closed-loop simulation: numerics against closed forms, results, divergence, model error."""

import math

import numpy as np
import pytest
import scipy.linalg

from fsmc_pin import InputError, SimulationDiverged, load_robot
from fsmc_pin.control import CONTROLLERS, PD, Controller, make_controller
from fsmc_pin.sim.metrics import iae
from fsmc_pin.sim.result import Result
from fsmc_pin.sim.simulate import SineDisturbance, simulate
from fsmc_pin.sim.trajectories import MultiSine, Quintic, paper_two_link_reference
from fsmc_pin.studies.scenarios import load_scenario
from tests.support import urdfs


def slider(tmp_path, mass=2.0, damping=0.5, friction=0.0, effort=1000.0):
    text = urdfs.slider(mass=mass, damping=damping, friction=friction, effort=effort)
    return load_robot(urdfs.write(tmp_path, "slider.urdf", text))


class Zero(Controller):
    name = "zero"

    def _compute(self, t, q, v, qd, vd, ad):
        return np.zeros(self.n)


class Unstable(Controller):
    """Positive position feedback: the closed loop has a pole at +sqrt(g / m)."""

    name = "unstable"
    signal_names = ("e",)

    def _compute(self, t, q, v, qd, vd, ad):
        self.signals["e"][:] = qd - q
        return 400.0 * (q - qd)


def test_pd_matches_exact_zoh_discretisation(tmp_path):
    # m x'' + b x' = u, u = kp (r - x) - kd x' held over each sample: a linear
    # system whose exact sampled solution is the matrix exponential.
    m, b, kp, kd, dt, r = 2.0, 0.5, 40.0, 12.0, 1e-3, 0.3
    robot = slider(tmp_path, mass=m, damping=b)
    res = simulate(robot, PD(robot, kp=kp, kd=kd), MultiSine([r]), 3.0, dt=dt)
    A = np.array([[0.0, 1.0], [0.0, -b / m]])
    B = np.array([[0.0], [1.0 / m]])
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 3))]]) * dt)
    Ad, Bd = E[:2, :2], E[:2, 2:]
    x = np.zeros(2)
    xs = [x]
    for _ in range(res.t.size - 1):
        u = kp * (r - x[0]) - kd * x[1]
        x = Ad @ x + Bd[:, 0] * u
        xs.append(x)
    xs = np.array(xs)
    np.testing.assert_allclose(res.q[:, 0], xs[:, 0], atol=1e-11)
    np.testing.assert_allclose(res.v[:, 0], xs[:, 1], atol=1e-10)
    # It converges: the error after 3 s is below 1e-4 m, the arm at rest.
    assert abs(res.error[-1, 0]) < 1e-4 and abs(res.v[-1, 0]) < 1e-3


def test_disturbance_opposes_torque_and_coulomb_friction(tmp_path):
    # Zero torque, constant disturbance d: m x'' = -d (eq. 1 sign), x = -d t^2 / (2 m).
    robot = slider(tmp_path, mass=2.0, damping=0.0)
    res = simulate(robot, Zero(robot), MultiSine([0.0]), 1.0, disturbance=lambda t: 0.8)
    np.testing.assert_allclose(res.q[:, 0], -0.8 * res.t**2 / 4.0, atol=1e-12)
    # Coulomb friction F_c sgn(v) decelerates a sliding cart: v = v0 - (F_c/m) t until rest.
    robot = slider(tmp_path, mass=2.0, damping=0.0, friction=1.0)
    res = simulate(robot, Zero(robot), MultiSine([0.0]), 1.0, v0=[1.0], check_reference=False)
    moving = res.t < 1.9  # stops at t = v0 m / F_c = 2 s, beyond the run
    np.testing.assert_allclose(res.v[moving, 0], 1.0 - 0.5 * res.t[moving], atol=1e-12)


def test_pd_converges_on_a_two_link_arm_without_gravity_or_disturbance(two_link_robot):
    # PD alone cannot cancel gravity, and Coulomb friction leaves a dead band
    # |e| <= F_c / kp: take both out to see convergence to the reference.
    plant = two_link_robot.with_friction(coulomb=0.0)
    plant.model.gravity.linear[:] = 0.0
    ref = Quintic([0.0, 0.0], [0.8, -0.5], move_time=1.0)
    res = simulate(plant, PD(plant, kp=55.0, kd=22.0), ref, 6.0)
    assert np.max(np.abs(res.error[-1])) < 1e-3
    assert np.max(np.abs(res.v[-1])) < 1e-3
    assert np.all(np.isfinite(res.q))


def test_continuous_joints_unwrap_and_match_revolute():
    # The same double pendulum with revolute (nq = 2) and continuous (nq = 4) joints.
    a = load_robot("double_pendulum")
    b = load_robot("double_pendulum_continuous")
    ref = Quintic([0.0, 0.0], [4.0, -1.0], move_time=1.0)  # joint 1 goes past pi
    ra = simulate(a, PD(a, kp=0.5, kd=0.1), ref, 2.0)
    rb = simulate(b, PD(b, kp=0.5, kd=0.1), ref, 2.0)
    assert rb.q[:, 0].max() > math.pi
    np.testing.assert_allclose(rb.q, ra.q, atol=1e-9)
    np.testing.assert_allclose(rb.tau, ra.tau, atol=1e-6)


def test_saturation_is_applied_and_reported(tmp_path):
    robot = slider(tmp_path, effort=5.0)
    res = simulate(robot, PD(robot, kp=100.0, kd=1.0), MultiSine([1.0]), 1.0)
    sat = res.metadata["saturation"]
    assert sat["hit"] and sat["count"][0] > 0 and sat["first_time"][0] == 0.0
    assert np.max(np.abs(res.tau)) <= 5.0
    assert res.tau_cmd[0, 0] == pytest.approx(100.0)
    assert res.saturated.sum() == sat["count"][0]
    off = simulate(robot, PD(robot, kp=100.0, kd=1.0), MultiSine([1.0]), 1.0, saturate=False)
    assert not off.metadata["saturation"]["hit"] and off.tau[0, 0] == pytest.approx(100.0)


def test_divergence_raises_with_time_and_joint(two_link_robot):
    plant = two_link_robot
    ref = MultiSine([0.3, 0.4])
    with pytest.raises(SimulationDiverged, match=r"t=\d.*joint '") as info:
        simulate(plant, Unstable(plant), ref, 10.0, saturate=False)
    assert info.value.joint in plant.joint_names
    assert 0.0 < info.value.time < 10.0

    class Nan(Controller):
        def _compute(self, t, q, v, qd, vd, ad):
            return np.array([0.0, np.nan]) if t > 0.01 else np.zeros(2)

    with pytest.raises(SimulationDiverged, match="joint") as info:
        simulate(plant, Nan(plant), ref, 1.0)
    assert info.value.time == pytest.approx(0.012)


def test_noise_is_seeded_and_measurement_only(tmp_path):
    robot = slider(tmp_path)

    def run(seed):
        return simulate(
            robot, PD(robot, kp=40.0, kd=6.0), MultiSine([0.3]), 0.5, noise_std=1e-3, seed=seed
        )

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.allclose(a.q, c.q)
    assert a.metadata["simulate"]["seed"] == 1
    # The recorded state is the true one: the first sample is exactly q0 = 0.
    assert a.q[0, 0] == 0.0 and a.tau_cmd[0, 0] != pytest.approx(40.0 * 0.3, abs=1e-9)
    auto = simulate(robot, PD(robot, kp=40.0, kd=6.0), MultiSine([0.3]), 0.1, noise_std=1e-3)
    assert isinstance(auto.metadata["simulate"]["seed"], int)


def test_bad_options(tmp_path):
    robot = slider(tmp_path)
    pd = PD(robot, kp=1.0, kd=1.0)
    with pytest.raises(InputError, match="dt=0.002"):
        simulate(robot, PD(robot, kp=1.0, kd=1.0, dt=2e-3), MultiSine([0.0]), 1.0)
    with pytest.raises(InputError, match="whole number"):
        simulate(robot, pd, MultiSine([0.0]), 1.0005)
    with pytest.raises(InputError, match="q0"):
        simulate(robot, pd, MultiSine([0.0]), 1.0, q0=[0.0, 1.0])
    with pytest.raises(InputError, match="slide.*upper position limit"):
        simulate(robot, pd, MultiSine([6.0]), 1.0)


def test_result_save_load_csv_roundtrip(tmp_path):
    sc = load_scenario("paper_two_link")
    res = sc.run("pd", duration=0.5)
    path = res.save(tmp_path / "r.npz")
    back = Result.load(path)
    for k in ("t", "q", "v", "qd", "vd", "ad", "tau", "tau_cmd"):
        np.testing.assert_array_equal(getattr(back, k), getattr(res, k))
    assert back.signals.keys() == res.signals.keys()
    for k in res.signals:
        np.testing.assert_array_equal(back.signals[k], res.signals[k])
    assert back.metadata == res.metadata
    assert back.metadata["scenario"] == "paper_two_link"
    assert back.metadata["versions"]["pinocchio"]
    assert back.metadata["robot"]["perturbation"]["mass_factors"] == [1.15, 1.15]
    # IAE recomputed by hand (trapezoid on the saved grid) equals the reported one.
    e = np.abs(back.qd - back.q)
    by_hand = np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(back.t)[:, None], axis=0)
    np.testing.assert_allclose(res.metrics()["iae"], by_hand, rtol=1e-12)
    csv = res.to_csv(tmp_path / "r.csv")
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "q_joint1", "q_joint2"]
    np.testing.assert_array_equal(table[:, 1], res.q[:, 0])
    assert not list(tmp_path.glob(".r.npz.*"))  # no temporary file left behind


class Spy(Controller):
    """A model-based test controller: PD plus its own model's gravity."""

    name = "spy"
    model_based = True
    instances = []

    def __init__(self, robot, kp, kd, dt=1e-3):
        super().__init__(robot, dt)
        self.robot = robot
        self.kp, self.kd = kp, kd
        Spy.instances.append(self)

    def _compute(self, t, q, v, qd, vd, ad):
        return self.kp * (qd - q) + self.kd * (vd - v) + self.robot.gravity(q)


def test_perturbation_changes_the_plant_not_the_controller_model(
    tmp_path, monkeypatch, two_link_robot
):
    monkeypatch.setitem(CONTROLLERS, "spy_test", Spy)
    text = (load_scenario("paper_two_link").source, None)[0]
    del text
    src = tmp_path / "s.toml"
    from importlib.resources import files

    body = (files("fsmc_pin.studies.scenarios") / "paper_two_link.toml").read_text()
    body = body[: body.index("[controllers.fsmc]")]
    src.write_text(body + '[controllers.spy]\ncontroller = "spy_test"\nkp = 55.0\nkd = 22.0\n')
    sc = load_scenario(src)
    Spy.instances.clear()
    res = sc.run("spy", duration=0.2)
    ctrl = Spy.instances[-1]
    nominal = two_link_robot
    np.testing.assert_allclose(ctrl.robot.body_masses, nominal.body_masses)
    assert ctrl.robot.perturbation is None
    pert = res.metadata["robot"]["perturbation"]
    assert pert["mass_factors"] == [1.15, 1.15] and pert["friction_factors"] == [1.15, 1.15]
    np.testing.assert_allclose(res.metadata["robot"]["viscous"], [0.115, 0.115])
    plant = sc.plant()
    np.testing.assert_allclose(plant.body_masses, 1.15 * nominal.body_masses)
    assert plant.model is not ctrl.robot.model


# The claim of docs/simulation.md and paper_scara.toml, over the run it speaks of
# (the scenario's whole duration): relative IAE difference between the default RK4
# step and a 4x finer one, per joint. The sgn-switching SMC, and the super-twisting
# SMC at the blind rule's gains, chatter at the sample rate, so their IAE is a
# statistic of a limit cycle and moves more.
STEP_BOUNDS = {"paper_two_link": 1e-5, "paper_scara": 4e-3}
LIMIT_CYCLE_STEP_BOUND = 5e-2
LIMIT_CYCLE_CONTROLLERS = ("smc", "sta")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_two_link", "paper_scara"])
def test_default_step_keeps_iae_over_the_whole_run(name):
    sc = load_scenario(name)
    n = sc.simulation["substeps"]
    for label in sc.controllers:
        coarse = sc.run(label)
        fine = sc.run(label, substeps=4 * n)
        a, b = iae(coarse.t, coarse.error), iae(fine.t, fine.error)
        limit_cycle = label in LIMIT_CYCLE_CONTROLLERS
        bound = LIMIT_CYCLE_STEP_BOUND if limit_cycle else STEP_BOUNDS[name]
        np.testing.assert_allclose(a, b, rtol=bound, err_msg=f"{name} {label}")


def test_sine_disturbance_selects_joints():
    d = SineDisturbance(5.0, 3.0, joints=[1])
    out = d.sample(np.array([0.5]), 3)
    np.testing.assert_allclose(out, [[0.0, 5 * math.sin(1.5), 0.0]])


def test_an_rk4_step_too_long_for_the_viscous_friction_is_refused_with_the_fix(two_link_robot):
    # two-link arm with F_v = 1000 N m s/rad: the elbow's time constant M/F_v is far
    # below the 1 ms step, which RK4 cannot integrate (h lambda < 2.785).
    nominal = two_link_robot.with_friction(viscous=1000.0, coulomb=0.0)
    ctrl = make_controller("pd", nominal, kp=55.0, kd=22.0)
    ref = paper_two_link_reference()
    M = nominal.mass_matrix(nominal.configuration(np.zeros(2)))
    lam = np.max(np.linalg.eigvals(np.linalg.solve(M, 1000.0 * np.eye(2))).real)
    need = math.ceil(1e-3 * lam / 2.785)
    with pytest.raises(InputError, match=rf"joint '\w+'.*use substeps >= {need}\b"):
        simulate(nominal, ctrl, ref, 0.1)
    res = simulate(nominal, ctrl, ref, 0.1, substeps=need)  # the advice is enough
    assert np.all(np.isfinite(res.q))
