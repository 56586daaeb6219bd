"""Cable drag (eqs 11-13) with the Buckham / Driscoll-Nahon loading functions f_p and f_q.

Reference values: PHYSICS-NOTES.md ("Loading functions"), and the elementary drag formula.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmav_gym import sim
from tmav_gym.config import SimConfig
from tmav_gym.physics import params as P
from tmav_gym.physics import tether as T
from tmav_gym.physics.lanes import rates
from tmav_gym.physics.wind import wind_velocity

RHO, CD, DC = 1.225, 0.98, 0.01  # air density (config default), Table 2 C_d and d_c


def f_p(theta: float) -> float:
    return float(T.loading_normal(math.cos(theta), math.sin(theta)))


def f_q(theta: float) -> float:
    return float(T.loading_tangential(theta))


def test_f_p_end_values():
    assert f_p(0.0) == pytest.approx(0.0, abs=1e-12)
    assert f_p(math.pi / 2) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("deg, expected", [(30.0, 0.254), (45.0, 0.489), (60.0, 0.727)])
def test_f_p_sanity_values(deg, expected):
    assert f_p(math.radians(deg)) == pytest.approx(expected, abs=0.002)


def test_f_p_close_to_sin_squared():
    th = np.linspace(0.0, math.pi / 2, 181)
    dev = np.array([f_p(t) for t in th]) - np.sin(th) ** 2
    assert np.max(np.abs(dev)) < 0.06


def test_f_p_formula_form():
    # 0.5 - 0.1 cos + 0.1 sin - 0.4 cos 2t - 0.011 sin 2t (the Driscoll-Nahon fit)
    for t in np.linspace(0.0, math.pi / 2, 13):
        ref = 0.5 - 0.1 * math.cos(t) + 0.1 * math.sin(t) - 0.4 * math.cos(2 * t) - 0.011 * math.sin(2 * t)
        assert f_p(t) == pytest.approx(ref, abs=1e-12)


def test_f_q_end_values():
    assert f_q(0.0) == pytest.approx(0.0201, abs=1e-4)
    assert abs(f_q(math.pi / 2)) < 1e-3
    # small everywhere: tangential drag is a skin-friction correction
    assert max(abs(f_q(t)) for t in np.linspace(0.0, math.pi / 2, 91)) < 0.025


# ---- drag on one element ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def p():
    return SimConfig().params_array()


def element_drag(axis, node_vel, wind, p):
    """``tether.drag_on_element`` of every element, from node velocities (n, 3) and a uniform wind (3,)."""
    ne = axis.shape[0]
    k = T.tether_constants(ne + 1, p).drag_k
    out = np.empty((ne, 3))
    for e in range(ne):
        u = np.asarray(wind, float) - 0.5 * (node_vel[e] + node_vel[e + 1])
        out[e] = T.drag_on_element(u[0], u[1], u[2], axis[e, 0], axis[e, 1], axis[e, 2], k)
    return out


def tether_state(state, t, p, wind, gusts, n):
    """Every per-node and per-element array of the tether at a state: (nodes, velocities, axis,
    length, elongation rate, axial force, drag)."""
    nodes, vel = T.tether_arrays(state, n)
    axis, length, rate = T.element_geometry(nodes, vel)
    return nodes, vel, axis, length, rate, T.tether_tension(length, rate, p), element_drag(
        axis, vel, wind_velocity(t, wind, gusts), p)


def one_element_drag(p, axis, v_a, v_b, wind):
    """Drag (3,) on a single element from node velocities and the wind; l_u = L for one element."""
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 0 else axis
    vel = np.array([v_a, v_b], dtype=float)
    return element_drag(axis[None, :], vel, np.asarray(wind, float), p)[0]


def k_drag(p):
    """1/2 rho C_d d_c l_u with the element's unstretched length l_u = L (one element)."""
    return 0.5 * RHO * CD * DC * p[P.P_TETHER_LENGTH]


def test_drag_normal_flow_magnitude(p):
    u = 7.0
    d = one_element_drag(p, [0.0, 0.0, 1.0], [0, 0, 0], [0, 0, 0], [u, 0.0, 0.0])
    # theta = 90 deg: f_p = 1, f_q ~ 0
    assert d[0] == pytest.approx(k_drag(p) * u * u, rel=1e-3)
    assert abs(d[1]) < 1e-12 and abs(d[2]) < 1e-3 * abs(d[0])


def test_drag_axial_flow_magnitude(p):
    u = 7.0
    d = one_element_drag(p, [1.0, 0.0, 0.0], [0, 0, 0], [0, 0, 0], [u, 0.0, 0.0])
    # theta = 0: no normal part, the tangential part f_q(0) = 0.0201 along the flow
    np.testing.assert_allclose(d, [k_drag(p) * u * u * 0.02008, 0.0, 0.0], rtol=1e-3, atol=1e-12)


def test_drag_oblique_decomposition(p):
    u = 5.0
    th = math.radians(30.0)
    axis = np.array([math.cos(th), 0.0, math.sin(th)])  # 30 deg from the X wind, in the X-Z plane
    d = one_element_drag(p, axis, [0, 0, 0], [0, 0, 0], [u, 0.0, 0.0])
    wind = np.array([u, 0.0, 0.0])
    normal = wind - (wind @ axis) * axis
    normal /= np.linalg.norm(normal)
    k = k_drag(p) * u * u
    assert d @ normal == pytest.approx(k * 0.254, abs=k * 0.002)  # f_p(30 deg)
    assert d @ axis == pytest.approx(k * f_q(th), rel=1e-9)
    assert abs(d[1]) < 1e-12


def test_drag_opposes_relative_motion_and_flips_with_the_wind(p):
    rng = np.random.default_rng(3)
    for _ in range(300):
        axis = rng.normal(size=3)
        wind = rng.normal(0.0, 6.0, 3)
        va, vb = rng.normal(0.0, 2.0, 3), rng.normal(0.0, 2.0, 3)
        d = one_element_drag(p, axis, va, vb, wind)
        u = wind - 0.5 * (va + vb)  # air relative to the element's midpoint
        assert d @ u > 0.0  # along the relative air velocity: opposes the element's motion through the air
        assert np.linalg.norm(d) <= k_drag(p) * (u @ u) * (1.0 + 0.03)  # f_p <= 1 and f_q small
        # reversing the relative air velocity reverses the drag exactly (|u|^2 even, direction odd)
        d_rev = one_element_drag(p, axis, -va, -vb, -wind)
        np.testing.assert_allclose(d_rev, -d, rtol=1e-12, atol=1e-15)
        # moving the element with the wind is the same as a still element in no wind
        d_still = one_element_drag(p, axis, va + wind, vb + wind, 2 * wind)
        np.testing.assert_allclose(d_still, d, rtol=1e-9, atol=1e-12)
        # the axis direction does not matter (theta is taken in [0, pi/2])
        np.testing.assert_allclose(one_element_drag(p, -axis, va, vb, wind), d, rtol=1e-9, atol=1e-12)


def test_drag_quadratic_in_speed(p):
    axis = [0.3, -0.2, 0.9]
    d1 = one_element_drag(p, axis, [0, 0, 0], [0, 0, 0], [2.0, 1.0, 0.0])
    d3 = one_element_drag(p, axis, [0, 0, 0], [0, 0, 0], [6.0, 3.0, 0.0])
    np.testing.assert_allclose(d3, 9.0 * d1, rtol=1e-12)


def test_no_wind_no_motion_no_drag(p):
    d = one_element_drag(p, [0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    np.testing.assert_array_equal(d, [0.0, 0.0, 0.0])


def test_zero_length_element_gives_no_nan(p):
    # two coincident nodes: no axis; drag still finite (treated as normal flow), no NaN anywhere
    nodes = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    vel = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    axis, length, rate = T.element_geometry(nodes, vel)
    assert np.all(np.isfinite(axis)) and np.all(np.isfinite(length)) and np.all(np.isfinite(rate))
    assert length[0] == 0.0
    d = element_drag(axis, vel, np.array([4.0, 0.0, 0.0]), p)
    assert np.all(np.isfinite(d))
    assert d[0, 0] > 0.0
    tension = T.tether_tension(length, rate, p)
    assert np.all(np.isfinite(tension)) and tension[0] == 0.0  # fully slack


def test_zero_length_elements_in_a_full_state_give_no_nan():
    cfg = SimConfig().replace(tether={"ground": False})
    p, n = cfg.params_array(), cfg.n_nodes
    y = sim.initial_state(np.array([2.0, 0.0, 9.5]), params=p, n_nodes=n)
    nf = n - 2
    nodes = y[P.S_NODES:P.S_NODES + 3 * nf].reshape(nf, 3)
    nodes[1] = nodes[0]  # elements 1 (nodes 1-2) has zero length
    nodes[-1] = y[P.S_POS:P.S_POS + 3]  # and the last element too
    y[P.S_NODES:P.S_NODES + 3 * nf] = nodes.ravel()
    wind = np.zeros(P.N_WIND)
    wind[P.W_MEAN_X] = 5.0
    gusts = np.zeros((0, 3))
    dy = rates(y, np.array([20.0, 0.0, 0.0, 0.0]), 0.0, p, wind, gusts, n)
    assert np.all(np.isfinite(dy))
    out = tether_state(y, 0.0, p, wind, gusts, n)
    for arr in out:
        assert np.all(np.isfinite(arr))
    y1 = sim.advance(y, np.array([0.0, 0.0, 21.0]), 0.0, 0.002, 1, p, cfg.controller_array(), wind, gusts, n,
                     sim.INTEGRATOR_FIXED, _last_arg(cfg))
    assert np.all(np.isfinite(y1))


def _last_arg(cfg):
    from tmav_gym.scenarios import kernel_settings

    return kernel_settings(cfg)[2]
