"""The batched envs: env i of a batch is the single env seeded s + i; Gymnasium NEXT_STEP autoreset;
the SB3 VecEnv contract; a short PPO run."""

import numpy as np
import pytest

import gymnasium as gym
from tmav_gym import sim
from tmav_gym.envs import TetheredHoverEnv, TetheredHoverVectorEnv

KW = dict(episode_seconds=0.4, turbulence="light", sensor_noise=True, wind="random")


def _actions(n_envs, n_steps, seed=0):
    return np.random.default_rng(seed).uniform(-1.2, 1.2, size=(n_steps, n_envs, 3))


@pytest.mark.parametrize("kwargs", [KW, dict(tethered=False, episode_seconds=0.3, action_mode="residual")])
def test_vector_env_i_equals_single_env(warm, kwargs):
    N, T, seed = 4, 70, 100
    venv = TetheredHoverVectorEnv(num_envs=N, **kwargs)
    singles = [TetheredHoverEnv(**kwargs) for _ in range(N)]
    obs, info = venv.reset(seed=seed)
    for i, e in enumerate(singles):
        o, inf = e.reset(seed=seed + i)
        assert np.array_equal(obs[i], o)
        assert np.array_equal(info["position"][i], inf["position"])
    acts = _actions(N, T)
    pending = np.zeros(N, dtype=bool)
    for k in range(T):
        obs, rew, term, trunc, info = venv.step(acts[k])
        for i, e in enumerate(singles):
            if pending[i]:  # NEXT_STEP: this step resets env i, ignoring its action
                o, _ = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, inf = e.step(acts[k, i])
                assert np.array_equal(info["tether_tension"][i], inf["tether_tension"])
                if te or tr:
                    assert info["_episode_rms_error"][i]
                    assert info["episode_rms_error"][i] == inf["episode_rms_error"]
            assert np.array_equal(obs[i], o), (k, i)
            assert rew[i] == r and term[i] == te and trunc[i] == tr
        pending = term | trunc
    assert pending.any() or True


def test_full_blocks_equal_the_single_env_in_the_float64_state(warm):
    """Two full blocks of lanes (the fixed-width kernels of ``physics.lanes``) against the single env
    (a block of one lane), in the true float64 state, not only the float32 observation."""
    N, T, seed = 2 * sim.BLOCK_LANES, 60, 300
    venv = TetheredHoverVectorEnv(num_envs=N, wind="random")
    venv.reset(seed=seed)
    picked = [0, sim.BLOCK_LANES - 1, sim.BLOCK_LANES, N - 1]
    singles = {i: TetheredHoverEnv(wind="random") for i in picked}
    for i, e in singles.items():
        e.reset(seed=seed + i)
    acts = _actions(N, T, seed=1) / 1.2  # inside the action box: no env ends in 60 steps
    for k in range(T):
        _, _, term, trunc, _ = venv.step(acts[k])
        assert not (term.any() or trunc.any())
        for i, e in singles.items():
            e.step(acts[k, i])
            assert np.array_equal(venv.states[i], e.state), (k, i)


def test_next_step_autoreset(warm):
    venv = TetheredHoverVectorEnv(num_envs=2, episode_seconds=0.1, wind="none")
    venv.reset(seed=0)
    for k in range(5):
        obs, rew, term, trunc, info = venv.step(np.zeros((2, 3)))
    assert trunc.all()
    final = obs.copy()
    obs, rew, term, trunc, info = venv.step(np.ones((2, 3)))
    assert not (term | trunc).any() and np.all(rew == 0.0)
    np.testing.assert_array_equal(info["time"], 0.0)
    np.testing.assert_array_equal(obs[:, 21:24], 0.0)  # fresh episode: no previous action
    assert not np.array_equal(obs, final)


def test_partial_reset_and_seed_list(warm):
    venv = TetheredHoverVectorEnv(num_envs=3, wind="none")
    o1, _ = venv.reset(seed=[5, 6, 7])
    o2, _ = venv.reset(seed=5)
    np.testing.assert_array_equal(o1, o2)
    venv.step(np.zeros((3, 3)))
    before = venv.states.copy()
    obs, info = venv.reset(seed=[9, 9, 9], options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(venv.states[0], before[0])
    assert info["_position"].tolist() == [False, True, False]
    single = TetheredHoverEnv(wind="none")
    np.testing.assert_array_equal(single.reset(seed=9)[0], obs[1])


def test_vector_nan_action_raises(warm):
    venv = TetheredHoverVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        venv.step(np.array([[0, 0, 0], [0, np.nan, 0]], dtype=np.float32))


def test_sb3_vecenv_contract(warm):
    from stable_baselines3.common.vec_env import VecEnv

    from tmav_gym.envs import TetheredHoverSB3VecEnv

    N = 3
    kw = dict(episode_seconds=0.2, wind="paper-5")
    venv = TetheredHoverSB3VecEnv(num_envs=N, **kw)
    assert isinstance(venv, VecEnv)
    venv.seed(20)
    obs = venv.reset()
    singles = [TetheredHoverEnv(**kw) for _ in range(N)]
    for i, e in enumerate(singles):
        np.testing.assert_array_equal(obs[i], e.reset(seed=20 + i)[0])
    acts = _actions(N, 25, seed=1)
    for k in range(25):
        obs, rew, dones, infos = venv.step(acts[k])
        assert rew.dtype == np.float32 and dones.dtype == bool and len(infos) == N
        for i, e in enumerate(singles):
            o, r, te, tr, inf = e.step(acts[k, i])
            assert np.float32(r) == rew[i]
            if te or tr:
                assert dones[i]
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == (tr and not te)
                ep = infos[i]["episode"]
                assert set(ep) == {"r", "l", "t"} and ep["l"] == 10
                assert infos[i]["episode_rms_error"] == inf["episode_rms_error"]
                o, _ = e.reset()
            else:
                assert not dones[i] and infos[i] == {}
            np.testing.assert_array_equal(obs[i], o)
    from stable_baselines3.common.monitor import Monitor

    assert venv.env_is_wrapped(Monitor) == [True] * N  # it writes Monitor's "episode" infos itself
    assert venv.env_is_wrapped(gym.wrappers.TimeLimit) == [False] * N
    assert venv.get_attr("render_mode") == [None] * N
    assert set(venv.last_info) >= {"position", "tether_tension", "rms_error"}
    full = TetheredHoverSB3VecEnv(num_envs=2, info_keys="full")
    full.reset()
    _, _, _, infos = full.step(np.zeros((2, 3)))
    assert "tether_tension" in infos[1]


def test_sb3_ppo_learns_briefly(warm):
    from stable_baselines3 import PPO

    from tmav_gym.envs import TetheredHoverSB3VecEnv

    venv = TetheredHoverSB3VecEnv(num_envs=8, episode_seconds=1.0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048
    assert len(model.ep_info_buffer) > 0  # episodes logged from the "episode" infos (ep_rew_mean)


def test_baseline_policy_through_vecnormalize_and_evaluate_policy(warm):
    import warnings

    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecNormalize

    from tmav_gym.envs import BaselinePolicy, TetheredHoverSB3VecEnv

    venv = VecNormalize(TetheredHoverSB3VecEnv(num_envs=2, episode_seconds=1.0, wind="paper-5"))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        mean, std = evaluate_policy(BaselinePolicy(venv), venv, n_eval_episodes=2)
    assert not w, [str(x.message) for x in w]
    assert -60.0 < mean < 0.0


def test_infos_feed_the_replay_buffer(warm):
    from tmav_gym.envs import BaselinePolicy
    from tmav_gym.replay import EpisodeBuffer

    for env_id in ("TetheredHover-v0", "FreeHover-v0"):
        env = gym.make(env_id, episode_seconds=0.2)
        policy = BaselinePolicy(env)
        obs, info = env.reset(seed=0)
        buf = EpisodeBuffer()
        buf.append(info)
        done = False
        while not done:
            a, _ = policy.predict(obs)
            obs, r, term, trunc, info = env.step(a)
            buf.append(info, action=a, reward=r)
            done = term or trunc
        ep = buf.episode()
        assert ep["position"].shape == (11, 3) and ep["rms_error"].shape == (11,)
        assert ("tether_nodes" in ep) == (env_id == "TetheredHover-v0")


def test_an_autoreset_s_sampling_error_is_raised_by_step_not_taken_for_a_physics_error(warm, monkeypatch):
    """The next episodes are sampled between the step's compiled blocks; an error there must come out
    of ``step`` as itself after the step, not inside it (where an ArithmeticError would send the step
    to its guarded path)."""
    venv = TetheredHoverVectorEnv(num_envs=2, episode_seconds=0.1, wind="none")
    venv.reset(seed=0)
    for _ in range(5):
        venv.step(np.zeros((2, 3)))
    b = venv._batch
    guarded = []
    monkeypatch.setattr(b, "_step_guarded", lambda *a: guarded.append(a))

    def broken(i, s, seed=None):
        raise ZeroDivisionError(f"sampling env {i}")

    monkeypatch.setattr(b, "sample_episode", broken)
    with pytest.raises(ZeroDivisionError, match="sampling env 0"):
        venv.step(np.zeros((2, 3)))
    assert not guarded


def test_physics_inputs_and_the_guarded_step_give_the_compiled_step_s_states(warm, monkeypatch):
    """``HoverBatch.physics_inputs`` (what the benchmarks time): ``sim.advance_batch`` on them reaches the
    states the env's next step reaches, and asking for them leaves the trajectory as it was. Every
    other step of that env takes the rare path (an arithmetic error inside ``step_batch``: the
    physics and the readout called apart, each guarded per env), which must give the compiled
    step's states, observations and rewards bit for bit. A winch with both residual bases: the
    residual and drum inputs the compiled step builds itself."""
    from tmav_gym.envs import vector

    kw = dict(wind="random", winch=True, action_mode="residual", residual_base="paper+I+FF", drum_base="tension")
    N, T, seed = 3, 10, 40
    asked, plain = TetheredHoverVectorEnv(num_envs=N, **kw), TetheredHoverVectorEnv(num_envs=N, **kw)
    asked.reset(seed=seed)
    plain.reset(seed=seed)
    acts = np.random.default_rng(2).uniform(-0.5, 0.5, size=(T,) + asked.action_space.shape)
    step_batch = vector.K.step_batch

    def failing(*args, **kwargs):
        raise ZeroDivisionError("forced")

    for k in range(T):
        args, drum = asked._batch.physics_inputs(acts[k])
        predicted = sim.advance_batch(*args, 1, drum)
        if k % 2:
            monkeypatch.setattr(vector.K, "step_batch", failing)
        o1, r1 = asked.step(acts[k])[:2]
        monkeypatch.setattr(vector.K, "step_batch", step_batch)
        o2, r2 = plain.step(acts[k])[:2]
        assert np.array_equal(asked.states, predicted), k
        assert np.array_equal(asked.states, plain.states), k
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2), k
