"""Training smoke run, evaluation determinism, and the layout-mismatch error."""

import json

import numpy as np
import pytest

from agents.evaluate import evaluate, run_episodes, summarise
from agents.policy import IntegralFeedforwardPolicy, PaperPolicy, PPOPolicy, load_policy
from agents.train_ppo import load_train_config, train


@pytest.fixture(scope="module")
def smoke_policy(train_tiny):
    return train_tiny("smoke", run="eval_every = 1024\neval_episodes = 4\ncheckpoint_every = 1024\n",
                      timesteps=2048)


def test_training_saves_a_loadable_policy(smoke_policy):
    for f in ("model.zip", "vecnormalize.pkl", "record.json", "config.toml", "learning_curve.png"):
        assert (smoke_policy / f).exists(), f
    assert list((smoke_policy / "checkpoints").glob("ppo_*_steps.zip"))
    rec = json.loads((smoke_policy / "record.json").read_text())
    assert rec["timesteps"] >= 2048 and rec["action_mode"] == "residual" and rec["tethered"] is True
    assert len(rec["evaluations"]) >= 2
    rms, failed = run_episodes(PPOPolicy(smoke_policy), "tethered", "paper-5", 123, 3)
    assert rms.shape == (3,) and np.all(np.isfinite(rms)) and np.all(rms > 0)


def test_resume_from_a_checkpoint(smoke_policy, tmp_path):
    ckpt = sorted((smoke_policy / "checkpoints").glob("ppo_*_steps.zip"))[-1]
    done = int(ckpt.stem.split("_")[1])
    # --timesteps is the total the model should have at the end
    out = train(str(smoke_policy / "config.toml"), out=str(tmp_path / "resumed"), timesteps=done + 1024,
                resume=str(ckpt), progress_bar=False)
    rec = json.loads((out / "record.json").read_text())
    assert rec["timesteps"] >= done + 1024


def test_evaluation_is_deterministic():
    a = evaluate(["paper", "paper+I+FF"], ("tethered",), paper_episodes=2, random_episodes=3)
    b = evaluate(["paper", "paper+I+FF"], ("tethered",), paper_episodes=2, random_episodes=3)
    assert a == b
    hover = [r for r in a if r["task"] == "hover"]  # the default episodes: paper cases and random winds
    assert {r["wind_set"] for r in hover} == {"paper", "random"}
    for r in a:
        assert set(r) >= {"policy", "config", "wind_set", "wind_amplitude", "rms_mean", "rms_ci95", "rms_p90", "failure_rate"}


def test_summary_statistics():
    s = summarise(np.array([1.0, 2.0, 3.0, 4.0]), np.array([False, True, False, False]))
    assert s["rms_mean"] == 2.5
    assert s["rms_ci95"] == pytest.approx(1.96 * np.std([1, 2, 3, 4], ddof=1) / 2)
    assert s["rms_p90"] == pytest.approx(3.7)
    assert s["failure_rate"] == 0.25


def test_layout_mismatch_is_named(smoke_policy, tmp_path):
    rec = json.loads((smoke_policy / "record.json").read_text())
    rec["env_kwargs"]["observe_wind"] = True  # the env then has 3 more entries than the model
    bad = tmp_path / "bad"
    bad.mkdir()
    for f in ("model.zip", "vecnormalize.pkl"):
        (bad / f).write_bytes((smoke_policy / f).read_bytes())
    # record the original layout but make the env differ: the check compares names
    (bad / "record.json").write_text(json.dumps(rec))
    with pytest.raises(ValueError, match="lacks|adds|observation"):
        run_episodes(PPOPolicy(bad), "tethered", "paper-5", 0, 1)


def test_bad_policy_path_is_clear(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a saved policy"):
        load_policy(str(tmp_path))


def test_paper_policy_is_the_zero_residual():
    assert isinstance(load_policy("paper"), PaperPolicy)
    assert isinstance(load_policy("paper+I+FF"), IntegralFeedforwardPolicy)


def test_train_config_rejects_unknown_keys(tmp_path):
    cfg = tmp_path / "x.toml"
    cfg.write_text("[ppo]\nlearning_rat = 1e-3\n")
    with pytest.raises(ValueError, match="ppo.learning_rat"):
        load_train_config(cfg)


def test_critic_warmup_trains_only_the_value_function_also_with_gsde(tmp_path):
    from stable_baselines3 import PPO

    cfg = tmp_path / "train_warmup.toml"
    cfg.write_text(
        "[env]\ntethered = false\naction_mode = \"residual\"\n"
        "[ppo]\nnum_envs = 8\nn_steps = 64\nbatch_size = 256\nn_epochs = 2\ncritic_warmup_steps = 1_000_000\n"
        "normalize_advantage = false\nuse_sde = true\nsde_sample_freq = 4\n"
        "[run]\neval_every = 100_000\neval_episodes = 2\ncheckpoint_every = 512\n"
    )
    out = train(str(cfg), out=str(tmp_path / "run"), timesteps=2048, progress_bar=False)
    ckpts = sorted((out / "checkpoints").glob("ppo_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1]))
    first, last = (PPO.load(c, device="cpu").policy.state_dict() for c in (ckpts[0], ckpts[-1]))
    actor = [k for k in first if k == "log_std" or k.startswith(("action_net", "mlp_extractor.policy_net"))]
    critic = [k for k in first if k.startswith(("value_net", "mlp_extractor.value_net"))]
    assert actor and critic
    for k in actor:
        assert np.array_equal(first[k].numpy(), last[k].numpy()), k
    assert any(not np.array_equal(first[k].numpy(), last[k].numpy()) for k in critic)
    hp = json.loads((out / "record.json").read_text())["ppo"]
    assert hp["normalize_advantage"] is False and hp["use_sde"] is True
    assert PPO.load(ckpts[-1], device="cpu").use_sde  # the gSDE keys reach PPO; its log_std stays frozen too


def test_a_net_arch_table_gives_the_policy_and_the_value_function_their_own_layers(tmp_path):
    from stable_baselines3 import PPO
    from torch import nn

    cfg = tmp_path / "train_linear.toml"
    cfg.write_text(
        "[env]\ntethered = false\naction_mode = \"residual\"\n"
        "[ppo]\nnum_envs = 4\nn_steps = 32\nbatch_size = 64\nn_epochs = 1\nnet_arch = { pi = [], vf = [16, 8] }\n"
        "[run]\neval_every = 100_000\neval_episodes = 2\ncheckpoint_every = 100_000\n"
    )
    out = train(str(cfg), out=str(tmp_path / "run"), timesteps=128, progress_bar=False)
    policy = PPO.load(out / "model.zip", device="cpu").policy
    hidden = [[m.out_features for m in net if isinstance(m, nn.Linear)]
              for net in (policy.mlp_extractor.policy_net, policy.mlp_extractor.value_net)]
    assert hidden == [[], [16, 8]]
    assert policy.action_net.in_features == 24  # linear in the (normalised) observation


def test_zero_init_action_starts_the_residual_policy_at_the_papers_controller(tmp_path):
    from stable_baselines3 import PPO

    cfg = tmp_path / "train_zero.toml"
    cfg.write_text(
        "[env]\ntethered = false\naction_mode = \"residual\"\n"
        "[ppo]\nnum_envs = 4\nn_steps = 32\nbatch_size = 64\nn_epochs = 1\nnet_arch = { pi = [], vf = [16] }\n"
        "zero_init_action = true\ncritic_warmup_steps = 1_000\n"
        "[run]\neval_every = 100_000\neval_episodes = 2\ncheckpoint_every = 100_000\n"
    )
    # the policy is frozen during the critic warm-up, so after training it is still the initial one
    out = train(str(cfg), out=str(tmp_path / "run"), timesteps=128, progress_bar=False)
    policy = PPO.load(out / "model.zip", device="cpu").policy
    obs = np.random.default_rng(0).normal(size=(8, 24)).astype(np.float32)
    action, _ = policy.predict(obs, deterministic=True)
    assert np.array_equal(action, np.zeros((8, 3), dtype=np.float32))
    # without the option SB3's small initial weights give a non-zero residual
    cfg.write_text(cfg.read_text().replace("zero_init_action = true\n", ""))
    out = train(str(cfg), out=str(tmp_path / "run2"), timesteps=128, progress_bar=False)
    action, _ = PPO.load(out / "model.zip", device="cpu").policy.predict(obs, deterministic=True)
    assert np.abs(action).max() > 0.0
