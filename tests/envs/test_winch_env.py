"""The env with a ground winch (``winch=True``): spaces, both env checkers, env i of a batch is the
single env, the drum action and its readings, the residual drum on the length law, the winch tasks,
and the envs without a winch unchanged."""

import numpy as np
import pytest

import gymnasium as gym
import tmav_gym
from tmav_gym.envs import TetheredHoverEnv, TetheredHoverVectorEnv

WINCH_KEYS = ("paid_out_length", "paid_out_rate", "drum_command", "drum_tension")
KW = dict(winch=True, episode_seconds=0.5, wind="random", turbulence="light", sensor_noise=True)


@pytest.fixture(scope="module")
def winch_env():
    env = TetheredHoverEnv(**KW)
    env.reset(seed=0)
    env.step(np.zeros(4))
    return env


def test_spaces_and_observation_names(winch_env):
    env = winch_env
    assert env.action_space.shape == (4,)
    names = env.obs_names
    assert names[names.index("previous action 2") + 1:][:4] == [
        "paid-out length (m)", "pay-out rate (m/s)", "drum load cell (N)", "previous drum action"]
    assert env.observation_space.shape == (len(names),)
    plain = TetheredHoverEnv()
    assert plain.action_space.shape == (3,)
    assert not any("drum" in n or "paid-out" in n for n in plain.obs_names)


def test_both_env_checkers_pass(winch_env):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(TetheredHoverEnv(**KW), skip_render_check=True)
    sb3_check_env(TetheredHoverEnv(winch=True, action_mode="residual", residual_base="paper+I+FF"))


def test_info_keys_only_with_a_winch(winch_env):
    _, info = TetheredHoverEnv(winch=True).reset(seed=1)
    assert all(k in info for k in WINCH_KEYS)
    assert info["drum_tension"] == info["anchor_tension"] and info["drum_command"] == 0.0
    _, info = TetheredHoverEnv().reset(seed=1)
    assert not any(k in info for k in WINCH_KEYS)


def test_drum_action_pays_out_and_reels_in(winch_env):
    """Direct mode: the drum entry times speed_max is the drum's speed command; the paid-out length
    follows it (observed and in info), within the drum's limits."""
    env = TetheredHoverEnv(winch=True, wind="none", start_position_noise=0.0, start_velocity_noise=0.0)
    env.reset(seed=2)
    hover = env.baseline_action()
    assert hover.shape == (4,) and hover[3] == 0.0
    speed_max = env.config.winch.speed_max
    lengths = []
    for k in range(100):
        a = env.baseline_action()
        a[3] = 0.25 if k < 50 else -0.25
        obs, _, term, _, info = env.step(a)
        assert not term
        assert info["drum_command"] == pytest.approx(a[3] * speed_max)
        assert obs[env.obs_names.index("paid-out length (m)")] == pytest.approx(info["paid_out_length"], rel=1e-6)
        lengths.append(info["paid_out_length"])
    top = int(np.argmax(lengths))
    assert 45 <= top <= 60  # out while the command is positive, in after it turns
    assert lengths[top] - lengths[0] > 0.3 and lengths[top] - lengths[-1] > 0.3


def test_residual_drum_follows_the_length_law(winch_env):
    """Residual mode, zero action: from the ground (3 m paid out) the drum pays out as the vehicle
    climbs beyond the fixed tether's reach, and keeps the paid-out length at the vehicle's distance
    plus slack_margin."""
    env = TetheredHoverEnv(winch=True, action_mode="residual", wind="none", target=(0.0, 0.0, 16.0), start="takeoff",
                           episode_seconds=15.0)
    _, info = env.reset(seed=3)
    assert info["paid_out_length"] == env.config.winch.length_min
    for _ in range(750):
        _, _, term, _, info = env.step(np.zeros(4))
        assert not term
    distance = np.linalg.norm(info["position"])
    assert distance > 15.0
    assert info["paid_out_length"] == pytest.approx(distance + env.settings.kwargs["slack_margin"], abs=0.1)


def test_vector_env_i_equals_single_env(winch_env):
    N, T, seed = 3, 40, 50
    venv = TetheredHoverVectorEnv(num_envs=N, **KW)
    singles = [TetheredHoverEnv(**KW) for _ in range(N)]
    obs, _ = venv.reset(seed=seed)
    for i, e in enumerate(singles):
        assert np.array_equal(obs[i], e.reset(seed=seed + i)[0])
    acts = np.random.default_rng(0).uniform(-1.0, 1.0, size=(T, N, 4))
    pending = np.zeros(N, dtype=bool)
    for k in range(T):
        obs, rew, term, trunc, info = venv.step(acts[k])
        for i, e in enumerate(singles):
            if pending[i]:
                o, _ = e.reset()
            else:
                o, r, te, tr, inf = e.step(acts[k, i])
                assert rew[i] == r and term[i] == te and trunc[i] == tr
                for key in WINCH_KEYS:
                    assert info[key][i] == inf[key], key
            assert np.array_equal(obs[i], o), (k, i)
        pending = term | trunc


def test_winch_tasks_are_registered_tethered_only():
    assert set(tmav_gym.WINCH_TASK_IDS) <= set(gym.registry)
    for env_id in tmav_gym.WINCH_TASK_IDS:
        env = gym.make(env_id)
        assert env.action_space.shape == (4,)
        assert env.unwrapped.settings.winch and env.unwrapped.config.tethered
    with pytest.raises(Exception, match="winch"):
        gym.make("TetheredWinchReach-v0", tethered=False)
    # the reach task's targets are beyond the fixed tether's 10 m and within the winch's 30 m
    env = gym.make("TetheredWinchReach-v0")
    far = [np.linalg.norm(env.reset(seed=s)[1]["target"]) for s in range(20)]
    assert min(far) > 10.0 and max(far) <= env.unwrapped.config.winch.length_max


def test_a_config_with_a_winch_needs_the_keyword():
    with pytest.raises(Exception, match="winch"):
        TetheredHoverEnv(config={"winch": {"enabled": True}})
    TetheredHoverEnv(config={"winch": {"enabled": True}}, winch=True)


def test_residual_drum_on_the_tension_law():
    """``drum_base="tension"``: the drum command is the tension law on the last observation plus
    drum_residual_scale * a[3]; the observation's previous drum action is the residual's; both
    checkers pass; the keyword is refused without its base."""
    import copy

    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    from tmav_gym.control.winch import distance_from_obs

    kw = dict(winch=True, action_mode="residual", residual_base="paper+I+FF", drum_base="tension",
              drum_residual_scale=0.5, wind="none", start_position_noise=0.0, start_velocity_noise=0.0)
    env = TetheredHoverEnv(**kw)
    obs, _ = env.reset(seed=4)
    s, names = env.settings, env.obs_names
    i_prev = names.index("previous drum action")
    for k in range(30):
        a = np.array([0.0, 0.0, 0.0, 0.4 if k % 10 < 5 else -0.4])
        law = copy.deepcopy(env._base.tension_law)
        o = obs[None].astype(np.float64)
        _, rate = distance_from_obs(o, env._target[None], names.index("position error x (m)"),
                                    names.index("velocity x (m/s)"))
        expected = law.speed(o[:, names.index("drum load cell (N)")], rate)[0] + 0.5 * a[3]
        obs, _, term, _, info = env.step(a)
        assert not term
        assert info["drum_command"] == pytest.approx(float(np.clip(expected, -2.0, 2.0)), rel=1e-12, abs=1e-12)
        assert obs[i_prev] == np.float32(a[3])
    check_env(TetheredHoverEnv(**kw), skip_render_check=True)
    sb3_check_env(TetheredHoverEnv(**kw))
    for bad in (dict(winch=True, action_mode="residual", drum_base="tension"),
                dict(action_mode="residual", residual_base="paper+I+FF", drum_base="tension"),
                dict(winch=True, drum_base="tension")):
        with pytest.raises(Exception, match="drum_base"):
            TetheredHoverEnv(**bad)
