"""``tmav evaluate`` on the tasks: a row per task with thrust_mean and saturation, ``--tasks`` limits
the run, and the tasks' seeds are a test block of their own."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents import cli
from agents.evaluate import (PAPER_SEED, TASK_NAMES, TASK_SEED, evaluate, play_episodes, saturated)
from agents.policy import load_policy
from agents.train_ppo import TEST_SEED, TRAIN_SEED_BASE, VALIDATION_SEED
from tmav_gym import TASKS, WINCH_TASKS
from tmav_gym.physics.params import C_F_MAX, C_F_MIN, C_PHI_MAX
from tmav_gym.envs import TetheredHoverEnv

FIELDS = {"policy", "config", "task", "wind_set", "wind_amplitude", "rms_mean", "rms_ci95", "rms_p90",
          "failure_rate", "episodes", "thrust_mean", "saturation", "drum", "tension_max", "anchor_tension_max",
          "slack_fraction", "height_error_mean"}


def test_every_task_gives_a_row_with_thrust_and_saturation():
    results = evaluate(["paper", "paper+I+FF"], ["free"], paper_episodes=1, random_episodes=2)
    assert [r["task"] for r in results[:len(results) // 2]] == ["hover"] * 5 + list(TASKS)
    for r in results:
        assert set(r) == FIELDS
        assert 2.0 <= r["thrust_mean"] <= 40.0 and 0.0 <= r["saturation"] <= 1.0
    by_task = {(r["policy"], r["task"]): r for r in results if r["task"] != "hover"}
    assert by_task[("paper", "recovery")]["wind_set"] == "none"
    assert by_task[("paper", "wind_rejection")]["wind_set"] == "random"
    # free flight at rest: hover thrust is the weight, 20.9 N
    assert by_task[("paper", "wind_rejection")]["thrust_mean"] == pytest.approx(20.9, abs=0.5)


def test_tasks_limits_the_run_and_keeps_the_hover_rows(tmp_path, capsys):
    args = ["evaluate", "--policies", "paper", "--configs", "tethered", "--paper-episodes", "1",
            "--random-episodes", "2", "--out", str(tmp_path / "evaluate")]
    assert cli.main([*args, "--tasks", "recovery", "--json"]) == 0
    only = json.loads(capsys.readouterr().out)["results"]
    assert [r["task"] for r in only] == ["recovery"]
    assert (tmp_path / "evaluate" / "evaluation.csv").exists() and (tmp_path / "evaluate" / "evaluation.png").exists()
    assert cli.main([*args, "--tasks", "hover", "recovery"]) == 0
    table = capsys.readouterr().out
    assert "recovery" in table and "thrust N" in table and "sat" in table
    both = evaluate(["paper"], ["tethered"], paper_episodes=1, random_episodes=2, tasks=["hover", "recovery"])
    assert both[-1] == only[0]  # a task's row does not depend on what else runs
    with pytest.raises(SystemExit):
        cli.main([*args, "--tasks", "no_such_task"])


def test_saturation_counts_commands_at_a_limit():
    c = TetheredHoverEnv().settings.c
    f_min, f_max, phi = c[C_F_MIN], c[C_F_MAX], c[C_PHI_MAX]
    t = np.array([[0.0, 0.0, f_min], [0.0, 0.0, f_max], [0.0, 0.0, 21.0],
                  [21.0 * np.sin(phi), 0.0, 21.0 * np.cos(phi)], [0.0, 0.5 * 21.0 * np.sin(phi), 21.0 * np.cos(phi)]])
    assert saturated(t, c).tolist() == [True, True, False, True, False]


def test_episode_statistics_are_per_episode_means():
    ep = play_episodes(load_policy("paper"), "free", TASKS["wind_rejection"], TASK_SEED, 2)
    assert ep.rms.shape == ep.thrust_mean.shape == ep.saturation.shape == (2,)
    assert not ep.failed.any() and np.all(ep.rms < 0.1)


def test_task_seeds_are_a_test_block_of_their_own():
    n = 10_000  # far more episodes than any run asks for
    train = range(0, TRAIN_SEED_BASE * 100 + n)
    blocks = [train, range(VALIDATION_SEED, VALIDATION_SEED + n), range(TEST_SEED, TEST_SEED + n),
              range(PAPER_SEED, PAPER_SEED + n), range(TASK_SEED, TASK_SEED + n)]
    for i, a in enumerate(blocks):
        for b in blocks[i + 1:]:
            assert a.stop <= b.start or b.stop <= a.start
    assert TASK_NAMES == ("hover", *TASKS, *WINCH_TASKS)


def test_winch_tasks_rows():
    """A winch policy plays the winch tasks as they are; a fixed-tether policy plays the same episodes
    with the fixed tether (the same rows as the fixed task's), and not the reach task's targets."""
    tasks = ["wind_rejection", "winch_wind_rejection", "winch_reach"]
    results = evaluate(["paper+I+FF", "paper+I+FF+tension"], ["tethered"], random_episodes=2, tasks=tasks)
    rows = {(r["policy"], r["task"]): r for r in results}
    assert set(rows) == {("paper+I+FF", "wind_rejection"), ("paper+I+FF", "winch_wind_rejection"),
                         ("paper+I+FF+tension", "winch_wind_rejection"), ("paper+I+FF+tension", "winch_reach")}
    fixed = rows[("paper+I+FF", "winch_wind_rejection")]
    assert fixed["drum"] == "fixed" and rows[("paper+I+FF+tension", "winch_reach")]["drum"] == "tension"
    same = {k: v for k, v in rows[("paper+I+FF", "wind_rejection")].items() if k != "task"}
    assert {k: v for k, v in fixed.items() if k != "task"} == same
    for r in results:
        assert r["failure_rate"] == 0.0 and 0.0 <= r["slack_fraction"] <= 1.0 and r["tension_max"] > 0.0


class _ZeroResidual:
    """A residual policy that adds nothing, on paper+I+FF and the tension law (``drum_base``)."""

    env_kwargs = {"action_mode": "residual", "residual_base": "paper+I+FF", "winch": True, "drum_base": "tension"}

    def start(self, vec_env) -> None:
        pass

    def act(self, vec_env, obs, dones=None):
        return np.zeros((vec_env.num_envs, 4))


def test_a_zero_residual_on_the_tension_law_is_paper_iff_tension():
    """``drum_base="tension"``: a zero action plays exactly the classical paper+I+FF+tension episodes
    (the thrust and the drum both from the observation, integrators per env)."""
    from tmav_gym import WINCH_TASKS

    kwargs = {**WINCH_TASKS["winch_wind_rejection"], "episode_seconds": 2.0}
    law = play_episodes(load_policy("paper+I+FF+tension"), "tethered", kwargs, seed=7, episodes=3)
    zero = play_episodes(_ZeroResidual(), "tethered", kwargs, seed=7, episodes=3)
    assert np.array_equal(law.rms, zero.rms) and np.array_equal(law.tension_max, zero.tension_max)
    assert np.array_equal(law.anchor_tension_max, zero.anchor_tension_max)


def test_the_shipped_winch_policy_drives_thrust_and_drum():
    """The shipped residual on paper+I+FF + the tension law: a winch policy (4 actions, drum_base
    "tension"), no wind observed, its own row ("learned") on the winch tasks, and it acts."""
    from agents.evaluate import SHIPPED

    name = str(SHIPPED / "residual_iff_winch_tension")
    policy = load_policy(name)
    assert policy.env_kwargs["winch"] and policy.env_kwargs["drum_base"] == "tension"
    assert tuple(policy.record["action_shape"]) == (4,)
    assert not any("wind" in n for n in policy.record["obs_names"])
    rows = evaluate([name, "paper+I+FF+tension"], ["tethered"], random_episodes=2, tasks=["winch_wind_rejection"])
    got = {r["policy"]: r for r in rows}
    assert got["residual_iff_winch_tension"]["drum"] == "learned" and got["residual_iff_winch_tension"]["failure_rate"] == 0.0
    assert got["residual_iff_winch_tension"]["rms_mean"] != got["paper+I+FF+tension"]["rms_mean"]


def test_the_ramp_leaves_an_episode_that_starts_at_its_target_alone():
    """``+ramp``: on episodes that start at rest at the target the reference never moves, so the
    episodes are the law's without the ramp bit for bit."""
    kwargs = {**WINCH_TASKS["winch_wind_rejection"], "episode_seconds": 2.0}
    for law in ("length", "tension"):
        plain = play_episodes(load_policy(f"paper+I+FF+{law}"), "tethered", kwargs, seed=7, episodes=3)
        ramp = play_episodes(load_policy(f"paper+I+FF+{law}+ramp"), "tethered", kwargs, seed=7, episodes=3)
        assert np.array_equal(plain.rms, ramp.rms) and np.array_equal(plain.tension_max, ramp.tension_max)


def test_the_ramp_climbs_slower_and_snaps_the_line_less_on_the_take_off():
    """On the winch take-off the ramp's reference climbs at 1 m/s (``control.ramp.DEFAULT_SPEED``):
    lower in the first seconds (a larger mean e_z below the target) and smaller tension peaks at
    the vehicle than the law stepping to the target."""
    from tmav_gym.control.ramp import DEFAULT_SPEED

    kwargs = {**WINCH_TASKS["winch_takeoff"], "episode_seconds": 4.0}
    plain = play_episodes(load_policy("paper+I+FF+tension"), "tethered", kwargs, seed=7, episodes=4)
    ramp = play_episodes(load_policy("paper+I+FF+tension+ramp"), "tethered", kwargs, seed=7, episodes=4)
    assert DEFAULT_SPEED == 1.0
    # 4 s at 1 m/s toward 10 m: the reference's mean e_z is -8 m, and the vehicle lags it
    assert np.all(ramp.height_error < -7.5) and np.all(plain.height_error > -5.0)
    assert ramp.tension_max.mean() < 0.5 * plain.tension_max.mean()
