"""The CleanRL-style loop of docs/clients.md, run as written there (the code block is read from the
document, so the two cannot drift apart)."""

import re
from pathlib import Path

import gymnasium as gym
import numpy as np

DOC = Path(__file__).resolve().parents[2] / "docs" / "clients.md"


def cleanrl_block() -> str:
    [block] = [b for b in re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S) if "def make_env(" in b]
    return block


def test_cleanrl_loop_as_documented():
    ns: dict = {}
    exec(compile(cleanrl_block(), str(DOC), "exec"), ns)  # 4 envs, 100 steps
    envs, obs, rewards = ns["envs"], ns["obs"], ns["rewards"]
    assert obs.shape == (4, 24) and obs.dtype == np.float32
    assert np.all(np.abs(obs) <= 10.0) and np.all(np.isfinite(rewards))  # normalised and clipped
    assert all(e.unwrapped.settings.action_mode == "residual" for e in envs.envs)


def test_cleanrl_envs_report_finished_episodes():
    ns: dict = {}
    exec(compile(cleanrl_block().split("\nenvs = ")[0], str(DOC), "exec"), ns)  # make_env only
    # 1 s episodes (50 steps), so that some end within 100 steps
    envs = gym.vector.SyncVectorEnv([ns["make_env"]("FreeHover-v0", seed=i, action_mode="residual",
                                                    episode_seconds=1.0) for i in range(2)])
    assert isinstance(envs.single_action_space, gym.spaces.Box)
    envs.reset(seed=0)
    lengths = []
    for _ in range(102):
        _, rewards, terminated, truncated, infos = envs.step(np.zeros((2, 3), dtype=np.float32))
        assert np.all(np.abs(rewards) <= 10.0)
        if "episode" in infos:
            lengths += list(infos["episode"]["l"][infos["_episode"]])
    envs.close()
    # zero residual is the paper's controller: it flies every episode to its time limit
    assert lengths == [50] * 4
