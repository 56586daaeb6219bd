"""The paper's controller as a policy; zero residual is the same controller."""

import numpy as np
import pytest

import gymnasium as gym
from tmav_gym.envs import BaselinePolicy, TetheredHoverEnv, TetheredHoverVectorEnv


@pytest.mark.parametrize("tethered, wind", [(True, "paper-9"), (False, "paper-5"), (True, "random")])
def test_residual_zero_equals_baseline_in_direct_mode(warm, tethered, wind):
    e_dir = gym.make("TetheredHover-v0", tethered=tethered, wind=wind)
    e_res = gym.make("TetheredHover-v0", tethered=tethered, wind=wind, action_mode="residual")
    policy = BaselinePolicy(e_dir)
    o1, _ = e_dir.reset(seed=11)
    o2, _ = e_res.reset(seed=11)
    np.testing.assert_array_equal(o1[:21], o2[:21])
    worst = 0.0
    for _ in range(500):
        a, _ = policy.predict(o1)
        o1, r1, t1, tr1, i1 = e_dir.step(a)
        o2, r2, t2, tr2, i2 = e_res.step(np.zeros(3, dtype=np.float32))
        worst = max(worst, np.abs(e_dir.unwrapped.state - e_res.unwrapped.state).max())
        assert t1 == t2 and tr1 == tr2
    assert worst < 1e-9
    assert abs(i1["episode_rms_error"] - i2["episode_rms_error"]) < 1e-9


def test_baseline_hovers(warm):
    env = gym.make("TetheredHover-v0", wind="paper-5")
    policy = BaselinePolicy(env)
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(policy.predict(obs)[0])
        done = term or trunc
    assert trunc and not term
    assert info["episode_rms_error"] < 0.3


def test_action_map_round_trip(warm):
    env = TetheredHoverEnv()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = rng.uniform(-1, 1, 3)
        a[:2] /= max(1.0, np.linalg.norm(a[:2]))
        t = env.action_to_thrust(a)
        f = np.linalg.norm(t)
        assert 2.0 - 1e-9 <= f <= 40.0 + 1e-9
        assert np.degrees(np.arccos(t[2] / f)) <= 30.0 + 1e-9
        np.testing.assert_allclose(env.thrust_to_action(t), a, atol=1e-12)
    np.testing.assert_allclose(env.action_to_thrust(np.zeros(3)), [0.0, 0.0, 21.0])


def test_baseline_policy_batched_and_from_obs(warm):
    venv = TetheredHoverVectorEnv(num_envs=4, wind="paper-7")
    policy = BaselinePolicy(venv)
    approx = BaselinePolicy(venv, from_obs=True)
    obs, _ = venv.reset(seed=0)
    for _ in range(50):
        a, _ = policy.predict(obs)
        b, _ = approx.predict(obs)
        assert a.shape == (4, 3)
        np.testing.assert_allclose(a, b, atol=1e-4)
        obs, *_ = venv.step(a)
    single = TetheredHoverEnv(wind="paper-7")
    o, _ = single.reset(seed=2)
    np.testing.assert_allclose(BaselinePolicy(single).predict(o)[0], single.baseline_action())
    res = TetheredHoverEnv(action_mode="residual")
    res.reset(seed=0)
    np.testing.assert_array_equal(BaselinePolicy(res).predict(None)[0], 0.0)
