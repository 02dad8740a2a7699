"""The example plugin examples/passivity_controller keeps the contract and its law.

Three kinds of test: the contract checker's rules (one test each), the law's
torque against the formula of its docstring written again here with numpy
and direct Pinocchio calls on the controller's own nominal model (at random
states, and along a closed-loop run on a perturbed plant, which shows that
the engine evaluates M, N, G, H on the nominal model and not on the plant),
and its tracking on the example's scenario against the PD and against the
same law without its integral.
"""

import numpy as np
import pinocchio as pin
import pytest

import fsmc_pin
from fsmc_pin.control import resolve_controller
from fsmc_pin.sim.trajectories import paper_two_link_reference
from fsmc_pin.testing import parametrize_with_checks
from tests.support.paths import ROOT

EXAMPLE = ROOT / "examples" / "passivity_controller"
SPEC = f"{EXAMPLE / 'passivity.py'}:PassivityPI"


@parametrize_with_checks([SPEC])
def test_contract(controller, check):
    check(controller)


def _cls():
    return resolve_controller(SPEC).cls


def reference_torque(robot, c, z, q, v, qd, vd, ad):
    """The docstring's law, with M, C, g from Pinocchio and H from the Robot."""
    model, data = robot.model, robot.data
    x = robot.configuration(q)
    M = pin.crba(model, data, x)
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, x, v).copy()
    g = pin.computeGeneralizedGravity(model, data, x).copy()
    H = robot.friction_torque(v)
    e = qd - q
    z_next = np.clip(z + c.dt * e, -c.z_max, c.z_max)
    dz = (z_next - z) / c.dt
    vr = vd + c.lam * e + c.lam_i * z
    ar = ad + c.lam * (vd - v) + c.lam_i * dz
    s = vr - v
    tau = M @ ar + C @ vr + g + H + c.kd * s
    u_i = M @ (c.lam_i * dz) + C @ (c.lam_i * z) + c.kd * c.lam_i * z
    return tau, s, u_i, z_next


@pytest.mark.parametrize("spec", ["two_link_payload", "ur5"])
def test_torque_matches_the_formula_at_random_states(spec):
    robot = fsmc_pin.load_robot(spec)
    n = robot.nv
    rng = np.random.default_rng(7)
    c = _cls()(
        robot,
        lam=rng.uniform(1, 20, n),
        lam_i=rng.uniform(1, 100, n),
        kd=rng.uniform(1, 50, n),
        z_max=rng.uniform(0.01, 0.1, n),
    )
    for k in range(6):
        q = robot.joint_coordinates(robot.random_configuration(rng))
        v, qd, vd, ad = (rng.uniform(-1, 1, n) for _ in range(4))
        qd = q + 0.2 * qd
        z = rng.uniform(-1, 1, n) * c.z_max
        if k % 2:  # some joints held at the clamp, pushed further or pulled back
            z[::2] = np.sign(rng.uniform(-1, 1, z[::2].size)) * c.z_max[::2]
        c.set_state({"z": z})
        tau = c(0.0, q, v, qd, vd, ad)
        want, s, u_i, z_next = reference_torque(robot, c, z, q, v, qd, vd, ad)
        scale = max(1.0, np.abs(want).max())
        np.testing.assert_allclose(tau, want, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(c.signals["s"], s, rtol=0, atol=1e-12)
        np.testing.assert_allclose(c.signals["u_i"], u_i, rtol=0, atol=1e-9 * scale)
        np.testing.assert_array_equal(c.get_state()["z"], z_next)


def test_closed_loop_torque_is_the_formula_on_the_nominal_model(two_link_robot):
    nominal = two_link_robot
    plant = nominal.perturbed(mass=0.15, friction=0.15)
    c = _cls()(nominal)
    ref = paper_two_link_reference()
    res = fsmc_pin.simulate(plant, c, ref, 0.5, engine="compiled", saturate=False)
    assert res.metadata["simulate"]["engine"] == "compiled"
    z = np.zeros(nominal.nv)
    err_nominal = err_plant = 0.0
    for k in range(res.t.size - 1):  # the last sample's torque is not the law's
        args = (res.q[k], res.v[k], res.qd[k], res.vd[k], res.ad[k])
        want, _, _, z_next = reference_torque(nominal, c, z, *args)
        on_plant = reference_torque(plant, c, z, *args)[0]
        scale = max(1.0, np.abs(want).max())
        err_nominal = max(err_nominal, np.abs(res.tau_cmd[k] - want).max() / scale)
        err_plant = max(err_plant, np.abs(res.tau_cmd[k] - on_plant).max() / scale)
        z = z_next
    assert err_nominal < 1e-9
    assert err_plant > 1e-3  # the plant's terms would give another torque


def test_it_tracks_the_scenario_better_than_the_pd_and_than_without_its_integral():
    # Measured (fsmc-pin run examples/passivity_controller/scenario.toml): IAE summed
    # over the joints 0.145 rad s (passivity_pi), 0.206 (passivity_pd, z_max = 0), 16.0 (pd).
    sc = fsmc_pin.load_scenario(EXAMPLE / "scenario.toml")
    labels = ("passivity_pi", "passivity_pd", "pd")
    iae = {k: float(np.sum(sc.run(k).metrics()["iae"])) for k in labels}
    assert iae["passivity_pi"] < 0.1 * iae["pd"]
    assert iae["passivity_pi"] < iae["passivity_pd"]
