"""Bad input gets a clear error, and the first observation agrees with the start state."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest

from tmav_gym.config import ConfigError
from tmav_gym.envs import BaselinePolicy, TetheredHoverEnv
from tmav_gym.physics.params import S_NODES, S_POS, S_VEL
from tmav_gym.physics.statics import following_velocities


def test_a_target_at_or_below_the_crash_height_is_refused():
    with pytest.raises(ValueError, match="target.*floor_height"):
        TetheredHoverEnv(target=(0.0, 0.0, 0.5))
    with pytest.raises(ValueError, match="target.*floor_height"):
        TetheredHoverEnv(target=(0.0, 0.0, 2.0), floor_height=3.0)


def test_a_target_beyond_the_tethers_reach_is_refused_only_when_tethered():
    with pytest.raises(ValueError, match="target.*beyond the tether's reach"):
        TetheredHoverEnv(target=(0.0, 0.0, 10.5))
    with pytest.raises(ValueError, match="beyond the tether's reach"):
        TetheredHoverEnv(target=(8.0, 0.0, 8.0))
    TetheredHoverEnv(target=(0.0, 0.0, 10.0))  # the paper's: exactly at reach
    TetheredHoverEnv(target=(8.0, 0.0, 8.0), tethered=False)
    TetheredHoverEnv(target=(0.0, 0.0, 20.0), config={"tether": {"length": 25.0}})


def test_gust_samples_finer_than_a_millisecond_are_refused():
    with pytest.raises(ValueError, match=r"^turbulence\.dt: must be >= 0.001 s"):
        TetheredHoverEnv(turbulence={"dt": 1e-7})
    TetheredHoverEnv(turbulence={"dt": 1e-3})


def test_episodes_whose_tables_would_not_fit_in_memory_are_refused():
    with pytest.raises(ValueError, match="episode_seconds.*rows of per-episode tables"):
        TetheredHoverEnv(episode_seconds=1e6, sensor_noise=True)
    with pytest.raises(ValueError, match="episode_seconds"):
        TetheredHoverEnv(episode_seconds=2e4, turbulence={"dt": 1e-3})  # 2e7 gust samples
    TetheredHoverEnv(episode_seconds=2e4)  # 1e6 steps, no table


def test_a_tether_stiffer_than_any_cable_is_refused():
    with pytest.raises(ConfigError, match=r"^config\.tether\.young_modulus: must be at most 1e\+12 Pa"):
        TetheredHoverEnv(config={"tether": {"young_modulus": 2e15}})
    TetheredHoverEnv(config={"tether": {"young_modulus": 2e11}})  # steel


def test_a_bad_value_names_its_path_and_the_file_it_came_from(tmp_path):
    path = tmp_path / "env_x.toml"
    path.write_text('[tether]\nn_nodes = 5\n[env]\nctrl_dt = 0.003\nwind = "paper-9"\n')
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: env\.ctrl_dt: must be a positive multiple"):
        TetheredHoverEnv(config=path)
    assert TetheredHoverEnv(config=path, ctrl_dt=0.02).max_steps == 500  # an explicit keyword replaces the file's
    with pytest.raises(ConfigError, match=r"^ctrl_dt: must be a positive multiple of the physics step"):
        TetheredHoverEnv(ctrl_dt=0.003)
    with pytest.raises(ConfigError, match=r"^config\.env\.wind\.amplitude: must be at most 50 m/s, got 60\.0$"):
        TetheredHoverEnv(config={"env": {"wind": 60.0}})
    with pytest.raises(ConfigError, match=r"^config\.tether\.length: must be > 0, got 0\.0$"):
        TetheredHoverEnv(config={"tether": {"length": 0.0}})
    with pytest.raises(ConfigError, match=r"^sensor_noise\.gps: unknown key; known: angular_velocity"):
        TetheredHoverEnv(sensor_noise={"gps": 1.0})
    with pytest.raises(ConfigError, match=r"^target\[1\]: must be finite, got nan$"):
        TetheredHoverEnv(target=(0.0, float("nan"), 8.0))
    with pytest.raises(ConfigError, match=r"^target_range\.height: must be above floor_height = 0\.5 m"):
        TetheredHoverEnv(tethered=False, target_range={"height": (0.2, 1.0), "radius": 1.0})
    with pytest.raises(ConfigError, match=r"^wind\.type: must be one of 'none', 'paper', 'random', 'sinusoid'"):
        TetheredHoverEnv(wind={"type": "gale"})
    with pytest.raises(TypeError, match="not_a_keyword"):  # an unknown keyword stays a TypeError
        TetheredHoverEnv(not_a_keyword=1)


# ---- the start state: the tether moves with the vehicle ---------------------------------------


def _load_cells(env, seeds):
    """|load cell| in the first observation and after one step of the paper's controller."""
    policy = BaselinePolicy(env)
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        obs1, *_ = env.step(policy.predict(obs)[0])
        out.append((np.linalg.norm(obs[18:21]), np.linalg.norm(obs1[18:21])))
    return np.array(out)


def test_the_first_load_cell_reading_is_the_hanging_tethers_weight_not_a_damper_jolt(warm):
    """Nodes at rest under a moving vehicle read up to ~300 N at reset (the last element's damper
    at the start speed) and ~2 N a step later; now the reset reading is the tether's pull."""
    env = gym.make("TetheredHover-v0", wind="none", target=(2.0, 0.0, 8.0))  # within reach: the tether hangs
    f = _load_cells(env, range(20))
    assert f[:, 0].max() < 3.0, f[:, 0].max()
    assert np.abs(f[:, 0] - f[:, 1]).max() < 1.0, np.abs(f[:, 0] - f[:, 1]).max()


def test_at_full_reach_the_start_pull_stays_near_the_static_one(warm):
    """At [0, 0, 10] the tether is nearly straight and cannot follow an outward start velocity
    without stretching: a damper force remains, tens of newtons, not hundreds."""
    env = gym.make("TetheredHover-v0", wind="none")
    f = _load_cells(env, range(20))
    assert f[:, 0].max() < 60.0, f[:, 0].max()


def test_following_velocities_move_a_hanging_strand_without_stretching_it():
    # a vertical strand from the vehicle at (2, 0, 7.6) down to a node just above the ground,
    # joined to the anchor by a slack element
    l_u = 1.25
    l_taut = l_u * (1.0 + 2e-5)  # stretched by the weight below
    interior = np.array([[1.2, 0, 0], [2, 0, 0.1]] + [[2, 0, 0.1 + k * l_taut] for k in range(1, 6)], dtype=float)
    top = np.array([2.0, 0.0, 0.1 + 6 * l_taut])
    v = np.array([-0.4, 0.3, 0.4])
    u = following_velocities(interior, top, v, l_u, 0.035, 650.0, 1.0)
    nodes = np.vstack([np.zeros(3), interior, top])
    vel = np.vstack([np.zeros(3), u, v])
    d = np.diff(nodes, axis=0)
    t = d / np.linalg.norm(d, axis=1, keepdims=True)
    rate = np.einsum("ij,ij->i", t, np.diff(vel, axis=0))
    assert np.all(u[0] == 0.0)  # the node on the ground stays
    assert 650.0 * np.abs(rate[2:]).max() < 0.2  # the strand's dampers pull with < 0.2 N
    # nodes at rest would stretch the top element at the vehicle's vertical speed
    assert 650.0 * abs(v @ t[-1]) > 200.0


def test_the_start_state_holds_the_node_velocities(warm):
    env = TetheredHoverEnv(wind="none", target=(2.0, 0.0, 8.0))
    env.reset(seed=0)
    y = env.state
    nf = env.settings.n - 2
    assert np.any(y[S_VEL:S_VEL + 3] != 0.0)
    assert np.abs(y[S_NODES + 3 * nf:S_NODES + 6 * nf]).max() > 0.1
    assert y[S_POS + 2] > 7.0


def test_more_nodes_than_the_fixed_integrator_holds_are_refused_naming_the_one_that_works():
    from tmav_gym import sim

    TetheredHoverEnv(n_nodes=sim.MAX_NODES_FIXED)
    with pytest.raises(ValueError, match="n_nodes.*integrator='accurate'"):
        TetheredHoverEnv(n_nodes=sim.MAX_NODES_FIXED + 1)
    with pytest.raises(ValueError, match="n_nodes"):
        gym.make("TetheredHover-v0", n_nodes=129)
    with pytest.raises(ValueError, match="16 nodes at sim_dt = 0.004"):
        TetheredHoverEnv(n_nodes=20, config={"sim": {"sim_dt": 0.004}}, ctrl_dt=0.02)
    TetheredHoverEnv(n_nodes=129, integrator="accurate")
    TetheredHoverEnv(n_nodes=129, tethered=False)  # no tether, no limit


def test_winds_no_multirotor_flies_in_are_refused_at_make():
    # found by the property test: a 1e154 m/s "paper case" was accepted and failed at reset
    for wind in (1.34e154, 51.0, {"type": "random", "amplitude": (0.0, 60.0)},
                 {"type": "random", "mean_speed": (0.0, 45.0), "mean": (10.0, 0.0, 0.0)},
                 {"type": "sinusoid", "frequency": 1e6}):
        with pytest.raises(ValueError, match="must be at most"):
            TetheredHoverEnv(wind=wind)
    with pytest.raises(ValueError, match=r"^turbulence\.wind_speed_20ft: must be at most 50 m/s"):
        TetheredHoverEnv(turbulence=1e3)
    TetheredHoverEnv(wind=50.0, turbulence="severe")
