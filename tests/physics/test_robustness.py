"""No NaN or inf over 1,000 seeded random runs of the tethered vehicle.

Each run lasts 1.5 s (750 physics steps of 2 ms): wind up to 15 m/s in any horizontal direction
(a mean plus a sinusoid of random frequency, phase and direction), random actuator commands within
the controller's limits (|f| in [f_min, f_max], tilt <= phi_max, any azimuth; a new one every
20 ms), starting on the ground (at the anchor with the tether coiled, or offset with it lying on
the ground) or in the air (anywhere within the tether's reach, moving, tilted, spinning).
All runs step together through ``sim.advance_batch``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from tmav_gym import sim
from tmav_gym.config import SimConfig
from tmav_gym.physics import params as P
from tmav_gym.scenarios import kernel_settings

SEED = 20240611
N_RUNS = 1000
DURATION = 1.5  # s
CTRL_EVERY = 10  # physics steps per command (20 ms)
WIND_MAX = 15.0  # m/s


def random_quaternion_tilt(rng, max_tilt):
    """Unit quaternion (w, x, y, z) tilted by up to max_tilt about a random horizontal axis, any heading."""
    yaw = rng.uniform(-math.pi, math.pi)
    tilt = rng.uniform(0.0, max_tilt)
    az = rng.uniform(-math.pi, math.pi)
    qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    qt = np.array([math.cos(tilt / 2), math.sin(tilt / 2) * math.cos(az), math.sin(tilt / 2) * math.sin(az), 0.0])
    w1, x1, y1, z1 = qt
    w2, x2, y2, z2 = qz
    q = np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                  w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    return q / np.linalg.norm(q)


def plausible_tether(y: np.ndarray, n: int, L: float) -> bool:
    """Finite, and no element stretched beyond 0.1 % (a tether hanging at rest carries ~3 N: 2e-5)."""
    if not np.all(np.isfinite(y)):
        return False
    pts = np.vstack([[0.0, 0.0, 0.0], y[P.S_NODES:P.S_NODES + 3 * (n - 2)].reshape(-1, 3), y[P.S_POS:P.S_POS + 3]])
    return bool(np.linalg.norm(np.diff(pts, axis=0), axis=1).max() < (L / (n - 1)) * 1.001)


def random_runs(cfg: SimConfig, rng, n_runs: int):
    p, n = cfg.params_array(), cfg.n_nodes
    L = cfg.tether.length
    states = np.empty((n_runs, P.state_size(n)))
    winds = np.zeros((n_runs, P.N_WIND))
    kind = np.empty(n_runs, dtype=object)
    for i in range(n_runs):
        r = i % 4
        if r == 0:  # on the ground at the anchor, tether coiled (the paper's start)
            pos, vel, q, w = np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
            kind_i = "ground-coil"
        elif r == 1:  # on the ground, offset, the tether lying on the ground
            d, a = rng.uniform(0.2, 0.95 * L), rng.uniform(-math.pi, math.pi)
            pos = np.array([d * math.cos(a), d * math.sin(a), 0.0])
            vel, q, w = np.zeros(3), random_quaternion_tilt(rng, 0.05), np.zeros(3)
            kind_i = "ground-offset"
        else:  # in the air, within reach, moving
            d = rng.uniform(0.3, 0.99 * L)
            a = rng.uniform(-math.pi, math.pi)
            el = rng.uniform(0.05, math.pi / 2)
            pos = d * np.array([math.cos(el) * math.cos(a), math.cos(el) * math.sin(a), math.sin(el)])
            vel = rng.uniform(-3.0, 3.0, 3)
            q = random_quaternion_tilt(rng, math.radians(30.0))
            w = rng.uniform(-2.0, 2.0, 3)
            kind_i = "air"
        kind[i] = kind_i
        y = sim.initial_state(pos, vel, params=p, n_nodes=n, quaternion=q, omega=w)
        if cfg.tethered:
            assert plausible_tether(y, n, L), (pos, kind_i)  # every start is the simulator's own
        states[i] = y
        # wind: |mean| + amplitude <= 15 m/s, both horizontal, any direction
        total = rng.uniform(0.0, WIND_MAX)
        share = rng.uniform(0.0, 1.0)
        a_mean, a_sin = rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)
        winds[i, P.W_MEAN_X] = share * total * math.cos(a_mean)
        winds[i, P.W_MEAN_Y] = share * total * math.sin(a_mean)
        winds[i, P.W_AMPLITUDE] = (1.0 - share) * total
        winds[i, P.W_FREQUENCY] = rng.uniform(0.05, 2.0)
        winds[i, P.W_PHASE] = rng.uniform(0.0, 2 * math.pi)
        winds[i, P.W_DIR_X], winds[i, P.W_DIR_Y] = math.cos(a_sin), math.sin(a_sin)
    return states, winds, kind


def random_commands(cfg: SimConfig, rng, n_runs: int):
    c = cfg.controller
    f = rng.uniform(c.f_min, c.f_max, n_runs)
    tilt = rng.uniform(0.0, math.radians(c.phi_max_deg), n_runs)
    az = rng.uniform(-math.pi, math.pi, n_runs)
    return np.column_stack([f * np.sin(tilt) * np.cos(az), f * np.sin(tilt) * np.sin(az), f * np.cos(tilt)])


def run_batch(cfg: SimConfig, seed: int, n_runs: int, duration: float = DURATION):
    rng = np.random.default_rng(seed)
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    h, code, last = kernel_settings(cfg)
    states, winds, kind = random_runs(cfg, rng, n_runs)
    gusts = np.zeros((n_runs, 0, 3))
    n_ctrl = int(round(duration / (h * CTRL_EVERY)))
    bad_step = np.full(n_runs, -1)
    max_speed = np.zeros(n_runs)
    min_z = np.zeros(n_runs)
    nf = n - 2
    for k in range(n_ctrl):
        times = np.full(n_runs, k * CTRL_EVERY * h)
        cmds = random_commands(cfg, rng, n_runs)
        states = sim.advance_batch(states, cmds, times, h, CTRL_EVERY, p, c, winds, gusts, n, code, last,
                                   numba.get_num_threads())
        finite = np.all(np.isfinite(states), axis=1)
        bad_step[(~finite) & (bad_step < 0)] = k
        states[~finite] = np.nan_to_num(states[~finite])  # keep going for the others
        max_speed = np.maximum(max_speed, np.abs(states[:, P.S_VEL:P.S_VEL + 3]).max(axis=1))
        zs = [states[:, P.S_POS + 2]]
        if nf > 0 and cfg.tethered:
            zs.append(states[:, P.S_NODES:P.S_NODES + 3 * nf].reshape(n_runs, nf, 3)[:, :, 2].min(axis=1))
        min_z = np.minimum(min_z, np.min(zs, axis=0))
    qn = np.linalg.norm(states[:, P.S_QUAT:P.S_QUAT + 4], axis=1)
    return states, kind, bad_step, max_speed, min_z, qn


def _report(kind, bad_step):
    bad = np.nonzero(bad_step >= 0)[0]
    return f"{len(bad)} of {len(kind)} runs went non-finite; first: " + ", ".join(
        f"run {i} ({kind[i]}) at control step {bad_step[i]}" for i in bad[:10])


def _check(cfg, seed, n_runs, duration=DURATION):
    states, kind, bad_step, max_speed, min_z, qn = run_batch(cfg, seed, n_runs, duration)
    assert np.all(bad_step < 0), _report(kind, bad_step)
    assert np.all(np.isfinite(states))
    np.testing.assert_allclose(qn, 1.0, atol=1e-9)  # unit quaternions
    assert min_z.min() >= -1e-12  # the ground holds
    assert max_speed.max() < 100.0  # nothing flung off (40 N on 2 kg for 1.5 s is < 30 m/s)
    return kind


def test_no_nan_over_1000_random_tethered_runs():
    kind = _check(SimConfig(), SEED, N_RUNS)
    assert len(kind) == 1000
    assert sum(k.startswith("ground") for k in kind) == 500 and sum(k.startswith("air") for k in kind) == 500


@pytest.mark.slow
def test_no_nan_over_1000_random_tethered_runs_ideal_attitude():
    _check(SimConfig().replace(attitude={"mode": "ideal"}), SEED + 1, N_RUNS)


@pytest.mark.slow
def test_no_nan_over_random_runs_accurate_integrator():
    _check(SimConfig().replace(sim={"integrator": "accurate"}), SEED + 2, 200)


def test_no_nan_over_random_runs_free_flight():
    _check(SimConfig(tethered=False), SEED + 3, 200)


def test_no_nan_with_40_nodes():
    _check(SimConfig().replace(tether={"n_nodes": 40}), SEED + 4, 100, duration=1.0)
