"""The registered tasks: each id makes, the wind tasks reset at rest at a target within the tether's
reach with the tether in its static equilibrium, single == batched per seed, both check_envs."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import tmav_gym
from tmav_gym import TASKS, sim, task_id
from tmav_gym.envs import TetheredHoverEnv, TetheredHoverSB3VecEnv
from tmav_gym.physics.params import P_GRAVITY, S_VEL
from tmav_gym.render import element_tension

def static_pull(nodes: np.ndarray, s) -> np.ndarray:
    """The tether's force on the vehicle at rest: the top element's tension along it, plus the weight
    of the half element lumped at the vehicle (N, world)."""
    top = nodes[-1] - nodes[-2]
    pull = -element_tension(nodes, s.p)[-1] * top / np.linalg.norm(top)
    half_element = 0.5 * s.cfg.tether.linear_density * s.cfg.tether.length / (s.n - 1)  # kg
    pull[2] -= half_element * s.p[P_GRAVITY]
    return pull


WIND_TASKS = [t for t in TASKS if "target_range" in TASKS[t]]
SHORT = {"episode_seconds": 0.4}


def test_every_task_is_registered_free_and_tethered(warm):
    assert len(tmav_gym.TASK_IDS) == 2 * len(TASKS)
    for task in TASKS:
        for tethered in (True, False):
            spec = gym.spec(task_id(task, tethered))
            assert spec.entry_point == "tmav_gym.envs.tethered_hover:TetheredHoverEnv"
            assert spec.vector_entry_point == "tmav_gym.envs.vector:TetheredHoverVectorEnv"
            env = gym.make(spec.id)
            assert env.unwrapped.config.tethered is tethered
    # the default ids are as before
    assert gym.spec("TetheredHover-v0").kwargs == {}
    assert gym.spec("FreeHover-v0").kwargs == {"tethered": False}


@pytest.mark.parametrize("task", WIND_TASKS)
def test_wind_tasks_start_at_rest_with_the_static_tether(warm, task):
    env = gym.make(task_id(task, True))
    s = env.unwrapped.settings
    L = s.cfg.tether.length
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        target = info["target"]
        assert np.array_equal(target, env.unwrapped.target)
        assert np.array_equal(info["position"], target)  # no offset
        assert np.array_equal(obs[0:6], np.zeros(6, dtype=np.float32))  # position error, velocity
        assert np.array_equal(info["quaternion"], [1.0, 0.0, 0.0, 0.0])
        state = env.unwrapped.state
        assert np.array_equal(state, sim.initial_state(target, params=s.p, n_nodes=s.n))
        assert not np.any(state[S_VEL:S_VEL + 3])
        nodes = info["tether_nodes"]
        # the load cell reads the static pull (the wind's drag on the top element comes on top;
        # in still air it is exact)
        assert np.linalg.norm(info["tether_force"] - static_pull(nodes, s)) < 0.5
        assert np.linalg.norm(target) < L  # the tether hangs
    still = gym.make(task_id(task, True), wind="none", turbulence=None)
    _, info = still.reset(seed=0)
    assert np.allclose(info["tether_force"], static_pull(info["tether_nodes"], s), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("task", WIND_TASKS)
def test_targets_are_drawn_within_reach(warm, task):
    env = TetheredHoverEnv(**{**TASKS[task], **SHORT})
    lo, hi = TASKS[task]["target_range"]["height"]
    radius = TASKS[task]["target_range"]["radius"]
    targets = np.array([env.reset(seed=seed)[1]["target"] for seed in range(200)])
    assert np.all((targets[:, 2] >= lo) & (targets[:, 2] <= hi))
    aside = np.hypot(targets[:, 0], targets[:, 1])
    assert np.all(aside <= radius) and aside.max() > 0.8 * radius
    assert np.all(np.linalg.norm(targets, axis=1) <= env.config.tether.length)
    assert len(np.unique(targets, axis=0)) == len(targets)
    # the observation's position error is relative to the episode's target
    obs, info = env.reset(seed=3)
    for _ in range(5):
        obs, _, _, _, info = env.step(np.zeros(3))
    assert np.allclose(obs[0:3], info["position"] - info["target"], atol=1e-5)


def test_target_range_is_validated():
    with pytest.raises(ValueError, match="target_range"):
        TetheredHoverEnv(target_range={"height": (8.0, 9.5), "radius": 4.0})  # 10.3 m: beyond the tether
    TetheredHoverEnv(tethered=False, target_range={"height": (8.0, 9.5), "radius": 4.0})  # free: no reach
    for bad in [{"height": (9.0, 8.0), "radius": 1.0}, {"height": (0.2, 1.0), "radius": 1.0},
                {"height": 8.0, "radius": -1.0}, {"height": 8.0}, (8.0, 9.0), {"height": "x", "radius": 1.0},
                {"height": (8.0, float("nan")), "radius": 1.0}]:
        with pytest.raises(ValueError, match="target_range"):
            TetheredHoverEnv(tethered=False, target_range=bad)


@pytest.mark.parametrize("task", list(TASKS))
@pytest.mark.parametrize("tethered", [True, False])
def test_single_equals_batched(warm, task, tethered):
    env_id, N, T, seed = task_id(task, tethered), 3, 19, 40  # T: the 0.4 s episode short of its end (SB3 resets at once)
    venv = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **SHORT)
    sb3 = TetheredHoverSB3VecEnv(num_envs=N, **{**gym.spec(env_id).kwargs, **SHORT})
    singles = [gym.make(env_id, **SHORT) for _ in range(N)]
    obs, info = venv.reset(seed=seed)
    sb3.seed(seed)
    obs3 = sb3.reset()
    assert np.array_equal(obs, obs3) and np.array_equal(venv.unwrapped.targets, sb3.targets)
    for i, e in enumerate(singles):
        o, inf = e.reset(seed=seed + i)
        assert np.array_equal(obs[i], o) and np.array_equal(info["target"][i], inf["target"])
    acts = np.random.default_rng(0).uniform(-0.3, 0.3, size=(T, N, 3))
    for k in range(T):
        obs, rew, _, _, info = venv.step(acts[k])
        obs3, rew3, _, _ = sb3.step(acts[k])
        assert np.array_equal(obs, obs3)
        for i, e in enumerate(singles):
            o, r, _, _, inf = e.step(acts[k, i])
            assert np.array_equal(obs[i], o) and rew[i] == r, (k, i)
            assert np.array_equal(info["target"][i], inf["target"])


@pytest.mark.parametrize("env_id", tmav_gym.TASK_IDS)
def test_check_envs(warm, env_id, tmp_path, monkeypatch):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    from tmav_gym.render import RERUN_SAVE

    monkeypatch.setenv(RERUN_SAVE, str(tmp_path / "human.rrd"))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        check_env(gym.make(env_id).unwrapped)
        sb3_check_env(gym.make(env_id).unwrapped, warn=True)
    assert not w, [str(x.message) for x in w]
