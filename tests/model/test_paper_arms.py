"""The paper's two arms in urdf/ against closed-form equations written from docs/paper.md.

The equations below are typed from docs/paper.md (corrections E7-E15)
and the paper's eq. (33)-(47), independently of the URDF files: the test
passes only if Pinocchio, reading the URDF, reproduces them to 1e-12. The
printed typos (two-link b without the payload, SCARA D11/D12 without cos q2)
are shown to disagree with the URDF, so the correction is documented by a test.
"""

import numpy as np
import pytest

from fsmc_pin import load_robot

G0 = 9.81
RNG_STATES = 200


# --- two-link arm with payload, Sec. 5.1 --------------------------------------
M1 = M2 = 1.0
L1 = L2 = 1.0
LC1 = LC2 = 0.5
I1 = I2 = 0.2
MP = 0.5  # assumed payload (docs/paper.md, U9)
V_VISC = 0.1
P_COUL = 0.1


def two_link_M(q):
    c2 = np.cos(q[1])
    a11 = I1 + I2 + M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
    a11 += MP * (L1**2 + 2 * L1 * L2 * c2 + L2**2)
    a12 = I2 + M2 * (L1 * LC2 * c2 + LC2**2) + MP * (L1 * L2 * c2 + L2**2)
    a22 = I2 + M2 * LC2**2 + MP * L2**2
    return np.array([[a11, a12], [a12, a22]])


def two_link_N(q, v, *, printed=False):
    if printed:  # eq. (37) as printed: the payload is missing
        b = M2 * L1 * LC2 * np.sin(q[1])
    else:
        b = (M2 * LC2 + MP * L2) * L1 * np.sin(q[1])
    return np.array([[-b * v[1], -b * (v[0] + v[1])], [b * v[0], 0.0]])


def two_link_G(q):
    g1 = (M1 * LC1 + M2 * L1 + MP * L1) * G0 * np.cos(q[0])
    g1 += (M2 * LC2 + MP * L2) * G0 * np.cos(q[0] + q[1])
    g2 = (M2 * LC2 + MP * L2) * G0 * np.cos(q[0] + q[1])
    return np.array([g1, g2])


# --- three-link RRP SCARA, Sec. 5.2 --------------------------------------------
SM1, SM2, SM3 = 1.0, 0.8, 0.5
SL1 = SL2 = 1.0  # assumed (docs/paper.md, U11)


def scara_D(q, *, printed=False):
    c2 = np.cos(q[1])
    if printed:  # eq. (42)-(43) as printed: cos q2 missing from the m3 terms
        m3_11 = (SL1**2 + 2 * SL1 * SL2 + SL2**2) * SM3
        m3_12 = -(SL1 * SL2 + SL2**2) * SM3
    else:
        m3_11 = (SL1**2 + 2 * SL1 * SL2 * c2 + SL2**2) * SM3
        m3_12 = -(SL1 * SL2 * c2 + SL2**2) * SM3
    d11 = SL1**2 * SM1 / 3 + (SL1**2 + SL1 * SL2 * c2 + SL2**2 / 3) * SM2 + m3_11
    d12 = -(0.5 * SL1 * SL2 * c2 + SL2**2 / 3) * SM2 + m3_12
    d22 = SL2**2 * SM2 / 3 + SL2**2 * SM3
    return np.array([[d11, d12, 0.0], [d12, d22, 0.0], [0.0, 0.0, SM3]])


def scara_C(q, v):
    beta = (SM2 / 2 + SM3) * SL1 * SL2 * np.sin(q[1])
    return np.array(
        [[-beta * v[1], -beta * (v[0] - v[1]), 0.0], [beta * v[0], 0.0, 0.0], [0.0, 0.0, 0.0]]
    )


def scara_G(q):
    return np.array([0.0, 0.0, -SM3 * G0])


def _states(robot, seed):
    rng = np.random.default_rng(seed)
    for _ in range(RNG_STATES):
        q = robot.random_configuration(rng)
        v = rng.uniform(-3, 3, robot.nv)
        yield q, v


def test_two_link_matches_corrected_equations(two_link_robot):
    robot = two_link_robot
    assert robot.nq == robot.nv == 2
    for q, v in _states(robot, 1):
        np.testing.assert_allclose(robot.mass_matrix(q), two_link_M(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            robot.coriolis_matrix(q, v), two_link_N(q, v), rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(robot.gravity(q), two_link_G(q), rtol=0, atol=1e-12)
        H = V_VISC * v + P_COUL * np.sign(v)
        np.testing.assert_allclose(robot.friction_torque(v), H, rtol=0, atol=1e-15)


def test_two_link_printed_b_disagrees_with_urdf(two_link_robot):
    robot = two_link_robot
    worst = 0.0
    for q, v in _states(robot, 2):
        err = np.abs(robot.coriolis_matrix(q, v) - two_link_N(q, v, printed=True)).max()
        worst = max(worst, err)
    # The payload term mp l2 l1 sin q2 is 0.5 * sin q2 per unit velocity: far from 1e-12.
    assert worst > 0.1


def test_scara_matches_corrected_equations(scara_robot):
    robot = scara_robot
    assert robot.joint_types == ["revolute", "revolute", "prismatic"]
    for q, v in _states(robot, 3):
        np.testing.assert_allclose(robot.mass_matrix(q), scara_D(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(robot.coriolis_matrix(q, v), scara_C(q, v), rtol=0, atol=1e-12)
        np.testing.assert_allclose(robot.gravity(q), scara_G(q), rtol=0, atol=1e-12)
        H = 0.2 * v + 12.0 * np.sign(v)
        np.testing.assert_allclose(robot.friction_torque(v), H, rtol=0, atol=1e-14)


def test_scara_printed_D11_D12_disagree_with_urdf(scara_robot):
    robot = scara_robot
    err11, err12 = 0.0, 0.0
    for q, _ in _states(robot, 4):
        diff = robot.mass_matrix(q) - scara_D(q, printed=True)
        err11 = max(err11, abs(diff[0, 0]))
        err12 = max(err12, abs(diff[0, 1]))
    # The m3 terms differ by 2 l1 l2 (1 - cos q2) m3 and l1 l2 (1 - cos q2) m3.
    assert err11 > 0.5 and err12 > 0.25


@pytest.mark.parametrize("name", ["two_link_payload", "scara3"])
def test_paper_arm_equation_of_motion(name):
    """Eq. (1) assembled from the closed forms equals Robot.inverse_dynamics."""
    robot = load_robot(name)
    M, N, G = (
        (two_link_M, two_link_N, two_link_G)
        if name == "two_link_payload"
        else (scara_D, scara_C, scara_G)
    )
    rng = np.random.default_rng(5)
    for q, v in _states(robot, 5):
        a = rng.uniform(-5, 5, robot.nv)
        tau = M(q) @ a + N(q, v) @ v + G(q) + robot.viscous * v + robot.coulomb * np.sign(v)
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a), tau, rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau), a, rtol=0, atol=1e-9)


@pytest.mark.parametrize("mp", [0.0, 1.0])
def test_payload_variants_match_closed_form(mp, two_link_robot):
    """with_point_mass changes the payload; the closed form with that mp must follow."""
    global MP
    robot = two_link_robot.with_point_mass("joint2", mp - 0.5, [1.0, 0.0, 0.0])
    saved, MP = MP, mp
    try:
        for q, v in _states(robot, 6):
            np.testing.assert_allclose(robot.mass_matrix(q), two_link_M(q), atol=1e-12)
            np.testing.assert_allclose(robot.coriolis_matrix(q, v), two_link_N(q, v), atol=1e-12)
            np.testing.assert_allclose(robot.gravity(q), two_link_G(q), atol=1e-12)
    finally:
        MP = saved
