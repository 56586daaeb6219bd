"""The ground winch (``physics.winch``): mass bookkeeping, statics at any paid-out length, the energy
balance of the moving-node line, smooth tension while paying out, the drum law's limits, and a
winch that does not turn giving the fixed tether's trajectory."""

import numpy as np
import pytest

from tmav_gym import config, sim
from tmav_gym.control.winch import TensionController
from tmav_gym.physics import params as P
from tmav_gym.physics.statics import static_tether

H = 0.002  # s, physics step
STILL = np.zeros(P.N_WIND)
NO_GUSTS = np.zeros((1, 3))


def winch_config(**sections):
    winch = {"enabled": True, **sections.pop("winch", {})}
    return config.from_dict({"winch": winch, **sections})


def line(y, n):
    """Nodes (n, 3) from the anchor, material velocities (n, 3) (the anchor's: the drum's cable, see
    ``physics.winch``), paid-out length and rate."""
    nf = n - 2
    r = P.drum_row(n)
    x = np.vstack([np.zeros(3), y[P.S_NODES:P.S_NODES + 3 * nf].reshape(nf, 3), y[P.S_POS:P.S_POS + 3]])
    v = np.vstack([np.zeros(3), y[P.S_NODES + 3 * nf:P.S_NODES + 6 * nf].reshape(nf, 3), y[P.S_VEL:P.S_VEL + 3]])
    length, rate = y[r], y[r + 1]
    l_u = length / (n - 1)
    if np.linalg.norm(x[1]) > l_u:  # a taut first element carries the cable off the drum at the drum's speed
        v[0] = rate * x[1] / l_u
    return x, v, length, rate


def energy_and_powers(y, thrust, cfg):
    """(KE + PE + E_el (J), power of thrust, damper dissipation, drum power (W)) of a winch state."""
    p = cfg.params_array()
    n = cfg.n_nodes
    x, v, length, rate = line(y, n)
    lam, g, ea, d = p[P.P_LINEAR_DENSITY], p[P.P_GRAVITY], p[P.P_EA], p[P.P_DAMPING]
    l_u = length / (n - 1)
    m_node = lam * l_u
    kinetic = 0.5 * m_node * np.sum(v[1:-1] ** 2) + 0.5 * p[P.P_MASS] * np.sum(v[-1] ** 2)
    # the vehicle's end carries half an element's weight (no inertia: docs/model.md)
    potential = g * (m_node * np.sum(x[1:-1, 2]) + (p[P.P_MASS] + 0.5 * m_node) * x[-1, 2])
    span = np.diff(x, axis=0)
    ls = np.linalg.norm(span, axis=1)
    tau = span / ls[:, None]
    strain = ls / l_u - 1.0
    taut = strain > 0.0
    elastic = np.sum(0.5 * ea * l_u * strain[taut] ** 2)
    rate_mat = np.sum(tau * np.diff(v, axis=0), axis=1)  # material elongation rate
    damper = np.sum(d * rate_mat[taut] ** 2)
    t0 = max(ea * strain[0] + d * rate_mat[0], 0.0) if taut[0] else 0.0
    eps0 = max(strain[0], 0.0)
    drum = -t0 * rate * (1.0 + eps0) + rate * (0.5 * lam * np.sum(v[0] ** 2) + 0.5 * ea * eps0 ** 2)
    return kinetic + potential + elastic, float(thrust @ v[-1]), damper, drum


def test_airborne_mass_is_lambda_L_at_every_length():
    cfg = winch_config()
    p = cfg.params_array()
    n = cfg.n_nodes
    from tmav_gym.physics.tether import tether_constants_at

    for length in (3.0, 7.5, 10.0, 22.0, 30.0):
        tc = tether_constants_at(n, p, length)
        # interior nodes + the half elements at the drum and at the vehicle
        mass = (n - 2) * tc.node_mass + 2 * 0.5 * tc.node_mass
        assert mass == pytest.approx(p[P.P_LINEAR_DENSITY] * length, rel=1e-14)
        assert tc.half_weight == pytest.approx(0.5 * tc.node_mass * p[P.P_GRAVITY], rel=1e-14)


@pytest.mark.parametrize("length, top", [(6.0, (3.0, 0.0, 4.0)), (15.0, (8.0, 0.0, 12.0)), (21.0, (0.0, 0.0, 20.0)),
                                         (25.0, (4.0, 3.0, 14.0))])
def test_statics_at_any_length_hold_still(length, top):
    """A vehicle held still at ``top`` (a fixed body: no rotors, no gravity on it) with the drum at rest:
    the elastic-catenary shape at that length (``static_tether``) is an equilibrium of the winch line."""
    cfg = winch_config(vehicle={"rotor_thrust_max": 5.0})
    p = cfg.params_array()
    n = cfg.n_nodes
    y0 = sim.initial_state(top, params=p, n_nodes=n, length=length)
    q = p.copy()
    q[P.P_TETHER_LENGTH] = length
    assert np.allclose(y0[P.S_NODES:P.S_NODES + 3 * (n - 2)], static_tether(np.array(top), q, n).ravel())
    from tmav_gym.physics.lanes import rates_lanes, lane_workspace
    from tmav_gym.physics.winch import N_TL
    from numba import njit

    @njit
    def winch_rates(y, p, n):
        m = y.shape[0]
        Y = y.copy().reshape(m, 1)
        wrench = np.zeros((4, 1))
        dy = np.empty_like(Y)
        rates_lanes(Y, wrench, np.zeros(1), 0.0, p, np.zeros((1, P.N_WIND)), np.zeros((1, 1, 3)), 0, n, dy,
                    lane_workspace(n, m, 1), np.int64(1), np.zeros(N_TL * 3 * (n - 1)))
        return dy[:, 0]

    dy = winch_rates(y0, p, n)
    nf = n - 2
    node_accel = dy[P.S_NODES + 3 * nf:P.S_NODES + 6 * nf].reshape(nf, 3)
    airborne = y0[P.S_NODES:P.S_NODES + 3 * nf].reshape(nf, 3)[:, 2] > 0.0  # the ground holds the others up
    assert airborne.sum() >= 2
    # the airborne nodes' forces balance to the static solver's tolerance (a node weighs 0.02-0.09 N)
    assert np.max(np.abs(node_accel[airborne])) * p[P.P_LINEAR_DENSITY] * length / (n - 1) < 1e-6
    assert np.all(dy[P.drum_row(n):] == 0.0)


def run_winch(cfg, y, n_steps, thrust_of, drum_of, integrator=0, substeps=64, record=None):
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    for k in range(n_steps):
        t = k * H
        cmd = thrust_of(y, t)
        y_next = sim.advance(y, cmd, t, H, 1, p, c, STILL, NO_GUSTS, n, integrator, substeps,
                             np.array([drum_of(y, t)]))
        if record is not None:
            record(y, y_next, cmd, t)
        y = y_next
    return y


def test_energy_balance_closes_while_paying_out():
    """KE + PE + E_el changes by the work of thrust and drum minus the damper's dissipation (no drag:
    zero drag coefficients), step by step with the trapezoidal rule. The residual is the upwind
    transport's discretisation error (``physics.winch``): it falls as the node count grows (measured:
    2.3 % of the drum's work at 9 nodes, 1.6 % at 17, 0.2 % at 33, with 64 sub-steps per 2 ms so that
    the integrator's own error is below it)."""
    residuals = {}
    for n in (9, 33):
        cfg = winch_config(tether={"n_nodes": n, "drag_coefficient": 0.0}, vehicle={"frame_drag_coefficient": 0.0},
                           attitude={"mode": "ideal"}, sim={"integrator": "accurate"})
        p, c = cfg.params_array(), cfg.controller_array()
        y = sim.initial_state((0.0, 0.0, 9.95), params=p, n_nodes=n, length=10.0)  # taut, stretched
        target = np.array([0.0, 0.0, 12.0])
        sums = {"dE": 0.0, "work": 0.0, "drum": 0.0}

        def thrust_of(y, t):
            return sim.baseline_command(y, target, c)

        def record(y0, y1, cmd, t):
            thrust = np.asarray(sim.baseline_command(y0, target, c))  # the held command (ideal attitude)
            from tmav_gym.control.saturated import saturate_thrust_vector

            thrust = saturate_thrust_vector(thrust, c)
            e0, pt0, pd0, pw0 = energy_and_powers(y0, thrust, cfg)
            e1, pt1, pd1, pw1 = energy_and_powers(y1, thrust, cfg)
            sums["dE"] += e1 - e0
            sums["work"] += 0.5 * H * ((pt0 - pd0 + pw0) + (pt1 - pd1 + pw1))
            sums["drum"] += 0.5 * H * abs(pw0 + pw1)

        run_winch(cfg, y, 1500, thrust_of, lambda y, t: 0.6, integrator=1, substeps=64, record=record)
        residuals[n] = abs(sums["dE"] - sums["work"]) / sums["drum"]
        assert sums["drum"] > 1.0  # the drum did work worth checking (J)
    assert residuals[9] < 0.05, residuals
    assert residuals[33] < residuals[9] / 3.0, residuals


def test_tension_is_smooth_while_paying_out_taut():
    """Paying out under the tension law (8 N) behind the paper's law climbing to a target 3 m up, the
    line taut: the tension at the vehicle changes by less than 1 % of itself per physics step, and its
    third difference stays below 1e-3 of it. A jump J in the tension (what a node insertion would give)
    makes a third difference of at least 2 J, so no jump exceeds 0.05 % of the tension (measured:
    0.8 % and 2.2e-4, paying out from 9.8 to 11.4 m)."""
    cfg = winch_config()
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    y = sim.initial_state((0.0, 0.0, 10.0), params=p, n_nodes=n, length=10.0)
    law = TensionController(1, H, cfg.winch.speed_max, setpoint=8.0)  # the library's gains, at the 2 ms step
    tensions = []

    def thrust_of(y, t):
        target = np.array([0.0, 0.0, 10.0 + min(t / 4.0, 1.0) * 3.0])
        return sim.baseline_command(y, target, c)

    def drum_of(y, t):
        _, ten, t0, _ = sim.tether_readout(y, t, p, STILL, NO_GUSTS, n)
        tensions.append(ten)
        r, v = y[P.S_POS:P.S_POS + 3], y[P.S_VEL:P.S_VEL + 3]
        return law.speed(np.array([t0]), np.array([r @ v / np.linalg.norm(r)]))[0]

    y = run_winch(cfg, y, 2500, thrust_of, drum_of)
    ten = np.array(tensions[250:])  # after the first half second's settling
    assert y[P.drum_row(n)] > 11.0  # paid out more than a metre
    assert ten.min() > 5.0
    assert np.max(np.abs(np.diff(ten)) / ten[1:]) < 0.01
    assert np.max(np.abs(np.diff(ten, 3)) / ten[3:]) < 1e-3


def test_drum_law_limits():
    """Speed, acceleration and length limits; a tension beyond the motor's torque pays cable out."""
    from tmav_gym.physics.winch import drum_acceleration

    cfg = winch_config()
    p = cfg.params_array()
    w = cfg.winch
    force_max = w.torque_max / w.drum_radius
    mass = w.drum_inertia / w.drum_radius ** 2
    assert drum_acceleration(10.0, 10.0, 0.0, 5.0, p) == pytest.approx(w.accel_max)
    assert drum_acceleration(-10.0, 10.0, 0.0, 5.0, p) == pytest.approx(-w.accel_max)
    assert drum_acceleration(10.0, 10.0, w.speed_max, 5.0, p) == pytest.approx(0.0, abs=1e-12)  # at the speed limit
    assert drum_acceleration(-1.0, w.length_min, 0.0, 5.0, p) == pytest.approx(0.0, abs=1e-12)  # at the shortest
    # the motor holds at most torque_max / r: a larger tension accelerates the drum outward
    assert drum_acceleration(0.0, 10.0, 0.0, force_max + 20.0, p) == pytest.approx(20.0 / mass)
    # lengths stay within the limits whatever is commanded
    y = sim.initial_state((0.0, 0.0, 2.5), params=p, n_nodes=cfg.n_nodes, length=3.2)
    y = run_winch(cfg, y, 500, lambda y, t: np.array([0.0, 0.0, 21.0]), lambda y, t: -2.0)
    assert y[P.drum_row(cfg.n_nodes)] >= w.length_min


def test_a_still_drum_flies_the_fixed_tether():
    """A winch commanded to zero speed from rest never turns (a braked drum), and its trajectory is the
    fixed-length tether's bit for bit: the per-lane constants equal the fixed ones, every transport
    term is zero. (The motor is made strong enough to hold the start's snap loads at the drum, up to
    620 N here.)"""
    fixed = config.from_dict({})
    cfg = winch_config(winch={"torque_max": 1000.0})
    n = cfg.n_nodes
    c = cfg.controller_array()
    target = np.array([1.0, 0.5, 9.0])
    wind = np.zeros(P.N_WIND)
    wind[P.W_AMPLITUDE], wind[P.W_FREQUENCY], wind[P.W_DIR_X] = 5.0, 0.5, 1.0
    y_fixed = sim.initial_state((0.5, 0.0, 8.5), params=fixed.params_array(), n_nodes=n)
    y_winch = sim.initial_state((0.5, 0.0, 8.5), params=cfg.params_array(), n_nodes=n)
    for k in range(200):
        t = k * 0.02
        y_fixed = sim.advance(y_fixed, sim.baseline_command(y_fixed, target, c), t, H, 10, fixed.params_array(), c,
                              wind, NO_GUSTS, n, 0, 64)
        y_winch = sim.advance(y_winch, sim.baseline_command(y_winch, target, c), t, H, 10, cfg.params_array(), c,
                              wind, NO_GUSTS, n, 0, 64, np.zeros(1))
    r = P.drum_row(n)
    assert y_winch[r] == 10.0 and y_winch[r + 1] == 0.0
    np.testing.assert_array_equal(y_winch[:r], y_fixed)


def test_config_rejects_a_winch_the_fixed_step_cannot_hold():
    with pytest.raises(config.ConfigError, match="winch.length_min"):
        winch_config(winch={"length_min": 1.0})
    winch_config(winch={"length_min": 1.0}, sim={"integrator": "accurate"})
    with pytest.raises(config.ConfigError, match="tether.length"):
        winch_config(tether={"length": 40.0})
    with pytest.raises(config.ConfigError, match="winch.enabled"):
        config.from_dict({"winch": {"enabled": True}, "tethered": False})
    assert config.FIXED_STEP_PER_ELEMENT_MAX == pytest.approx(0.002 * (sim.MAX_NODES_FIXED - 1) / 10.0)
