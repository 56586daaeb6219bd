"""[ppo] frame_stack: the key's checks, a stacked policy trained, saved, evaluated, and its stack
rebuilt when it plays (the same as in training, reset per env at episode ends)."""

import json

import numpy as np
import pytest

from agents.evaluate import evaluate
from agents.policy import PPOPolicy, load_normalization
from agents.train_ppo import load_train_config, train
from tmav_gym.config import ConfigError


@pytest.fixture(scope="module")
def stacked_policy(train_tiny):
    return train_tiny("stack", ppo="frame_stack = 2\n",
                      run="eval_every = 100_000\neval_episodes = 2\ncheckpoint_every = 100_000\n", timesteps=1024)


def _env(policy, num_envs, seed, **kwargs):
    from tmav_gym.envs import TetheredHoverSB3VecEnv

    vec = TetheredHoverSB3VecEnv(num_envs=num_envs, **dict(policy.env_kwargs, **kwargs))
    vec.seed(seed)
    return vec


@pytest.mark.parametrize("value, message", [(0, "must be > 0"), (-2, "must be > 0"), (2.5, "must be an integer"),
                                            ("4", "must be an integer"), (True, "must be an integer")])
def test_a_bad_frame_stack_is_refused(tmp_path, value, message):
    cfg = tmp_path / "x.toml"
    cfg.write_text(f"[ppo]\nframe_stack = {json.dumps(value)}\n")
    with pytest.raises(ConfigError, match=f"ppo.frame_stack: {message}"):
        load_train_config(cfg)


def test_without_the_key_the_policy_sees_one_observation(tmp_path):
    cfg = tmp_path / "x.toml"
    cfg.write_text("[ppo]\nnum_envs = 8\n")
    assert load_train_config(cfg)["ppo"]["frame_stack"] == 1


def test_a_stacked_policy_is_saved_and_evaluated(stacked_policy):
    from stable_baselines3 import PPO

    rec = json.loads((stacked_policy / "record.json").read_text())
    assert rec["frame_stack"] == 2
    n_obs = len(rec["obs_names"])
    assert PPO.load(stacked_policy / "model.zip", device="cpu").observation_space.shape == (2 * n_obs,)
    # the statistics keep the env's layout: normalised first, stacked after
    assert load_normalization(stacked_policy / "vecnormalize.pkl").obs_rms.mean.shape == (n_obs,)
    rows = evaluate([str(stacked_policy)], ("tethered",), paper_episodes=1, random_episodes=2)
    assert rows and all(np.isfinite(r["rms_mean"]) for r in rows)


def test_playing_rebuilds_the_training_stack(stacked_policy):
    """PPOPolicy's actions are the model's on VecFrameStack(VecNormalize(env)), across episode ends."""
    from stable_baselines3.common.vec_env import VecFrameStack

    policy = PPOPolicy(stacked_policy)
    short = {"episode_seconds": 0.1}  # 5 steps: the run crosses two episode ends
    vec, ref_vec = _env(policy, 2, 7, **short), _env(policy, 2, 7, **short)
    norm = load_normalization(stacked_policy / "vecnormalize.pkl", ref_vec)
    norm.training, norm.norm_reward = False, False
    ref = VecFrameStack(norm, n_stack=2)
    policy.start(vec)
    obs, ref_obs, dones = vec.reset(), ref.reset(), None
    seen_done = False
    for _ in range(12):
        action = policy.act(vec, obs, dones)
        ref_action, _ = policy._model.predict(ref_obs, deterministic=True)
        np.testing.assert_array_equal(action, ref_action)
        obs, _, dones, _ = vec.step(action)
        ref_obs, _, ref_dones, _ = ref.step(ref_action)
        np.testing.assert_array_equal(dones, ref_dones)
        seen_done |= bool(dones.any())
    assert seen_done


def test_the_first_action_of_an_episode_does_not_depend_on_the_previous_one(stacked_policy):
    policy = PPOPolicy(stacked_policy)
    vec = _env(policy, 2, 3)
    policy.start(vec)
    obs, dones = vec.reset(), None
    for _ in range(20):
        obs, _, dones, _ = vec.step(policy.act(vec, obs, dones))
    # env 0 ends its episode here (obs[0] stands for the next one's first), env 1 goes on
    after_history = policy.act(vec, obs, np.array([True, False]))
    policy.start(vec)
    fresh = policy.act(vec, obs)
    np.testing.assert_array_equal(after_history[0], fresh[0])
    assert not np.array_equal(after_history[1], fresh[1])  # env 1's stack still holds its past


def test_a_stacked_policy_resumes(stacked_policy, tmp_path):
    out = train(str(stacked_policy / "config.toml"), out=str(tmp_path / "resumed"), timesteps=1536,
                resume=str(stacked_policy), progress_bar=False)
    rec = json.loads((out / "record.json").read_text())
    assert rec["timesteps"] >= 1536 and rec["frame_stack"] == 2
