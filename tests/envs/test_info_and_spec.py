"""What Gymnasium / SB3 clients read besides observations: info keys, the spec, the baseline on
vectors of envs, and the oldest Gymnasium the package declares."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from tmav_gym.envs import BaselinePolicy, TetheredHoverVectorEnv

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("env_id", ["TetheredHover-v0", "FreeHover-v0"])
def test_the_single_and_the_vector_env_give_the_same_info_keys(warm, env_id):
    env = gym.make(env_id)
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    _, info = env.reset(seed=0)
    _, vinfo = venv.reset(seed=0)
    assert set(info) == {k for k in vinfo if not k.startswith("_")}
    _, _, _, _, info = env.step(np.zeros(3))
    _, _, _, _, vinfo = venv.step(np.zeros((3, 3)))
    assert set(info) == {k for k in vinfo if not k.startswith("_")}
    assert {"action", "target", "episode_rms_error"} <= set(vinfo)
    n = 9 if env_id == "TetheredHover-v0" else 0
    assert info["tether_nodes"].shape == (n, 3)
    assert vinfo["tether_nodes"].shape == (3, n, 3)
    np.testing.assert_array_equal(vinfo["target"][0], info["target"])


def test_tether_nodes_stack_over_a_free_flight_episode(warm):
    env = gym.make("FreeHover-v0", episode_seconds=0.1)
    _, info = env.reset(seed=0)
    nodes = [info["tether_nodes"]]
    for _ in range(5):
        nodes.append(env.step(np.zeros(3))[4]["tether_nodes"])
    assert np.stack(nodes).shape == (6, 0, 3)


def test_the_spec_names_the_episode_length(warm):
    assert gym.make("TetheredHover-v0").spec.max_episode_steps == 500
    longer = gym.make("TetheredHover-v0", episode_seconds=20.0)
    assert longer.spec.max_episode_steps == 1000
    # no TimeLimit of a fixed count is added: the longer episode runs to its own end
    assert "TimeLimit" not in repr(longer)
    assert gym.make("TetheredHover-v0", ctrl_dt=0.04).spec.max_episode_steps == 250


def test_a_time_limit_cut_still_reports_the_episode_rms(warm):
    env = gym.make("TetheredHover-v0", max_episode_steps=7)
    obs, _ = env.reset(seed=3)
    err2 = []
    for k in range(7):
        obs, _, terminated, truncated, info = env.step(np.zeros(3))
        err2.append(info["rms_error"] ** 2)
    assert truncated and not terminated
    assert info["episode_length"] == 7
    assert math.isclose(info["episode_rms_error"], math.sqrt(np.mean(err2)), rel_tol=1e-12)


def test_baseline_policy_on_vectors_of_single_envs(warm):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    vec = make_vec_env("TetheredHover-v0", n_envs=2, seed=5)
    obs = vec.reset()
    for wrapped in (vec, VecNormalize(vec)):
        actions, _ = BaselinePolicy(wrapped).predict(obs)
        assert actions.shape == (2, 3)
        expected = np.stack([e.unwrapped.baseline_action() for e in vec.envs])
        np.testing.assert_array_equal(actions, expected)
    sync = gym.make_vec("TetheredHover-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = sync.reset(seed=5)
    actions, _ = BaselinePolicy(sync).predict(obs)
    assert actions.shape == (2, 3)
    # the batched env with the same seeds gives the same controller actions
    native = TetheredHoverVectorEnv(num_envs=2)
    native.reset(seed=5)
    np.testing.assert_array_equal(actions, BaselinePolicy(native).predict(obs)[0])


def test_the_declared_gymnasium_floor_runs_the_envs(tmp_path, warm):
    """Install the oldest gymnasium that pyproject admits beside the package and run the envs on it
    (1.0 lacks AutoresetMode, which the vector env declares)."""
    floor = re.search(r'"gymnasium>=([0-9.]+)"', (ROOT / "pyproject.toml").read_text()).group(1)
    target = tmp_path / "gymnasium-floor"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
                    f"gymnasium=={floor}"], check=True, capture_output=True, timeout=300)
    script = f"""
import sys
sys.path.insert(0, {str(target)!r})
import gymnasium as gym
assert gym.__version__.startswith({floor!r}), gym.__version__
import numpy as np
import tmav_gym
from gymnasium.utils.env_checker import check_env
env = gym.make("TetheredHover-v0")
check_env(env.unwrapped, skip_render_check=True)
env.reset(seed=0)
env.step(np.zeros(3))
venv = gym.make_vec("TetheredHover-v0", num_envs=2, vectorization_mode="vector_entry_point")
venv.reset(seed=0)
for _ in range(3):
    venv.step(np.zeros((2, 3)))
print("ok", gym.__version__)
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().startswith(f"ok {floor}")
