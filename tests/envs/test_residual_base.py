"""``residual_base="paper+I+FF"`` (and ``"paper+I+FF+DOB"``): the residual on paper+I+FF's command computed
inside the env, per env, reset with the episode; both check_envs; a bad value refused in one line naming
the choices."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

from tmav_gym import TASKS, task_id
from tmav_gym.envs import TetheredHoverEnv, TetheredHoverSB3VecEnv, TetheredHoverVectorEnv
from tmav_gym.envs.baseline import ObservedIntegralFeedforward

IFF = {"action_mode": "residual", "residual_base": "paper+I+FF"}
SHORT = {**TASKS["wind_rejection"], "episode_seconds": 1.0}


def direct_iff_episode(seed, disturbance_tau=None, **kwargs):
    """Reference: paper+I+FF (with the disturbance observer: paper+I+FF+DOB) from the observation,
    played in direct mode (as tmav evaluate's baseline)."""
    env = TetheredHoverEnv(**{**SHORT, **kwargs})
    ctrl = ObservedIntegralFeedforward(env.settings, 1, disturbance_tau=disturbance_tau)
    obs, _ = env.reset(seed=seed)
    positions = []
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(ctrl.actions(obs[None])[0])
        positions.append(info["position"])
        done = term or trunc
    return np.array(positions), info


def test_bad_residual_base_is_refused_in_one_line():
    with pytest.raises(ValueError) as exc:
        gym.make("TetheredHover-v0", action_mode="residual", residual_base="pid")
    msg = str(exc.value)
    assert "\n" not in msg and "residual_base" in msg and "'paper'" in msg and "'paper+I+FF'" in msg
    with pytest.raises(ValueError, match="residual_base"):
        gym.make("TetheredHover-v0", residual_base="paper+I+FF")  # direct mode has no base


def test_default_base_is_the_papers(warm):
    a = TetheredHoverEnv(action_mode="residual")
    b = TetheredHoverEnv(action_mode="residual", residual_base="paper")
    assert a.settings.residual_base == "paper" and not a.settings.base_in_python
    rng = np.random.default_rng(0)
    a.reset(seed=3), b.reset(seed=3)
    for _ in range(5):
        act = rng.uniform(-1, 1, 3)
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        assert np.array_equal(oa, ob) and ra == rb


@pytest.mark.parametrize("sensor_noise", [None, True])
def test_zero_residual_is_paper_iff_single_and_batched(warm, sensor_noise):
    seeds = [11, 12, 13]
    refs = [direct_iff_episode(s, sensor_noise=sensor_noise) for s in seeds]
    env = TetheredHoverEnv(**SHORT, **IFF, sensor_noise=sensor_noise)
    for seed, (pos, info) in zip(seeds, refs):
        env.reset(seed=seed)
        done = False
        k = 0
        while not done:
            obs, r, term, trunc, inf = env.step(np.zeros(3))
            assert np.array_equal(inf["position"], pos[k])
            assert np.array_equal(obs[21:24], np.zeros(3)) and inf["reward_action_rate"] == 0.0
            k += 1
            done = term or trunc
        assert inf["episode_rms_error"] == info["episode_rms_error"]
    # SB3 VecEnv: each env resets its own integrator and filter when it finishes (twice here)
    vec = TetheredHoverSB3VecEnv(num_envs=len(seeds), **SHORT, **IFF, sensor_noise=sensor_noise)
    vec.seed(seeds[0])
    vec.reset()
    for episode in range(2):
        rms = np.full(len(seeds), np.nan)
        while np.isnan(rms).any():
            _, _, dones, infos = vec.step(np.zeros((len(seeds), 3)))
            for i in np.flatnonzero(dones):
                rms[i] = infos[i]["episode_rms_error"]
        if episode == 0:
            assert np.array_equal(rms, [info["episode_rms_error"] for _, info in refs])
    # Gymnasium VectorEnv
    venv = TetheredHoverVectorEnv(num_envs=len(seeds), **SHORT, **IFF, sensor_noise=sensor_noise)
    venv.reset(seed=seeds[0])
    for _ in range(venv.max_steps):
        _, _, _, _, inf = venv.step(np.zeros((len(seeds), 3)))
    assert np.array_equal(inf["episode_rms_error"], [info["episode_rms_error"] for _, info in refs])


def test_residual_adds_to_the_base_and_is_what_the_observation_reads(warm):
    env = TetheredHoverEnv(**SHORT, **IFF, residual_scale=2.0, action_rate_weight=0.5)
    obs, _ = env.reset(seed=5)
    a = np.array([0.3, -2.0, 0.1])  # clipped to [-1, 1]
    clipped = np.clip(a, -1, 1)
    base = ObservedIntegralFeedforward(env.settings, 1).thrust(obs[None])[0]
    assert np.allclose(env.unwrapped.action_to_thrust(a), base + 2.0 * clipped)
    obs, _, _, _, info = env.step(a)
    assert np.array_equal(info["action"], clipped)
    assert np.array_equal(obs[21:24], clipped.astype(np.float32))
    assert info["reward_action_rate"] == pytest.approx(-0.5 * np.sum(clipped ** 2))
    # the integrator state travels with a pickled env
    clone = pickle.loads(pickle.dumps(env))
    a2 = np.array([0.1, 0.2, -0.3])
    assert np.array_equal(env.step(a2)[0], clone.step(a2)[0])
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan, 0.0, 0.0]))


def test_observe_integral_appends_the_bases_integrator(warm):
    with pytest.raises(ValueError, match="observe_integral"):
        TetheredHoverEnv(action_mode="residual", observe_integral=True)  # the paper's base has none
    env = TetheredHoverEnv(**SHORT, **IFF, observe_integral=True)
    assert env.observation_space.shape == (27,) and env.obs_names[-1].startswith("paper+I+FF integral")
    obs, _ = env.reset(seed=2)
    assert np.array_equal(obs[-3:], np.zeros(3, dtype=np.float32))
    for _ in range(20):
        obs, *_ = env.step(np.zeros(3))
    assert np.array_equal(obs[-3:], env._base.thrust_law.ctrl.z[0].astype(np.float32)) and np.any(obs[-3:])
    # same trajectory as without it; the batched envs give the same rows
    ref = TetheredHoverEnv(**SHORT, **IFF)
    ref.reset(seed=2)
    for _ in range(20):
        ref_obs, *_ = ref.step(np.zeros(3))
    assert np.array_equal(obs[:24], ref_obs)
    vec = TetheredHoverSB3VecEnv(num_envs=2, **SHORT, **IFF, observe_integral=True)
    vec.seed(2)
    assert vec.reset().shape == (2, 27)
    for _ in range(20):
        vobs, *_ = vec.step(np.zeros((2, 3)))
    assert np.array_equal(vobs[0], obs)


@pytest.mark.parametrize("env_id", ["TetheredHover-v0", task_id("wind_rejection", True), task_id("turbulence", False)])
def test_check_envs(warm, env_id, tmp_path, monkeypatch):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    from tmav_gym.render import RERUN_SAVE

    monkeypatch.setenv(RERUN_SAVE, str(tmp_path / "human.rrd"))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        check_env(gym.make(env_id, **IFF).unwrapped)
        sb3_check_env(gym.make(env_id, **IFF).unwrapped, warn=True)
        check_env(gym.make(env_id, **IFF, observe_integral=True).unwrapped)
        sb3_check_env(gym.make(env_id, **IFF, observe_integral=True).unwrapped, warn=True)
        check_env(gym.make(env_id, action_mode="residual", residual_base="paper+I+FF+DOB").unwrapped)
        sb3_check_env(gym.make(env_id, action_mode="residual", residual_base="paper+I+FF+DOB").unwrapped, warn=True)
    assert not w, [str(x.message) for x in w]


def test_zero_residual_on_the_observer_base_is_paper_iff_dob(warm):
    """``residual_base="paper+I+FF+DOB"``: a zero action flies paper+I+FF+DOB, single and batched; the
    observer is told the command flown (base + residual), so it does not take the residual's push
    for a disturbance to cancel."""
    from tmav_gym.control.disturbance import DEFAULT_TAU
    from tmav_gym.control.saturated import saturate_thrust_vector

    dob = {"action_mode": "residual", "residual_base": "paper+I+FF+DOB"}
    seeds = [21, 22]
    refs = [direct_iff_episode(s, disturbance_tau=DEFAULT_TAU) for s in seeds]
    plain = direct_iff_episode(seeds[0])
    assert not np.array_equal(refs[0][0], plain[0])  # the observer acts
    vec = TetheredHoverSB3VecEnv(num_envs=len(seeds), **SHORT, **dob)
    vec.seed(seeds[0])
    vec.reset()
    rms = np.full(len(seeds), np.nan)
    while np.isnan(rms).any():
        _, _, dones, infos = vec.step(np.zeros((len(seeds), 3)))
        for i in np.flatnonzero(dones & np.isnan(rms)):
            rms[i] = infos[i]["episode_rms_error"]
    assert np.array_equal(rms, [info["episode_rms_error"] for _, info in refs])
    env = TetheredHoverEnv(**SHORT, **dob)
    env.reset(seed=seeds[0])
    a = np.array([0.5, 0.0, 0.0])
    _, _, _, _, info = env.step(a)
    flown = saturate_thrust_vector(info["thrust_vector"], env.settings.c)
    assert env._base.thrust_law.observer.thrust[0] == pytest.approx(np.linalg.norm(flown), rel=1e-12)
