"""A residual on paper+I+FF through training and evaluation: the config key, the saved policy's env,
and zero residual as tmav evaluate's paper+I+FF baseline on the task's own episodes."""

import numpy as np
import pytest

from agents.evaluate import SHIPPED, TASK_SEED, evaluate, play_episodes
from agents.policy import PaperPolicy, PPOPolicy, load_policy
from agents.train_ppo import VALIDATION_SEED, load_train_config
from agents.train_ppo import cli as train_cli
from tmav_gym import TASKS
from tmav_gym.config import ConfigError

IFF_ENV = 'residual_base = "paper+I+FF"\nobserve_integral = true\n'


class ZeroResidualOnIFF(PaperPolicy):
    """Zero residual in an env whose residual base is paper+I+FF."""

    name = "zero residual on paper+I+FF"
    env_kwargs = {"action_mode": "residual", "residual_base": "paper+I+FF"}


def test_zero_residual_reproduces_the_paper_iff_baseline_on_the_task():
    task = TASKS["wind_rejection"]
    ref = play_episodes(load_policy("paper+I+FF"), "tethered", task, TASK_SEED, 3)
    got = play_episodes(ZeroResidualOnIFF(), "tethered", task, TASK_SEED, 3)
    assert np.array_equal(got.rms, ref.rms)
    assert np.allclose(got.thrust_mean, ref.thrust_mean, rtol=1e-12)


def test_the_config_key_is_checked_by_the_env(tmp_path, capsys):
    cfg = tmp_path / "train_bad.toml"
    cfg.write_text('[env]\naction_mode = "residual"\nresidual_base = "pid"\n')
    with pytest.raises(ConfigError, match="residual_base.*'paper', 'paper\\+I\\+FF'"):
        load_train_config(cfg)
    assert train_cli([str(cfg)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "residual_base" in err


@pytest.fixture(scope="module")
def iff_policy(train_tiny):
    return train_tiny("residual_iff", env=IFF_ENV, ppo="frame_stack = 2\n", timesteps=1024)


def test_a_residual_on_paper_iff_is_saved_and_evaluated(iff_policy):
    policy = PPOPolicy(iff_policy)
    assert policy.env_kwargs["residual_base"] == "paper+I+FF" and policy.env_kwargs["observe_integral"] is True
    assert policy.record["validation"]["residual_base"] == "paper+I+FF"
    assert len(policy.record["obs_names"]) == 27
    rows = evaluate([str(iff_policy)], ["tethered"], random_episodes=2, tasks=["wind_rejection"])
    assert rows[0]["task"] == "wind_rejection" and rows[0]["episodes"] == 2 and np.isfinite(rows[0]["rms_mean"])


class PaperTrainedOnATask(PaperPolicy):
    """The paper's law carrying the env keywords of a policy trained on the wind-rejection task."""

    env_kwargs = {"action_mode": "residual", **TASKS["wind_rejection"]}


def test_a_policy_trained_on_a_task_plays_each_task_s_own_episodes():
    hover = {"wind": "random", "episode_seconds": 1.0}
    ref = play_episodes(PaperPolicy(), "tethered", hover, TASK_SEED, 2)
    got = play_episodes(PaperTrainedOnATask(), "tethered", hover, TASK_SEED, 2)
    assert np.array_equal(got.rms, ref.rms)  # the default offset start at (0, 0, 10), not the task's


def test_the_validation_split_uses_other_seeds():
    kw = {"policies": ["paper"], "configs": ["tethered"], "paper_episodes": 1, "random_episodes": 1,
          "tasks": ["wind_rejection"]}
    test, validation = evaluate(**kw), evaluate(**kw, split="validation")
    assert test[0]["rms_mean"] != validation[0]["rms_mean"]


# the shipped residuals on paper+I+FF: (directory, configuration, the task each was trained on)
SHIPPED_IFF = [("residual_iff_tethered", "tethered", "wind_rejection"), ("residual_iff_free", "free", "turbulence"),
               ("residual_dob_tethered", "tethered", "wind_rejection")]


@pytest.mark.parametrize("name, config, task", SHIPPED_IFF)
def test_a_shipped_residual_on_paper_iff_sees_what_paper_iff_sees(name, config, task):
    policy = load_policy(str(SHIPPED / name))
    record = policy.record
    assert policy.trained_for == config and policy.frame_stack == 4
    assert policy.env_kwargs["residual_base"] == ("paper+I+FF+DOB" if "dob" in name else "paper+I+FF")
    assert not any("wind" in n for n in record["obs_names"])  # no anemometer: the targets
    # chosen on validation seeds, where it beat its base; trained within the 15-min budget's steps
    assert record["evaluations"][-1]["rms_mean"] < record["validation"]["paper_rms_mean"]
    assert record["validation"]["seed"] == VALIDATION_SEED and record["timesteps"] == 2_392_064
    assert policy.env_kwargs["turbulence"] == TASKS[task]["turbulence"]


@pytest.mark.parametrize("name, config, task", SHIPPED_IFF)
def test_a_shipped_residual_on_paper_iff_plays_its_task_without_failures(name, config, task):
    got = play_episodes(load_policy(str(SHIPPED / name)), config, TASKS[task], TASK_SEED, 4)
    ref = play_episodes(load_policy("paper+I+FF+DOB" if "dob" in name else "paper+I+FF"), config, TASKS[task], TASK_SEED, 4)
    assert not got.failed.any() and np.all(np.isfinite(got.rms))
    assert not np.array_equal(got.rms, ref.rms)  # the residual acts
