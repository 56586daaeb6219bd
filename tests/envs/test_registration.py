"""Registration: ``import tmav_gym`` registers the ids; module-prefixed ids import the package."""

import subprocess
import sys
import warnings

import gymnasium as gym

import tmav_gym


def test_ids_registered():
    for env_id in tmav_gym.ENV_IDS:
        spec = gym.spec(env_id)
        assert spec.entry_point == "tmav_gym.envs.tethered_hover:TetheredHoverEnv"
        assert spec.vector_entry_point == "tmav_gym.envs.vector:TetheredHoverVectorEnv"
    assert gym.spec("FreeHover-v0").kwargs == {"tethered": False}


def test_register_envs_idempotent():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        tmav_gym.register_envs()
        tmav_gym.register_envs()
    assert not w, [str(x.message) for x in w]


def test_entry_point_declared():
    from importlib.metadata import entry_points

    eps = [ep for ep in entry_points(group="gymnasium.envs") if ep.name == "tmav_gym"]
    assert eps and eps[0].value == "tmav_gym:register_envs"
    eps[0].load()()  # callable and idempotent


def test_make_both_ways(warm):
    env = gym.make("TetheredHover-v0")
    assert env.unwrapped.config.tethered
    env2 = gym.make("tmav_gym:FreeHover-v0")
    assert not env2.unwrapped.config.tethered


def test_module_prefixed_id_without_import():
    code = (
        "import sys, gymnasium\n"
        "assert 'tmav_gym' not in sys.modules\n"
        "env = gymnasium.make('tmav_gym:TetheredHover-v0', wind='paper-3')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(24,)"


def test_make_vec_entry_point(warm):
    from gymnasium.vector import AutoresetMode

    from tmav_gym.envs import TetheredHoverVectorEnv

    venv = gym.make_vec("TetheredHover-v0", num_envs=3, vectorization_mode="vector_entry_point", wind="none")
    assert isinstance(venv, TetheredHoverVectorEnv)
    assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, 24)
    # the default mode picks the vector entry point too
    assert isinstance(gym.make_vec("FreeHover-v0", num_envs=2), TetheredHoverVectorEnv)
