"""Tests of fsmc_pin.analysis.properties against references typed from the paper and docs/paper.md.

The closed-form models below are written from the paper's printed equations
(Sec. 5.1, eq. 33-38; Sec. 5.2, eq. 41-47) and docs/paper.md, independently of
the URDF files and of Pinocchio.
"""

import numpy as np
import pytest

from fsmc_pin import load_robot
from fsmc_pin.analysis.properties import (
    KF_MIN,
    ClosedFormModel,
    _RobotDynamics,
    check_properties,
    format_report,
    reaching_gain_margin,
)
from fsmc_pin.errors import GainError, InputError

g0 = 9.81  # Pinocchio's default gravity, as in the URDFs

# -- two-link arm with payload (Sec. 5.1) -----------------------------------
m1 = m2 = 1.0
l1 = l2 = 1.0
lc1 = lc2 = 0.5
I1 = I2 = 0.2
mp = 0.5  # docs/paper.md U9: assumed payload
fv2, fc2 = 0.1, 0.1


def two_link_M(q):
    c2 = np.cos(q[1])
    A11 = I1 + I2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
    A11 += mp * (l1**2 + 2 * l1 * l2 * c2 + l2**2)
    A12 = I2 + m2 * (l1 * lc2 * c2 + lc2**2) + mp * (l1 * l2 * c2 + l2**2)
    A22 = I2 + m2 * lc2**2 + mp * l2**2
    return np.array([[A11, A12], [A12, A22]])


def _two_link_N(b, v):
    return np.array([[-b * v[1], -b * (v[0] + v[1])], [b * v[0], 0.0]])


def two_link_N_printed(q, v):
    b = m2 * l1 * lc2 * np.sin(q[1])  # eq. (37) as printed: no payload
    return _two_link_N(b, v)


def two_link_N_corrected(q, v):
    b = (m2 * lc2 + mp * l2) * l1 * np.sin(q[1])  # docs/paper.md E8
    return _two_link_N(b, v)


def two_link_G(q):
    k = m2 * lc2 + mp * l2
    G1 = (m1 * lc1 + m2 * l1 + mp * l1) * g0 * np.cos(q[0]) + k * g0 * np.cos(q[0] + q[1])
    return np.array([G1, k * g0 * np.cos(q[0] + q[1])])


def two_link_H(v):
    return fv2 * v + fc2 * np.sign(v)


# -- three-link SCARA (Sec. 5.2) --------------------------------------------
sm1, sm2, sm3 = 1.0, 0.8, 0.5
sl1 = sl2 = 1.0  # docs/paper.md U11: assumed lengths


def scara_D(q):
    c2 = np.cos(q[1])
    D11 = sl1**2 * sm1 / 3 + (sl1**2 + sl1 * sl2 * c2 + sl2**2 / 3) * sm2
    D11 += (sl1**2 + 2 * sl1 * sl2 * c2 + sl2**2) * sm3  # docs/paper.md E11: cos q2 restored
    D12 = -(0.5 * sl1 * sl2 * c2 + sl2**2 / 3) * sm2 - (sl1 * sl2 * c2 + sl2**2) * sm3
    D22 = sl2**2 * sm2 / 3 + sl2**2 * sm3
    return np.array([[D11, D12, 0.0], [D12, D22, 0.0], [0.0, 0.0, sm3]])


def scara_C_printed(q, v):
    s2 = np.sin(q[1])
    C11 = -sl1 * sl2 * s2 * v[1] * sm2 - 2 * sl1 * sl2 * s2 * v[1] * sm3  # eq. (45)
    C12 = -0.5 * sl1 * sl2 * s2 * v[1] * sm2 - sl1 * sl2 * s2 * v[1] * sm3  # eq. (46)
    C21 = -0.5 * sl1 * sl2 * s2 * v[0] * sm2 - sl1 * sl2 * s2 * v[0] * sm3  # eq. (47)
    return np.array([[C11, C12, 0.0], [C21, 0.0, 0.0], [0.0, 0.0, 0.0]])


def scara_C_corrected(q, v):
    beta = (sm2 / 2 + sm3) * sl1 * sl2 * np.sin(q[1])  # docs/paper.md E14, Christoffel form
    return np.array(
        [[-beta * v[1], -beta * (v[0] - v[1]), 0.0], [beta * v[0], 0.0, 0.0], [0.0, 0.0, 0.0]]
    )


def scara_G(q):
    return np.array([0.0, 0.0, -sm3 * g0])


def scara_H(v):
    return 0.2 * v + 12.0 * np.sign(v)


PI = np.pi
TWO_LINK_LIMITS = dict(position_limits=([-PI, -PI], [PI, PI]), velocity_limits=[10.0, 10.0])
SCARA_LIMITS = dict(position_limits=([-PI, -PI, -1.0], [PI, PI, 1.0]), velocity_limits=10.0)


def two_link(N):
    return ClosedFormModel(two_link_M, N, two_link_G, two_link_H, nv=2, **TWO_LINK_LIMITS)


def scara(C):
    return ClosedFormModel(scara_D, C, scara_G, scara_H, nv=3, **SCARA_LIMITS)


def test_urdfs_are_the_closed_form_arms(two_link_robot, scara_robot):
    # The URDF the checks pass on is the same arm as the corrected equations.
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        np.testing.assert_allclose(two_link_robot.mass_matrix(q), two_link_M(q), atol=1e-12)
        np.testing.assert_allclose(
            two_link_robot.coriolis_matrix(q, v), two_link_N_corrected(q, v), atol=1e-12
        )
        np.testing.assert_allclose(two_link_robot.gravity(q), two_link_G(q), atol=1e-12)
        q, v = np.r_[rng.uniform(-3, 3, 2), 0.3], rng.uniform(-3, 3, 3)
        np.testing.assert_allclose(scara_robot.mass_matrix(q), scara_D(q), atol=1e-12)
        np.testing.assert_allclose(
            scara_robot.coriolis_matrix(q, v), scara_C_corrected(q, v), atol=1e-12
        )
        np.testing.assert_allclose(scara_robot.gravity(q), scara_G(q), atol=1e-12)


# -- Property 6 can fail: the paper's printed Coriolis terms ----------------


def test_printed_scara_coriolis_fails_property_6_urdf_passes(scara_robot):
    printed = check_properties(scara(scara_C_printed), samples=200, seed=1, refine=False)
    assert printed["property_6"].passed is False
    assert printed["property_6"].max_error > 0.1  # an O(1) defect, not rounding
    # The Euler-Lagrange consistency of Property 2 catches it too.
    assert printed["property_2"].passed is False
    assert not printed.passed

    corrected = check_properties(scara(scara_C_corrected), samples=200, seed=1, refine=False)
    assert corrected["property_6"].passed and corrected["property_2"].passed
    assert corrected["property_6"].max_error < 1e-6

    urdf = check_properties(scara_robot, samples=200, seed=1)
    assert urdf.passed, format_report(urdf)
    assert urdf["property_6"].max_error < 1e-6


def test_printed_two_link_b_fails_property_6_urdf_passes(two_link_robot):
    printed = check_properties(two_link(two_link_N_printed), samples=200, seed=2, refine=False)
    assert printed["property_6"].passed is False
    assert printed["property_6"].max_error > 0.05
    corrected = check_properties(two_link(two_link_N_corrected), samples=200, seed=2)
    assert corrected.passed, format_report(corrected)
    urdf = check_properties(two_link_robot, samples=200, seed=2)
    assert urdf.passed, format_report(urdf)


def test_printed_b_is_right_without_payload():
    # With mp = 0 the printed b is the correct one: the check is about the
    # payload term, not about the form of N.
    global mp
    saved = mp
    try:
        mp = 0.0
        rep = check_properties(two_link(two_link_N_printed), samples=100, seed=0, refine=False)
    finally:
        mp = saved
    assert rep["property_6"].passed and rep["property_2"].passed


# -- bounds against closed-form maxima --------------------------------------


def test_two_link_bounds_match_closed_form(two_link_robot):
    rep = check_properties(two_link_robot, samples=300, seed=0)
    # k4 = max ||G||: at q1 = q2 = 0, G = (3 g, g) (m1 lc1 + m2 l1 + mp l1 = 2).
    assert rep["property_4"].value == pytest.approx(np.sqrt(10) * g0, rel=1e-4)
    # k1 and the smallest eigenvalue over q2 on a fine grid of the closed form.
    eig = np.array([np.linalg.eigvalsh(two_link_M([0, t])) for t in np.linspace(-PI, PI, 20001)])
    assert rep["property_1"].value == pytest.approx(eig[:, -1].max(), rel=1e-5)
    assert rep["property_1"].details["min_eigenvalue"] == pytest.approx(eig[:, 0].min(), rel=1e-4)
    # Property 3 from the paper's coefficients: k3 = 0.1, H0 = ||(0.1, 0.1)||.
    assert rep["property_3"].details["k3"] == pytest.approx(0.1)
    assert rep["property_3"].details["H0"] == pytest.approx(np.hypot(0.1, 0.1))
    # Property 2 per unit velocity: N = b * [[-v2, -(v1+v2)], [v1, 0]] with
    # |b| <= (m2 lc2 + mp l2) l1 = 1 at q2 = pi/2; the estimate must reach the
    # supremum of ||N|| / ||v|| (a grid over the unit circle, error ~1e-8)
    # and not exceed it.
    grid = [
        np.linalg.norm(two_link_N_corrected([0, PI / 2], [np.cos(a), np.sin(a)]), 2)
        for a in np.linspace(0, 2 * PI, 20001)
    ]
    k2u = rep["property_2"].details["k2_per_unit_velocity"]
    assert k2u <= max(grid) * (1 + 1e-7)
    assert k2u == pytest.approx(max(grid), rel=1e-3)


def test_closed_form_friction_estimate():
    rep = check_properties(two_link(two_link_N_corrected), samples=400, seed=0, refine=False)
    d = rep["property_3"].details
    assert d["k3"] == pytest.approx(0.1, rel=1e-9)
    assert d["H0"] <= np.hypot(0.1, 0.1) + 1e-12
    assert d["H0"] > 0.1  # close to the offset ||F_c|| = 0.141 near v = 0
    assert rep["property_3"].passed


# -- Property 1 can fail ------------------------------------------------------


def test_property_1_fails_on_asymmetric_or_indefinite_M():
    def asym(q):
        M = two_link_M(q)
        M[0, 1] += 0.01
        return M

    rep = check_properties(
        ClosedFormModel(asym, two_link_N_corrected, two_link_G, nv=2), samples=50, refine=False
    )
    assert rep["property_1"].passed is False

    def indefinite(q):
        return two_link_M(q) - np.eye(2) * 0.5  # smallest eigenvalue of M is ~0.15

    rep = check_properties(
        ClosedFormModel(indefinite, two_link_N_corrected, two_link_G, nv=2), samples=50
    )
    assert rep["property_1"].passed is False
    assert rep["property_1"].details["min_eigenvalue"] < 0


# -- linear parameterization -------------------------------------------------

PARAM_NAMES = ["I1", "I2", "m1", "m2", "mp", "v", "p"]
PHI = np.array([I1, I2, m1, m2, mp, fv2, fc2])


def _param_two_link(square_m2: bool):
    """Two-link arm as a function of phi; optionally with a term in m2^2."""

    def M(q, phi):
        i1, i2, a1, a2, ap = phi[:5]
        a2sq = a2**2 if square_m2 else a2  # a deliberate m2^2 dependence
        c2 = np.cos(q[1])
        A11 = i1 + i2 + a1 * lc1**2 + a2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
        A11 += ap * (l1**2 + 2 * l1 * l2 * c2 + l2**2)
        A12 = i2 + a2 * (l1 * lc2 * c2 + lc2**2) + ap * (l1 * l2 * c2 + l2**2)
        A22 = i2 + a2sq * lc2**2 + ap * l2**2
        return np.array([[A11, A12], [A12, A22]])

    def N(q, v, phi):
        return _two_link_N((phi[3] * lc2 + phi[4] * l2) * l1 * np.sin(q[1]), v)

    def G(q, phi):
        _, _, a1, a2, ap = phi[:5]
        k = a2 * lc2 + ap * l2
        G1 = (a1 * lc1 + a2 * l1 + ap * l1) * g0 * np.cos(q[0]) + k * g0 * np.cos(q[0] + q[1])
        return np.array([G1, k * g0 * np.cos(q[0] + q[1])])

    def H(v, phi):
        return phi[5] * v + phi[6] * np.sign(v)

    return ClosedFormModel(
        M, N, G, H, nv=2, parameters=PHI, parameter_names=PARAM_NAMES, **TWO_LINK_LIMITS
    )


def test_linear_parameterization_closed_form_passes():
    rep = check_properties(_param_two_link(False), samples=100, seed=0, refine=False)
    lp = rep["linear_parameterization_c"]
    assert lp.passed, lp
    assert lp.details["parameters"] == 7
    # One combination has no effect (worked out by hand from eq. 34-38 with
    # l1 = l2 = 1, lc1 = lc2 = 0.5): the columns satisfy
    # Y_mp - 2 Y_m2 + 2 Y_m1 + (Y_I1 - Y_I2) / 2 = 0, so the rank is 7 - 1.
    assert lp.details["rank"] == 6
    z = np.array([0.5, -0.5, 2.0, -2.0, 1.0, 0.0, 0.0])
    cf = _param_two_link(False)
    q, v = np.array([0.3, -1.1]), np.array([0.7, 0.2])
    np.testing.assert_allclose(cf.M(q, PHI + z), cf.M(q, PHI), atol=1e-12)
    np.testing.assert_allclose(cf.N(q, v, PHI + z), cf.N(q, v, PHI), atol=1e-12)
    np.testing.assert_allclose(cf.G(q, PHI + z), cf.G(q, PHI), atol=1e-12)


def test_nonlinear_parameter_dependence_fails_linearity():
    rep = check_properties(_param_two_link(True), samples=100, seed=0, refine=False)
    lp = rep["linear_parameterization_c"]
    assert lp.passed is False
    assert lp.details["error_linearity"] > 1e-3
    assert not rep.passed


def test_robot_regressors_and_base_parameter_counts(two_link_robot, scara_robot):
    # Base parameters from the regrouping rules (Gautier-Khalil):
    # planar 2R in a vertical plane: ZZ1R, MX1R, MY1, ZZ2, MX2, MY2 = 6,
    # plus viscous and Coulomb friction per joint = 10;
    # RRP SCARA with vertical axes: ZZ1R, ZZ2R, MX2R, MY2R, M3 = 5, plus 6 = 11.
    for robot, p, rank in ((two_link_robot, 24, 10), (scara_robot, 36, 11)):
        rep = check_properties(robot, samples=100, seed=0, refine=False)
        for name in ("linear_parameterization_a", "linear_parameterization_b"):
            assert rep[name].passed and rep[name].max_error < 1e-9
        lb, lc = rep["linear_parameterization_b"], rep["linear_parameterization_c"]
        assert lb.details["parameters"] == p and lb.details["rank"] == rank
        assert lc.passed and lc.details["rank"] == rank


def test_regressor_accounts_for_armature():
    robot = load_robot("two_link_payload")
    robot.model.armature = np.array([0.05, 0.02])  # rnea includes armature q''
    rep = check_properties(robot, samples=50, seed=0, refine=False)
    assert rep["linear_parameterization_a"].passed
    assert rep["linear_parameterization_b"].passed
    assert rep["linear_parameterization_b"].details["parameters"] == 26
    assert rep["linear_parameterization_c"].passed


# -- reaching gain (eq. 31) and Property 5 -----------------------------------


def test_reaching_gain_margin_formula():
    m = reaching_gain_margin([90.0, 45.0], rho=2.0, disturbance_bound=1.0)
    assert KF_MIN == pytest.approx(1 / 9)
    assert m["kr_min"] == pytest.approx(5.0)
    assert m["margin"] == pytest.approx(2.0)


def test_reaching_gain_in_report(two_link_robot):
    rep = check_properties(
        two_link_robot, samples=100, seed=0, disturbance_bound=5.0, reaching_gain=50.0
    )
    rg = rep["reaching_gain"]
    # rho = (k2 + k3) V + H0 + k4 with V = ||(10, 10)||, A = 0.
    d2, d3 = rep["property_2"].details, rep["property_3"].details
    rho = (d2["k2"] + d3["k3"]) * np.hypot(10, 10) + d3["H0"] + rep["property_4"].value
    assert rg.details["rho"] == pytest.approx(rho)
    assert rg.value == pytest.approx(50 / 9 - rho - 5.0)
    assert rg.passed is False  # the paper's k = 50 is far from this sufficient bound
    assert rep["property_5"].value == 5.0 and rep["property_5"].passed is None
    big = 9 * (rho + 5.0) + 9
    assert check_properties(
        two_link_robot, samples=100, seed=0, disturbance_bound=5.0, reaching_gain=big
    )["reaching_gain"].passed


# -- reproducibility and bad input ---------------------------------------------


def test_seeded_and_reproducible(two_link_robot):
    a = check_properties(two_link_robot, samples=60, seed=7).to_dict()
    b = check_properties(two_link_robot, samples=60, seed=7).to_dict()
    c = check_properties(two_link_robot, samples=60, seed=8).to_dict()
    assert a == b
    assert (
        a["properties"][0]["details"]["k1_sampled"] != c["properties"][0]["details"]["k1_sampled"]
    )


@pytest.mark.parametrize(
    "kwargs",
    [
        {"samples": 0},
        {"samples": 2.5},
        {"seed": -1},
        {"disturbance_bound": -1.0},
        {"disturbance_bound": float("nan")},
        {"acceleration_bound": float("inf")},
        {"velocity_limits": [1.0, 0.0]},
        {"tolerances": {"nope": 1.0}},
    ],
)
def test_bad_input_is_one_line_error(two_link_robot, kwargs):
    with pytest.raises(InputError) as exc:
        check_properties(two_link_robot, **kwargs)
    assert "\n" not in str(exc.value)


def test_bad_gain_and_bad_closed_form(two_link_robot):
    robot = two_link_robot
    with pytest.raises(GainError):
        check_properties(robot, samples=10, reaching_gain=[1.0, 2.0, 3.0])
    wrong_shape = ClosedFormModel(lambda q: np.eye(3), two_link_N_corrected, two_link_G, nv=2)
    with pytest.raises(InputError, match="M\\(q\\) returned shape"):
        check_properties(wrong_shape, samples=5)
    nan_g = ClosedFormModel(two_link_M, two_link_N_corrected, lambda q: q * np.nan, nv=2)
    with pytest.raises(InputError, match="G\\(q\\) is not finite"):
        check_properties(nan_g, samples=5)
    with pytest.raises(InputError):
        ClosedFormModel(two_link_M, "not callable", two_link_G, nv=2)


# -- any arm of example-robot-data ---------------------------------------------

ARMS = [
    ("ur5", ()),
    ("panda", ("panda_finger_joint1", "panda_finger_joint2")),
    ("kinova", ()),
    ("double_pendulum_continuous", ()),
    ("xarm7", ()),
    ("z1", ()),
]


@pytest.mark.slow
@pytest.mark.parametrize("name,locks", ARMS)
def test_example_robot_data_arms_pass(name, locks):
    robot = load_robot(name, locked_joints=locks)
    rep = check_properties(robot, samples=80, seed=0, slotine_li_samples=16)
    assert rep.passed, format_report(rep)
    assert rep["property_1"].details["min_eigenvalue"] > 0


def test_continuous_joints_sample_the_whole_circle(kinova_robot):
    robot = kinova_robot
    rep = check_properties(robot, samples=200, seed=0, refine=False)
    assert rep.passed
    # Continuous joints map to [-pi, pi]; limited ones to their URDF range.
    dyn = _RobotDynamics(robot)
    types = robot.joint_types
    lo, hi = robot.position_limits
    for k, t in enumerate(types):
        if t == "continuous":
            assert (dyn.lo[k], dyn.hi[k]) == (-PI, PI)
        else:
            assert (dyn.lo[k], dyn.hi[k]) == (lo[k], hi[k])
