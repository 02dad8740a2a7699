"""The compiled engine (fsmc_pin.sim.compiled) and the kernels against independent references.

* its ABA against Pinocchio's ``pin.aba`` at random states, on several arms
  (serial, tree, continuous joints, perturbed plants, armature);
* its M, N, G and RNEA (for the model-based controllers) against
  ``pin.crba``, ``pin.computeCoriolisMatrix``,
  ``pin.computeGeneralizedGravity`` and ``pin.rnea``;
* its fuzzy kernels against the brute-force references of fsmc_pin.control.fuzzy;
* whole closed-loop runs against the Python engine (the reference loop),
  divergence, fallback of unsupported cases.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from fsmc_pin import InputError, SimulationDiverged, load_robot
from fsmc_pin.control import PD, Controller, fuzzy, fuzzy_kernel, make_controller
from fsmc_pin.sim import compiled as _compiled
from fsmc_pin.sim.simulate import simulate
from fsmc_pin.sim.trajectories import MultiSine, Quintic
from fsmc_pin.studies.scenarios import load_scenario

PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


def _arms():
    yield "two_link_payload", load_robot("two_link_payload")
    yield "scara3", load_robot("scara3")
    yield "ur5", load_robot("ur5")
    yield "panda (fingers locked)", load_robot("panda", locked_joints=PANDA_FINGERS)
    # A tree: baxter's two arms on one torso (its grippers are <mimic> pairs, locked).
    grippers = [f"{s}_gripper_{f}_finger_joint" for s in "lr" for f in "lr"]
    yield "baxter (tree: two arms)", load_robot("baxter", locked_joints=grippers)
    yield "xarm7", load_robot("xarm7")
    yield "kinova (continuous joints)", load_robot("kinova")
    yield "two_link_payload perturbed", load_robot("two_link_payload").perturbed(0.15, 0.15)
    yield "ur5 perturbed (seeded)", load_robot("ur5").perturbed(mass=0.3, inertia=0.2, seed=4)
    scara = load_robot("scara3").perturbed(0.14, 0.14)
    scara.model.armature[:] = [0.05, 0.02, 0.1]  # Pinocchio adds armature to M's diagonal
    yield "scara3 perturbed + armature", scara


def _random_states(robot, rng, m):
    """m joint coordinates in the limits (unbounded joints: +-2 pi) and velocities ~ N(0, 2)."""
    lo, hi = robot.position_limits
    lo = np.where(np.isfinite(lo), lo, -2 * np.pi)
    hi = np.where(np.isfinite(hi), hi, 2 * np.pi)
    theta = rng.uniform(lo, hi, (m, robot.nv))
    v = rng.normal(0.0, 2.0, (m, robot.nv))
    return theta, v


def test_aba_matches_pinocchio_at_random_states():
    rng = np.random.default_rng(20240501)
    for label, robot in _arms():
        arrays = _compiled.model_arrays(robot.model)
        m = 25
        theta, v = _random_states(robot, rng, m)
        tau = rng.normal(0.0, 20.0, (m, robot.nv))
        got = _compiled.aba(arrays, theta, v, tau)
        for k in range(m):
            ref = pin.aba(robot.model, robot.data, robot.configuration(theta[k]), v[k], tau[k])
            scale = np.abs(ref).max()
            err = np.abs(got[k] - ref).max()
            assert err <= 1e-12 * scale, f"{label}: |a - pin.aba| = {err:g} at scale {scale:g}"


def test_model_terms_match_pinocchio_at_random_states(scara_robot):
    rng = np.random.default_rng(20240502)
    for label, robot in _arms():
        arrays = _compiled.model_arrays(robot.model)
        m = 15
        theta, v = _random_states(robot, rng, m)
        a = rng.normal(0.0, 5.0, (m, robot.nv))
        M, N, G, tau = _compiled.dynamics_terms(arrays, theta, v, a)
        md, d = robot.model, robot.data
        for k in range(m):
            q = robot.configuration(theta[k])
            m_ref = pin.crba(md, d, q)
            m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T  # crba fills the upper triangle
            refs = {
                "M (crba)": (M[k], m_ref),
                "N (computeCoriolisMatrix)": (N[k], pin.computeCoriolisMatrix(md, d, q, v[k])),
                "G (computeGeneralizedGravity)": (G[k], pin.computeGeneralizedGravity(md, d, q)),
                "tau (rnea)": (tau[k], pin.rnea(md, d, q, v[k], a[k])),
            }
            for name, (got, ref) in refs.items():
                scale = max(1.0, np.abs(ref).max())
                err = np.abs(got - ref).max()
                assert err <= 1e-12 * scale, f"{label}: {name}: error {err:g} at scale {scale:g}"
    # A single state gives unbatched shapes.
    robot = scara_robot
    M, N, G, tau = _compiled.dynamics_terms(
        _compiled.model_arrays(robot.model), [0.1] * 3, [0.2] * 3, [0.0] * 3
    )
    assert M.shape == N.shape == (3, 3) and G.shape == tau.shape == (3,)


def test_fuzzy_kernels_match_the_brute_force_references():
    # The one copy of the closed forms, which the FSMC kernels call.
    # Breakpoints of the sets (multiples of 1/3), their neighbours, beyond +-1 and +-inf.
    pts = np.concatenate(
        [np.linspace(-1.4, 1.4, 57), np.arange(-3, 4) / 3.0, [-np.inf, np.inf, 1e-17, -1e-17]]
    )
    S, DS = (x.ravel() for x in np.meshgrid(pts, pts, indexing="ij"))
    table, kf = np.empty_like(S), np.empty_like(S)
    assert fuzzy_kernel.engine_loop(S, DS, S, table, kf) == 0
    np.testing.assert_allclose(table, fuzzy.fsmc_table_reference(S, DS), rtol=0, atol=1e-15)
    np.testing.assert_allclose(kf, fuzzy.supervisor_gain_reference(S), rtol=0, atol=1e-15)
    assert kf.min() == pytest.approx(1 / 9) and kf.max() == pytest.approx(8 / 9)


def _assert_same_run(a, b, rtol=1e-9):
    """Result b reproduces a (the Python engine): series to rtol of each series' scale."""
    for name in ("t", "qd", "vd", "ad"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    pairs = [(n, getattr(a, n), getattr(b, n)) for n in ("q", "v", "tau", "tau_cmd")]
    assert list(b.signals) == list(a.signals)
    pairs += [(f"signal {n}", a.signals[n], b.signals[n]) for n in a.signals]
    for name, x, y in pairs:
        assert y.shape == x.shape, name
        scale = max(1.0, np.abs(x).max())
        np.testing.assert_allclose(y, x, rtol=0, atol=rtol * scale, err_msg=name)
    ma, mb = a.metadata, b.metadata
    assert ma["simulate"]["engine"] == "python" and mb["simulate"]["engine"] == "compiled"
    assert mb["saturation"] == ma["saturation"]
    strip = {"engine", "engine_fallback"}
    assert {k: v for k, v in mb["simulate"].items() if k not in strip} == {
        k: v for k, v in ma["simulate"].items() if k not in strip
    }
    assert mb["controller"] == ma["controller"]


CASES = [
    # scenario, controller, extra simulate options
    ("paper_two_link", "fsmc", {}),
    ("paper_two_link", "fuzzy_smc", {"noise_std": (1e-4, 1e-3), "seed": 7}),
    ("paper_two_link", "pd", {}),
    ("paper_scara", "fsmc", {"noise_std": {"q": 2e-4}, "seed": 3}),
    ("paper_scara", "fuzzy_smc", {}),
    ("paper_scara", "pd", {}),
    # Model-based controllers: the nominal model (not the plant) inside the kernel.
    ("paper_two_link", "smc", {}),
    ("paper_two_link", "smc_bl", {"noise_std": (1e-4, 1e-3), "seed": 5}),
    ("paper_two_link", "pd_gravity", {}),
    ("paper_two_link", "ctc", {}),
    ("paper_scara", "smc", {}),
    ("paper_scara", "smc_bl", {}),
    ("paper_scara", "ctc", {"noise_std": {"q": 2e-4}, "seed": 3}),
    ("ur5", "smc_bl", {}),
    ("ur5", "ctc", {}),
]


@pytest.mark.slow
@pytest.mark.parametrize("scenario, label, options", CASES)
def test_compiled_loop_reproduces_the_python_engine(scenario, label, options):
    # The scenarios carry the perturbed plant, d = 5 sin 3t and Coulomb friction;
    # paper_scara integrates with 8 RK4 substeps.
    sc = load_scenario(scenario)
    a = sc.run(label, duration=2.0, engine="python", **options)
    b = sc.run(label, duration=2.0, engine="compiled", **options)
    _assert_same_run(a, b)


def test_saturation_tanh_friction_and_difference_init_match():
    # Low effort limits so that saturation binds, smooth Coulomb model, ds_init="difference".
    sc = load_scenario("paper_two_link")
    nominal = sc.nominal_robot()
    plant = sc.plant(nominal).with_friction(coulomb_velocity_scale=0.05)
    plant.model.effortLimit[:] = [12.0, 6.0]
    params = dict(sc.controllers["fsmc"]["params"], ds_init="difference")
    runs = {}
    ctrls = {}
    for engine in ("python", "compiled"):
        ctrls[engine] = make_controller("fsmc", nominal, **params)
        runs[engine] = simulate(
            plant,
            ctrls[engine],
            sc.make_reference(),
            2.0,
            disturbance=sc.make_disturbance(),
            engine=engine,
        )
    sat = runs["python"].metadata["saturation"]
    assert sat["hit"] and min(sat["count"]) > 0
    _assert_same_run(runs["python"], runs["compiled"])
    # The controller object is left in the same state (signals and filter memory).
    p, c = ctrls["python"], ctrls["compiled"]
    for name in p.signal_names:
        np.testing.assert_allclose(c.signals[name], p.signals[name], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(c.ds_filtered, p.ds_filtered, rtol=1e-9, atol=1e-6)
    assert c.samples == p.samples == 2001


def test_continuous_joints_match():
    robot = load_robot("double_pendulum_continuous")
    ref = Quintic([0.0, 0.0], [4.0, -1.0], move_time=1.0)  # joint 1 goes past pi
    a, b = (
        simulate(robot, PD(robot, kp=0.5, kd=0.1), ref, 2.0, engine=e)
        for e in ("python", "compiled")
    )
    assert a.q[:, 0].max() > math.pi
    _assert_same_run(a, b)


def test_divergence_has_the_same_time_and_joint(two_link_robot):
    plant = two_link_robot
    ref = MultiSine([0.3, 0.4])
    errors = {}
    for engine in ("python", "compiled"):
        # A far too stiff PD at 1 kHz is unstable as a sampled loop.
        ctrl = PD(plant, kp=2e5, kd=5e3)
        with pytest.raises(SimulationDiverged) as info:
            simulate(plant, ctrl, ref, 5.0, saturate=False, engine=engine)
        errors[engine] = info.value
    assert errors["compiled"].time == errors["python"].time
    assert errors["compiled"].joint == errors["python"].joint
    assert 0.0 < errors["python"].time < 5.0


def test_nan_at_the_fuzzy_engine_gives_the_python_error(two_link_robot):
    plant = two_link_robot
    ref = lambda t: (np.array([0.3, math.nan if t > 0.05 else 0.4]), np.zeros(2), np.zeros(2))  # noqa: E731
    messages = []
    for engine in ("python", "compiled"):
        ctrl = make_controller("fsmc", plant, kp=55.0, kd=22.0, k=50.0)
        with pytest.raises(InputError) as info:
            simulate(plant, ctrl, ref, 0.2, engine=engine, check_reference=False)
        messages.append(str(info.value))
    assert messages[0] == messages[1] and "NaN" in messages[0]


def test_unsupported_cases_fall_back_or_say_why(two_link_robot):
    plant = two_link_robot
    ref = MultiSine([0.3, 0.4])
    # Model-based controllers are compiled with their own nominal model ...
    smc = make_controller("smc", load_robot("two_link_payload"), kp=55.0, kd=22.0, k=50.0)
    assert simulate(plant, smc, ref, 0.05).metadata["simulate"]["engine"] == "compiled"

    # ... unless that model is not a plain Robot (a subclass may change M, N, G or H) ...
    class MyRobot(type(plant)):
        pass

    nominal = load_robot("two_link_payload")
    nominal.__class__ = MyRobot
    smc = make_controller("smc", nominal, kp=55.0, kd=22.0, k=50.0)
    res = simulate(plant, smc, ref, 0.05)
    assert res.metadata["simulate"]["engine"] == "python"
    assert "MyRobot" in res.metadata["simulate"]["engine_fallback"]
    # ... and "compiled" says why.
    with pytest.raises(InputError, match="engine='compiled'.*'smc'.*MyRobot"):
        simulate(plant, smc, ref, 0.05, engine="compiled")

    # A custom controller (even a PD subclass) is not compiled: its law may differ.
    class Custom(PD):
        def _compute(self, t, q, v, qd, vd, ad):
            return 2.0 * super()._compute(t, q, v, qd, vd, ad)

    res = simulate(plant, Custom(plant, kp=1.0, kd=1.0), ref, 0.05)
    assert res.metadata["simulate"]["engine"] == "python"

    class Zero(Controller):
        def _compute(self, t, q, v, qd, vd, ad):
            return np.zeros(self.n)

    with pytest.raises(InputError, match="has no law"):
        simulate(plant, Zero(plant), ref, 0.05, engine="compiled")

    # A joint type without a compiled model (a spherical joint).
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(jid, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())

    class Plant:
        name = "ball"

    Plant.model = model
    got, why = _compiled.plan(Plant(), PD(plant, kp=1.0, kd=1.0))
    assert got is None and "ball" in why and "JointModelSpherical" in why

    # Supported by default, and the Python engine on request.
    pd = PD(plant, kp=55.0, kd=22.0)
    assert simulate(plant, pd, ref, 0.05).metadata["simulate"]["engine"] == "compiled"
    assert simulate(plant, pd, ref, 0.05, engine="python").metadata["simulate"]["engine"] == (
        "python"
    )
    with pytest.raises(InputError, match="engine='numba'"):
        simulate(plant, pd, ref, 0.05, engine="numba")
