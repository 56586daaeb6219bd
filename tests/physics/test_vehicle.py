"""The octocopter as a rigid body (eqs 1-7) and its rotor allocation.

References are independent: scipy's rotations, the paper's matrix of eq 2, conservation laws of
torque-free motion, and the moment arm of each rotor.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from tmav_gym.config import SimConfig
from tmav_gym.physics import params as P
from tmav_gym.physics import vehicle as V
from tmav_gym.physics.lanes import rates, step_held

INERTIA = np.array([0.0628, 0.0762, 0.1014])  # Table 1


@pytest.fixture(scope="module")
def p():
    return SimConfig().params_array()


def wxyz(rot: Rotation) -> np.ndarray:
    x, y, z, w = rot.as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def random_rotation(rng) -> Rotation:
    return Rotation.from_rotvec(rng.normal(0.0, 1.0, 3))


# ---- kinematics (eqs 1-3) -----------------------------------------------------------------------


def test_rotation_matrix_matches_scipy():
    rng = np.random.default_rng(4)
    for _ in range(50):
        r = random_rotation(rng)
        np.testing.assert_allclose(V.rotation_matrix(wxyz(r)), r.as_matrix(), atol=1e-12)
        np.testing.assert_allclose(V.quaternion_from_matrix(r.as_matrix()), wxyz(r), atol=1e-12)


def test_quaternion_rate_is_eq_2():
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = wxyz(random_rotation(rng))
        w = rng.normal(0.0, 3.0, 3)
        cross = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])  # eq 3
        omega = np.zeros((4, 4))
        omega[0, 1:] = -w
        omega[1:, 0] = w
        omega[1:, 1:] = -cross
        omega *= 0.5  # eq 2
        np.testing.assert_allclose(V.quaternion_rate(q, w), omega @ q, atol=1e-12)  # eq 1


def test_quaternion_rate_matches_a_rotation_by_finite_differences():
    """omega is in S_B: R(t) = R0 exp(t [omega x]); the central difference of q(t) is q_dot."""
    rng = np.random.default_rng(6)
    dt = 1e-5
    for _ in range(20):
        r0 = random_rotation(rng)
        w = rng.normal(0.0, 3.0, 3)
        q_plus = wxyz(r0 * Rotation.from_rotvec(w * dt))
        q_minus = wxyz(r0 * Rotation.from_rotvec(-w * dt))
        fd = (q_plus - q_minus) / (2 * dt)
        np.testing.assert_allclose(V.quaternion_rate(wxyz(r0), w), fd, atol=1e-7)


def test_body_rate_integrates_to_the_right_rotation(p):
    """The simulator's state rates: the attitude after 0.5 s of constant body rate (no torque
    needed about a principal axis) is R0 exp(t [omega x])."""
    rng = np.random.default_rng(7)
    r0 = random_rotation(rng)
    w = np.array([0.0, 0.0, 2.0])  # a principal axis: omega stays constant without torque
    cfg = SimConfig(tethered=False)
    pf, n = cfg.params_array(), cfg.n_nodes
    y = np.zeros(P.state_size(n))
    y[P.S_QUAT:P.S_QUAT + 4] = wxyz(r0)
    y[P.S_OMEGA:P.S_OMEGA + 3] = w
    h = 1e-3
    for k in range(500):
        y = step_held(y, np.zeros(4), k * h, h, 1, pf, np.zeros(P.N_WIND), np.zeros((0, 3)), n)
    expected = (r0 * Rotation.from_rotvec(w * 0.5)).as_matrix()
    np.testing.assert_allclose(V.rotation_matrix(y[P.S_QUAT:P.S_QUAT + 4]), expected, atol=1e-6)


# ---- dynamics (eqs 4-5) -------------------------------------------------------------------------


def test_euler_equation_values(p):
    w = np.array([1.0, -2.0, 0.5])
    tau = np.array([0.1, 0.2, -0.3])
    h = INERTIA * w
    expected = (tau - np.cross(w, h)) / INERTIA  # eq 4: tau = I w_dot + w x I w
    np.testing.assert_allclose(V.angular_acceleration(w, tau, p), expected, rtol=1e-12)


def test_torque_free_motion_conserves_momentum_and_energy(p):
    w0 = np.array([3.0, 0.4, -1.5])  # near the intermediate axis: a tumbling motion

    def f(t, w):
        return V.angular_acceleration(w, np.zeros(3), p)

    sol = solve_ivp(f, (0.0, 3.0), w0, rtol=1e-11, atol=1e-12, dense_output=True)
    W = sol.y.T
    h = np.linalg.norm(W * INERTIA, axis=1)
    e = 0.5 * np.sum(INERTIA * W * W, axis=1)
    assert np.ptp(W[:, 0]) > 0.1  # it does move
    np.testing.assert_allclose(h, h[0], rtol=1e-8)
    np.testing.assert_allclose(e, e[0], rtol=1e-8)


def test_simulator_step_conserves_world_angular_momentum():
    """Torque-free tumbling through the simulator's own step (quaternion and omega together): the
    world-frame angular momentum R I omega and the kinetic energy stay constant."""
    cfg = SimConfig(tethered=False)
    p, n = cfg.params_array(), cfg.n_nodes
    y = np.zeros(P.state_size(n))
    y[P.S_QUAT] = 1.0
    y[P.S_OMEGA:P.S_OMEGA + 3] = [0.5, 4.0, 0.5]  # near the intermediate axis: unstable, it flips
    h, steps = 1e-3, 4000

    def momentum(y):
        R = V.rotation_matrix(y[P.S_QUAT:P.S_QUAT + 4])
        return R @ (INERTIA * y[P.S_OMEGA:P.S_OMEGA + 3])

    def energy(y):
        w = y[P.S_OMEGA:P.S_OMEGA + 3]
        return 0.5 * np.sum(INERTIA * w * w)

    L0, E0 = momentum(y), energy(y)
    w_first = y[P.S_OMEGA + 1]
    seen_flip = False
    for k in range(steps):
        y = step_held(y, np.zeros(4), k * h, h, 1, p, np.zeros(P.N_WIND), np.zeros((0, 3)), n)
        seen_flip |= y[P.S_OMEGA + 1] * w_first < 0
    assert seen_flip  # 4 s of tumbling about the intermediate axis
    np.testing.assert_allclose(momentum(y), L0, atol=1e-5 * np.linalg.norm(L0))
    assert energy(y) == pytest.approx(E0, rel=1e-5)
    assert np.linalg.norm(y[P.S_QUAT:P.S_QUAT + 4]) == pytest.approx(1.0, abs=1e-12)


def test_translation_is_eq_6(p):
    """r_ddot = f v / m + g + D / m in free flight (no tether)."""
    cfg = SimConfig(tethered=False)
    pf, n = cfg.params_array(), cfg.n_nodes
    rng = np.random.default_rng(8)
    r = random_rotation(rng)
    y = np.zeros(P.state_size(n))
    y[P.S_POS:P.S_POS + 3] = [1.0, 2.0, 3.0]
    y[P.S_VEL:P.S_VEL + 3] = [1.0, -0.5, 0.2]
    y[P.S_QUAT:P.S_QUAT + 4] = wxyz(r)
    wind = np.zeros(P.N_WIND)
    wind[P.W_MEAN_X] = 6.0
    f = 25.0
    dy = rates(y, np.array([f, 0.0, 0.0, 0.0]), 0.0, pf, wind, np.zeros((0, 3)), n)
    u = np.array([6.0, 0.0, 0.0]) - y[P.S_VEL:P.S_VEL + 3]
    drag = 0.5 * 1.225 * 0.98 * 0.0185 * np.linalg.norm(u) * u
    acc = f * r.as_matrix()[:, 2] / 2.132 + np.array([0.0, 0.0, -9.796]) + drag / 2.132
    np.testing.assert_allclose(dy[P.S_VEL:P.S_VEL + 3], acc, rtol=1e-12)
    np.testing.assert_allclose(dy[P.S_POS:P.S_POS + 3], y[P.S_VEL:P.S_VEL + 3])


# ---- frame drag (eq 7) ----------------------------------------------------------------------------


def test_frame_drag_magnitude_and_sign(p):
    rng = np.random.default_rng(9)
    k = 0.5 * 1.225 * 0.98 * 0.0185  # 1/2 rho C_d A_o
    for _ in range(100):
        vel, wind = rng.normal(0.0, 3.0, 3), rng.normal(0.0, 8.0, 3)
        d = V.frame_drag(vel, wind, p)
        u = wind - vel
        assert np.linalg.norm(d) == pytest.approx(k * (u @ u), rel=1e-12)
        np.testing.assert_allclose(d / np.linalg.norm(d), u / np.linalg.norm(u), atol=1e-12)
        np.testing.assert_allclose(V.frame_drag(-vel, -wind, p), -d, rtol=1e-12)
    # a 9 m/s X wind on a still vehicle: d_1 of eq 7 along +X
    d = V.frame_drag(np.zeros(3), np.array([9.0, 0.0, 0.0]), p)
    np.testing.assert_allclose(d, [k * 81.0, 0.0, 0.0], rtol=1e-12)
    d = V.frame_drag(np.zeros(3), np.array([-9.0, 0.0, 0.0]), p)
    np.testing.assert_allclose(d, [-k * 81.0, 0.0, 0.0], rtol=1e-12)
    np.testing.assert_array_equal(V.frame_drag(np.ones(3), np.ones(3), p), np.zeros(3))


# ---- allocation -----------------------------------------------------------------------------------


def test_eight_rotors_at_45_degrees(p):
    A = V.allocation_matrix(p)
    assert A.shape == (4, 8)
    np.testing.assert_array_equal(A[0], np.ones(8))
    arm = p[P.P_ARM]
    # each column's torques are r_i x (0, 0, 1) for a rotor at r_i = arm (cos psi_i, sin psi_i, 0)
    psi = np.arctan2(A[1], -A[2])
    np.testing.assert_allclose(np.hypot(A[1], A[2]), arm, rtol=1e-12)
    steps = np.degrees(np.diff(np.unwrap(psi)))
    np.testing.assert_allclose(np.abs(steps), 45.0, atol=1e-9)
    assert len(set(np.sign(steps))) == 1  # all the same way round
    for i in range(8):
        r = arm * np.array([math.cos(psi[i]), math.sin(psi[i]), 0.0])
        np.testing.assert_allclose(A[1:3, i], np.cross(r, [0.0, 0.0, 1.0])[:2], atol=1e-12)
    # alternate spin directions, equal reaction torque magnitude
    assert np.all(A[3, ::2] * A[3, 1::2] < 0)
    np.testing.assert_allclose(np.abs(A[3]), p[P.P_YAW_COEF], rtol=1e-12)
    np.testing.assert_allclose(A[3].sum(), 0.0, atol=1e-15)


def test_hover_thrust_split_evenly(p):
    f = 2.132 * 9.796
    t = V.rotor_thrusts_for(f, np.zeros(3), p)
    np.testing.assert_allclose(t, f / 8.0, rtol=1e-12)
    np.testing.assert_allclose(V.wrench_from_rotors(t, p), [f, 0.0, 0.0, 0.0], atol=1e-12)


def test_requested_torques_reproduced_when_unsaturated(p):
    rng = np.random.default_rng(10)
    A = V.allocation_matrix(p)
    for _ in range(200):
        f = rng.uniform(12.0, 28.0)
        tau = rng.normal(0.0, [0.3, 0.3, 0.02])
        t = V.rotor_thrusts_for(f, tau, p)
        if t.min() <= p[P.P_ROTOR_MIN] + 1e-9 or t.max() >= p[P.P_ROTOR_MAX] - 1e-9:
            continue  # saturated: covered below
        np.testing.assert_allclose(V.wrench_from_rotors(t, p), [f, *tau], atol=1e-10)
        np.testing.assert_allclose(A @ t, [f, *tau], atol=1e-10)
        # the minimum-norm solution: no component in the null space of A
        null = np.linalg.svd(A)[2][4:]
        np.testing.assert_allclose(null @ t, 0.0, atol=1e-10)


def test_limits_respected_when_saturated(p):
    lo, hi = p[P.P_ROTOR_MIN], p[P.P_ROTOR_MAX]
    rng = np.random.default_rng(11)
    for _ in range(300):
        f = rng.uniform(-10.0, 80.0)
        tau = rng.normal(0.0, [3.0, 3.0, 0.5])
        t = V.rotor_thrusts_for(f, tau, p)
        assert np.all(t >= lo - 1e-12) and np.all(t <= hi + 1e-12)
    np.testing.assert_allclose(V.rotor_thrusts_for(100.0, np.zeros(3), p), hi)
    np.testing.assert_allclose(V.rotor_thrusts_for(-5.0, np.zeros(3), p), lo)


def test_torque_keeps_priority_over_collective(p):
    # 39 N asked with a roll torque that needs spread: the torque is delivered, the thrust gives way
    tau = np.array([1.0, 0.0, 0.0])
    t = V.rotor_thrusts_for(39.0, tau, p)
    w = V.wrench_from_rotors(t, p)
    np.testing.assert_allclose(w[1:], tau, atol=1e-10)
    assert w[0] < 39.0
    assert t.max() == pytest.approx(p[P.P_ROTOR_MAX])
