"""The single env: Gymnasium / SB3 checkers, determinism, pickling, bad input, info and reward."""

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import tmav_gym  # noqa: F401
from tmav_gym.config import ConfigError, SimConfig
from tmav_gym.envs import TetheredHoverEnv

REPLAY_KEYS = ("time", "position", "quaternion", "target", "tether_nodes", "tether_tension", "anchor_tension",
               "thrust_vector", "wind", "position_error", "rms_error", "tilt")


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("TetheredHover-v0", {}),
        ("FreeHover-v0", {}),
        ("TetheredHover-v0", {"attitude_obs": "quaternion", "observe_wind": True, "sensor_noise": True,
                              "action_mode": "residual", "turbulence": "light"}),
    ],
)
def test_gymnasium_check_env_no_warnings(warm, env_id, kwargs, tmp_path, monkeypatch):
    """Also the render check: check_env makes the env again in every declared render mode; headless,
    human mode writes its Rerun stream to a file."""
    from gymnasium.utils.env_checker import check_env

    from tmav_gym.render import RERUN_SAVE

    monkeypatch.setenv(RERUN_SAVE, str(tmp_path / "human.rrd"))
    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not w, [str(x.message) for x in w]


@pytest.mark.parametrize("env_id", ["TetheredHover-v0", "FreeHover-v0"])
def test_sb3_check_env_no_warnings(warm, env_id):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        check_env(env.unwrapped, warn=True)
    assert not w, [str(x.message) for x in w]


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if a is None or b is None:
        return a is b
    return np.array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("kwargs", [{}, {"sensor_noise": True, "turbulence": "moderate", "episode_seconds": 1.0}])
def test_same_seed_same_episode_bit_for_bit(warm, rollout, kwargs):
    r1 = rollout(gym.make("TetheredHover-v0", **kwargs), 7, 120)
    r2 = rollout(gym.make("TetheredHover-v0", **kwargs), 7, 120)
    for key in r1:
        assert len(r1[key]) == len(r2[key])
        for a, b in zip(r1[key], r2[key]):
            assert _same(a, b), key
    r3 = rollout(gym.make("TetheredHover-v0", **kwargs), 8, 5)
    assert not np.array_equal(r1["obs"][0], r3["obs"][0])


def test_pickle_continues_identically(warm):
    env = gym.make("TetheredHover-v0", sensor_noise=True)
    env.reset(seed=3)
    for _ in range(10):
        env.step(np.full(3, 0.1, dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        a = np.array([0.2, -0.1, 0.05], dtype=np.float32)
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        assert np.array_equal(o1, o2) and r1 == r2
    clone2 = pickle.loads(pickle.dumps(env.unwrapped))
    assert np.array_equal(clone2.state, env.unwrapped.state)


def test_nan_action_raises(warm):
    env = gym.make("TetheredHover-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0.0, np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="3 entries"):
        env.step(np.zeros(4))


def test_out_of_range_actions_are_clipped(warm):
    e1, e2 = TetheredHoverEnv(), TetheredHoverEnv()
    e1.reset(seed=1)
    e2.reset(seed=1)
    o1, r1, _, _, i1 = e1.step(np.array([5.0, -3.0, np.inf]))
    o2, r2, _, _, i2 = e2.step(np.array([1.0, -1.0, 1.0]))
    assert np.array_equal(o1, o2) and r1 == r2
    assert np.array_equal(i1["action"], [1.0, -1.0, 1.0])
    assert np.array_equal(o1[21:24], [1.0, -1.0, 1.0])  # the previous-action slot holds the clipped action


def test_bad_keywords_and_values_name_them():
    with pytest.raises(TypeError, match="not_a_keyword"):
        gym.make("TetheredHover-v0", not_a_keyword=1)
    for key, value in [("action_mode", "torque"), ("ctrl_dt", 0.003), ("episode_seconds", -1.0),
                       ("target", (0, 0)), ("wind", "hurricane"), ("start", "air"), ("sensor_noise", {"gps": 1.0}),
                       ("attitude_obs", "euler"), ("max_distance", 0.0), ("turbulence", "strong")]:
        with pytest.raises(ValueError, match=key if key not in ("wind", "turbulence", "sensor_noise") else key):
            TetheredHoverEnv(**{key: value})
    with pytest.raises(ValueError, match="n_nodes"):
        TetheredHoverEnv(n_nodes=1)
    with pytest.raises(ConfigError, match="attitude.mode"):
        TetheredHoverEnv(attitude={"mode": "psychic"})
    with pytest.raises(ConfigError, match="vehicle.mas"):
        TetheredHoverEnv(config={"vehicle": {"mas": 2.0}})
    with pytest.raises(ValueError, match="render_mode"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium's own warning about the unknown render mode
        gym.make("TetheredHover-v0", render_mode="ascii")


def test_config_file_with_env_table(tmp_path, warm):
    path = tmp_path / "env_test.toml"
    path.write_text('[tether]\nn_nodes = 5\n\n[env]\nwind = "paper-7"\nepisode_seconds = 1.0\ntethered = true\n')
    env = TetheredHoverEnv(config=path)
    assert env.config.tether.n_nodes == 5 and env.max_steps == 50
    assert env.settings.kwargs["wind"] == "paper-7"
    env2 = TetheredHoverEnv(config=str(path), episode_seconds=2.0)  # explicit keywords win
    assert env2.max_steps == 100
    _, info = env.reset(seed=0)
    assert info["tether_nodes"].shape == (5, 3)
    bad = tmp_path / "bad.toml"
    bad.write_text("[env]\nwindd = 3\n")
    with pytest.raises(ConfigError, match="env.windd"):
        TetheredHoverEnv(config=bad)
    env3 = TetheredHoverEnv(config=SimConfig().replace(tether={"n_nodes": 12}), attitude="ideal")
    assert env3.config.tether.n_nodes == 12 and env3.config.attitude.mode == "ideal"


def test_example_env_configs_load():
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2] / "configs"
    files = sorted(root.glob("env_*.toml"))
    assert files
    for f in files:
        TetheredHoverEnv(config=f)


def test_info_keys_and_observation_layout(warm):
    env = TetheredHoverEnv(wind="paper-9")
    obs, info = env.reset(seed=2)
    for key in REPLAY_KEYS:
        assert key in info
    assert info["tether_nodes"].shape == (9, 3)
    np.testing.assert_array_equal(info["tether_nodes"][-1], info["position"])
    np.testing.assert_array_equal(info["tether_nodes"][0], 0.0)
    for k in range(30):
        obs, r, term, trunc, info = env.step(env.baseline_action())
    st = env.state
    np.testing.assert_allclose(obs[0:3], st[0:3] - env.target, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(obs[3:6], st[3:6], rtol=1e-6, atol=1e-6)
    from tmav_gym.physics.vehicle import rotation_matrix

    R = rotation_matrix(st[6:10])
    np.testing.assert_allclose(obs[6:15], R.T.ravel(), atol=1e-6)  # columns of R
    np.testing.assert_allclose(obs[15:18], st[10:13], atol=1e-6)
    np.testing.assert_allclose(obs[18:21], R.T @ info["tether_force"], rtol=1e-5, atol=1e-5)
    assert math.isclose(info["rms_error"], math.sqrt(np.mean(info["position_error"] ** 2)), rel_tol=1e-12)
    assert math.isclose(info["time"], 30 * 0.02)
    # the paper's wind: 9 sin(2 pi 0.5 t) along X
    np.testing.assert_allclose(info["wind"], [9.0 * math.sin(math.pi * info["time"]), 0.0, 0.0], atol=1e-12)
    assert math.isclose(r, info["reward_rms"] + info["reward_action_rate"] + info["reward_tilt"]
                        + info["reward_termination"], rel_tol=1e-12)
    assert info["reward_rms"] == -info["rms_error"]
    assert len(env.obs_names) == obs.shape[0] == 24


def test_episode_end_rms_and_truncation(warm):
    env = gym.make("TetheredHover-v0", episode_seconds=0.5, wind="paper-5")
    env.reset(seed=0)
    errs = []
    for k in range(25):
        obs, r, term, trunc, info = env.step(env.unwrapped.baseline_action())
        errs.append(info["rms_error"])
        assert not term
        assert trunc == (k == 24)
    assert math.isclose(info["episode_rms_error"], math.sqrt(np.mean(np.square(errs))), rel_tol=1e-12)


def test_quaternion_and_wind_observation(warm):
    env = TetheredHoverEnv(attitude_obs="quaternion", observe_wind=True, wind="paper-3")
    obs, info = env.reset(seed=0)
    assert obs.shape == (22,)
    obs, _, _, _, info = env.step(np.zeros(3))
    np.testing.assert_allclose(obs[19:22], info["wind"], atol=1e-6)
    q = info["quaternion"] * (1.0 if info["quaternion"][0] >= 0 else -1.0)
    np.testing.assert_allclose(obs[6:10], q, atol=1e-6)


def test_sensor_noise_is_seeded_and_spares_the_action(warm):
    e1 = TetheredHoverEnv(sensor_noise=True, start_position_noise=0.0, start_velocity_noise=0.0, wind="none")
    e2 = TetheredHoverEnv(start_position_noise=0.0, start_velocity_noise=0.0, wind="none")
    o1, _ = e1.reset(seed=4)
    o2, _ = e2.reset(seed=4)
    assert not np.array_equal(o1[:21], o2[:21])
    np.testing.assert_array_equal(o1[21:], o2[21:])
    assert np.all(np.abs(o1[0:3] - o2[0:3]) < 0.3)


def test_starts(warm):
    env = TetheredHoverEnv(start_position_noise=0.0, start_velocity_noise=0.0, wind="none")
    _, info = env.reset(seed=0)
    np.testing.assert_allclose(info["position"], [0, 0, 10])  # |r_d| = L: the tether hangs straight
    nodes = info["tether_nodes"]
    assert np.min(np.linalg.norm(np.diff(nodes, axis=0), axis=1)) > 1.0  # not collapsed at a point
    # the tether's weight hangs on the vehicle, about lambda L g = 2.74 N
    assert 2.0 < info["tether_tension"] < 3.0
    env = TetheredHoverEnv(start="takeoff", wind="paper-9")
    _, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["position"], 0.0)
    for _ in range(100):  # the paper's climb: no crash although it starts on the ground
        _, _, term, _, info = env.step(env.baseline_action())
        assert not term
    assert info["position"][2] > 5.0
    # a start away from the target: the tether partly on the ground, in equilibrium
    env = TetheredHoverEnv(target=(0.5, 0.0, 9.6), start_position_noise=0.0, start_velocity_noise=0.0, wind="none")
    _, info = env.reset(seed=0)
    assert 2.0 < info["tether_tension"] < 3.0


def test_terminations(warm):
    # crash: minimum thrust, free flight
    env = TetheredHoverEnv(tethered=False, wind="none")
    env.reset(seed=0)
    for k in range(200):
        _, r, term, trunc, info = env.step(np.array([0.0, 0.0, -1.0]))
        if term:
            break
    assert term and info["crashed"] and not info["out_of_bounds"]
    assert info["reward_termination"] < -100.0 and "episode_rms_error" in info
    # leaving the region
    env = TetheredHoverEnv(tethered=False, wind="none", max_distance=0.2, start_position_noise=0.0)
    env.reset(seed=0)
    for k in range(200):
        _, r, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0]))
        if term:
            break
    assert term and info["out_of_bounds"]
    # a non-finite state: terminate with a flag, never raise, observation still valid
    env = TetheredHoverEnv()
    env.reset(seed=0)
    env._state[3] = np.nan
    obs, r, term, trunc, info = env.step(np.zeros(3))
    assert term and info["nonfinite"] and math.isfinite(r)
    assert env.observation_space.contains(obs)


def test_reset_options(warm):
    env = TetheredHoverEnv()
    _, info = env.reset(seed=0, options={"wind": "paper-9", "start": "takeoff"})
    np.testing.assert_array_equal(info["position"], 0.0)
    np.testing.assert_allclose(env.wind_vector[3:5], [9.0, 0.5])
    _, info = env.reset(seed=0)
    assert info["position"][2] > 9.0
    with pytest.raises(ValueError, match="unknown option"):
        env.reset(options={"gravity": 0})


def test_free_flight_info(warm):
    env = gym.make("FreeHover-v0")
    obs, info = env.reset(seed=0)
    assert info["tether_nodes"].shape == (0, 3) and info["tether_tension"] == 0.0
    np.testing.assert_array_equal(obs[18:21], 0.0)
