"""The paper's saturated position controller (Section 3, eqs 18-25) and the command limiter.

Expected values are derived here from the equations, not read from the simulator.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tmav_gym import sim
from tmav_gym.config import SimConfig, gains_from_design
from tmav_gym.control import saturated as S
from tmav_gym.physics import params as P
from tmav_gym.scenarios import kernel_settings

M, G = 2.132, 9.796  # Table 1
F_MIN, F_MAX, PHI_MAX = 2.0, 40.0, math.radians(30.0)  # Section 4
MP, TP = 0.02, 2.0  # Section 4 design targets


def design():
    """zeta and w_n of a second-order system with overshoot MP and peak time TP."""
    # MP = exp(-zeta pi / sqrt(1 - zeta^2))  and  TP = pi / (w_n sqrt(1 - zeta^2))
    a = math.log(1.0 / MP) / math.pi  # = zeta / sqrt(1 - zeta^2)
    zeta = a / math.sqrt(1.0 + a * a)
    wn = math.pi / (TP * math.sqrt(1.0 - zeta * zeta))
    return zeta, wn


ZETA, WN = design()
K_P, K_D = WN**2, 2.0 * ZETA * WN


@pytest.fixture(scope="module")
def c():
    return SimConfig().controller_array()


def cmd(c, position, velocity=(0.0, 0.0, 0.0), v3=1.0, target=(0.0, 0.0, 10.0)):
    out = S.saturated_thrust_vector(np.asarray(position, float), np.asarray(velocity, float), float(v3),
                                    np.asarray(target, float), c)
    f = float(np.linalg.norm(out))
    return out, f, out / f


# ---- gains ------------------------------------------------------------------------------------


def test_design_values():
    # the values quoted in the module docstring follow from the formulas
    assert ZETA == pytest.approx(0.7797, abs=1e-4)
    assert WN == pytest.approx(2.508, abs=1e-3)
    assert math.exp(-ZETA * math.pi / math.sqrt(1 - ZETA**2)) == pytest.approx(MP, rel=1e-12)


def test_gains_from_design_formulas(c):
    kp, kd = gains_from_design(MP, TP)
    assert kp == pytest.approx(K_P, rel=1e-12) and kd == pytest.approx(K_D, rel=1e-12)
    assert SimConfig().controller.gains() == pytest.approx((K_P, K_D, K_P, K_D), rel=1e-12)
    assert c[P.C_K1] == pytest.approx(K_P) and c[P.C_K3] == pytest.approx(K_P)
    assert c[P.C_K2] == pytest.approx(K_D) and c[P.C_K4] == pytest.approx(K_D)
    assert (c[P.C_F_MIN], c[P.C_F_MAX]) == (F_MIN, F_MAX)
    assert c[P.C_PHI_MAX] == pytest.approx(PHI_MAX)
    assert (c[P.C_MASS], c[P.C_GRAVITY]) == (M, G)


def test_gains_other_targets():
    # a slower, more damped design: the closed-loop poles must give exactly that overshoot and peak time
    kp, kd = gains_from_design(0.1, 3.0)
    poles = np.roots([1.0, kd, kp])
    wd = abs(poles[0].imag)
    assert math.pi / wd == pytest.approx(3.0, rel=1e-12)
    assert math.exp(poles[0].real * math.pi / wd) == pytest.approx(0.1, rel=1e-12)
    with pytest.raises(ValueError):
        gains_from_design(0.0, 2.0)
    with pytest.raises(ValueError):
        gains_from_design(0.02, 0.0)


# ---- eq 21-22: height ------------------------------------------------------------------------


def test_alpha3_inside_range_hover(c):
    _, f, v = cmd(c, [0.0, 0.0, 10.0])
    assert f == pytest.approx(M * G, rel=1e-12)  # alpha3 = m g at the target, at rest
    np.testing.assert_allclose(v, [0.0, 0.0, 1.0], atol=1e-15)


def test_alpha3_inside_range_with_error_velocity_and_tilt(c):
    e3, vz, v3 = -0.3, 0.2, 0.9
    _, f, _ = cmd(c, [0.0, 0.0, 10.0 + e3], [0.0, 0.0, vz], v3=v3)
    alpha3 = M / v3 * (G - K_P * e3 - K_D * vz)
    assert F_MIN < alpha3 < F_MAX
    assert f == pytest.approx(alpha3, rel=1e-12)


def test_alpha3_below_f_min(c):
    # 10 m above the target: alpha3 = m (g - 10 k1) < 0 < f_min
    assert M * (G - K_P * 10.0) < F_MIN
    _, f, _ = cmd(c, [0.0, 0.0, 20.0])
    assert f == pytest.approx(F_MIN, rel=1e-12)
    # just above the target and still climbing at 2 m/s: the derivative action takes alpha3 below f_min
    _, f, _ = cmd(c, [0.0, 0.0, 10.5], [0.0, 0.0, 2.0])
    assert f == pytest.approx(max(M * (G - K_P * 0.5 - K_D * 2.0), F_MIN), rel=1e-12)


def test_alpha3_above_f_max(c):
    # the paper's start: 10 m below the target, alpha3 = m (g + 10 k1) = 155 N > f_max
    assert M * (G + K_P * 10.0) > F_MAX
    _, f, v = cmd(c, [0.0, 0.0, 0.0])
    assert f == pytest.approx(F_MAX, rel=1e-12)
    np.testing.assert_allclose(v, [0.0, 0.0, 1.0], atol=1e-15)


# ---- eq 23-24: horizontal ---------------------------------------------------------------------


def test_alpha12_inside_the_tilt_limit(c):
    e1, e2, vx, vy = 0.2, -0.1, 0.05, 0.1
    _, f, v = cmd(c, [e1, e2, 10.0], [vx, vy, 0.0])
    assert f == pytest.approx(M * G, rel=1e-12)
    a12 = -M / f * np.array([K_P * e1 + K_D * vx, K_P * e2 + K_D * vy])
    assert np.linalg.norm(a12) <= math.sin(PHI_MAX)
    np.testing.assert_allclose(v[:2], a12, rtol=1e-12)
    assert v[2] == pytest.approx(math.sqrt(1.0 - a12 @ a12), rel=1e-12)  # eq 25


def test_alpha12_beyond_the_tilt_limit(c):
    e = np.array([-3.0, 4.0])  # 5 m off: |alpha12| = m k3 5 / (m g) = 3.2 > sin 30 deg
    _, f, v = cmd(c, [e[0], e[1], 10.0])
    assert M / f * K_P * 5.0 > math.sin(PHI_MAX)
    np.testing.assert_allclose(v[:2], math.sin(PHI_MAX) * (-e / 5.0), rtol=1e-12)  # same direction, limited
    assert math.degrees(math.acos(v[2])) == pytest.approx(30.0, rel=1e-12)  # eq 19: phi = phi_max


def test_f_enters_alpha12(c):
    # eq 24 divides by the f of eq 21: at f = f_max the same error asks for a smaller tilt
    _, f_hi, v_hi = cmd(c, [0.1, 0.0, 0.0])
    assert f_hi == pytest.approx(F_MAX)
    assert v_hi[0] == pytest.approx(-M / F_MAX * K_P * 0.1, rel=1e-12)


def test_v_is_a_unit_vector_and_limits_hold(c):
    rng = np.random.default_rng(1)
    for _ in range(500):
        pos = rng.normal(0.0, 5.0, 3) + [0.0, 0.0, 10.0]
        vel = rng.normal(0.0, 3.0, 3)
        v3 = rng.uniform(0.5, 1.0)
        out, f, v = cmd(c, pos, vel, v3)
        assert np.linalg.norm(v) == pytest.approx(1.0, abs=1e-12)
        assert F_MIN - 1e-12 <= f <= F_MAX + 1e-12
        assert math.acos(min(v[2], 1.0)) <= PHI_MAX + 1e-12
        assert v[2] > 0.0


# ---- the limiter applied to any command ---------------------------------------------------------


def lim(c, vec):
    return S.saturate_thrust_vector(np.asarray(vec, dtype=float), c)


def test_saturate_passes_feasible_commands(c):
    for vec in ([0.0, 0.0, 20.0], [3.0, -2.0, 15.0], [0.0, 0.0, F_MIN], [0.0, 0.0, F_MAX]):
        np.testing.assert_allclose(lim(c, vec), vec, rtol=1e-12, atol=1e-14)


def test_saturate_magnitude(c):
    np.testing.assert_allclose(lim(c, [0.0, 0.0, 100.0]), [0.0, 0.0, F_MAX], rtol=1e-12)
    np.testing.assert_allclose(lim(c, [0.0, 0.0, 0.5]), [0.0, 0.0, F_MIN], rtol=1e-12)
    d = np.array([1.0, 2.0, 10.0])
    out = lim(c, 10.0 * d)  # inside the tilt limit, too strong: scaled along itself
    np.testing.assert_allclose(out, F_MAX * d / np.linalg.norm(d), rtol=1e-12)
    np.testing.assert_allclose(lim(c, [0.0, 0.0, 0.0]), [0.0, 0.0, F_MIN])  # no direction: straight up


def test_saturate_tilt_keeps_azimuth(c):
    for vec in ([10.0, 0.0, 10.0], [-3.0, 4.0, 1.0], [1.0, 1.0, -5.0], [0.0, -7.0, 0.0]):
        out = lim(c, vec)
        f = np.linalg.norm(out)
        assert f == pytest.approx(min(max(np.linalg.norm(vec), F_MIN), F_MAX), rel=1e-12)
        assert math.acos(out[2] / f) == pytest.approx(PHI_MAX, rel=1e-12)
        az_in, az_out = math.atan2(vec[1], vec[0]), math.atan2(out[1], out[0])
        assert az_out == pytest.approx(az_in, abs=1e-12)


def test_saturate_random_commands_respect_all_limits(c):
    rng = np.random.default_rng(2)
    for vec in rng.normal(0.0, 30.0, (1000, 3)):
        out = lim(c, vec)
        f = np.linalg.norm(out)
        assert F_MIN - 1e-9 <= f <= F_MAX + 1e-9
        assert out[2] / f >= math.cos(PHI_MAX) - 1e-12


# ---- an unsaturated step: the design M_p and t_p -------------------------------------------------


def step_response(mode: str, target, axis: int):
    """Free flight, no wind, from hover at rest at [0, 0, 10]: (overshoot fraction, peak time s)."""
    cfg = SimConfig(tethered=False).replace(attitude={"mode": mode})
    p, cc, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    start = np.array([0.0, 0.0, 10.0])
    y0 = sim.initial_state(start, params=p, n_nodes=n)
    h, steps = cfg.sim.sim_dt, 3000
    states, _ = sim.run_baseline(y0, np.asarray(target, float), 0.0, h, steps, 1, p, cc, np.zeros(P.N_WIND),
                                 np.zeros((0, 3)), n, sim.INTEGRATOR_FIXED, kernel_settings(cfg)[2])
    x = (states[:, axis] - start[axis]) / (target[axis] - start[axis])
    k = int(np.argmax(x))
    # the commands stayed unsaturated: |alpha12| and f within their limits all along
    return x[k] - 1.0, k * h, states


@pytest.mark.parametrize("target, axis", [([0.5, 0.0, 10.0], 0), ([0.0, -0.5, 10.0], 1), ([0.0, 0.0, 10.5], 2)])
def test_step_response_ideal_attitude_meets_design(target, axis):
    mp, tp, states = step_response("ideal", target, axis)
    assert mp == pytest.approx(MP, rel=0.05)
    assert tp == pytest.approx(TP, rel=0.05)
    # unsaturated all along: the horizontal command never reached sin(phi_max), f stayed in range
    c = SimConfig().controller_array()
    for y in states[::25]:
        out, f, v = cmd(c, y[0:3], y[3:6], 1.0, target)
        assert F_MIN < f < F_MAX and np.linalg.norm(v[:2]) < math.sin(PHI_MAX)


def lagged_step(wa: float, za: float):
    """Linear model of the geometric mode: the PD loop whose horizontal acceleration follows its
    command through the attitude loop's second-order lag (bandwidth wa, damping za)."""

    def f(t, s):
        x, v, a, ad = s
        acmd = -K_P * (x - 1.0) - K_D * v
        return [v, a, ad, wa * wa * (acmd - a) - 2.0 * za * wa * ad]

    sol = solve_ivp(f, (0.0, 5.0), [0.0, 0.0, 0.0, 0.0], max_step=1e-3, rtol=1e-10, atol=1e-12)
    k = int(np.argmax(sol.y[0]))
    return sol.y[0][k] - 1.0, sol.t[k]


def test_step_response_geometric_attitude():
    """The geometric attitude loop (w_a = 20 rad/s, zeta_a = 0.9) lags the commanded tilt, so the
    horizontal step no longer meets the design (measured: overshoot ~0.011, peak ~1.80 s, i.e. 46 %
    and 10 % off). It must match the linear model of a PD loop behind that second-order lag; the
    vertical step does not tilt the vehicle and still meets the design within 5 %."""
    att = SimConfig().attitude
    mp_model, tp_model = lagged_step(att.bandwidth, att.damping_ratio)
    mp, tp, _ = step_response("geometric", [0.5, 0.0, 10.0], 0)
    assert mp == pytest.approx(mp_model, rel=0.05)
    assert tp == pytest.approx(tp_model, rel=0.05)
    assert mp < MP  # the lag makes it less oscillatory here, not more
    mp, tp, _ = step_response("geometric", [0.0, 0.0, 10.5], 2)
    assert mp == pytest.approx(MP, rel=0.05)
    assert tp == pytest.approx(TP, rel=0.05)
