"""Shared fixtures of the env tests. The first env step compiles (or loads from numba's cache)
the kernels; ``warm`` does it once per session."""

import numpy as np
import pytest


@pytest.fixture(scope="session")
def warm():
    import gymnasium as gym

    import tmav_gym  # noqa: F401
    from tmav_gym.envs import TetheredHoverVectorEnv

    env = gym.make("TetheredHover-v0")
    env.reset(seed=0)
    env.step(np.zeros(3, dtype=np.float32))
    env.step(np.zeros(3))
    venv = TetheredHoverVectorEnv(num_envs=2)
    venv.reset(seed=0)
    venv.step(np.zeros((2, 3)))
    return True


def _rollout(env, seed, n_steps, actions=None, reset_on_done=True):
    """(obs, rewards, terminated, truncated, infos) of a seeded rollout of a single env."""
    obs, info = env.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "terminated": [], "truncated": [], "info": [info]}
    rng = np.random.default_rng(seed)
    for k in range(n_steps):
        a = rng.uniform(-1, 1, 3) if actions is None else actions(k, obs)
        obs, r, term, trunc, info = env.step(a)
        for key, v in zip(("obs", "reward", "terminated", "truncated", "info"), (obs, r, term, trunc, info)):
            out[key].append(v)
        if (term or trunc) and reset_on_done:
            obs, info = env.reset()
            out["obs"].append(obs)
            out["info"].append(info)
    return out


@pytest.fixture
def rollout():
    return _rollout
