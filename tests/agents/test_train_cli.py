"""``tmav train``: refuses to overwrite a run, resumes from what Ctrl-C saves, and answers user
mistakes (bad config, missing file, unreadable model, missing extra) in one line with exit code 2."""

from __future__ import annotations

import json
import sys

import pytest

from agents import cli

CONFIG = (
    "[env]\ntethered = true\naction_mode = \"residual\"\n"
    "[ppo]\nnum_envs = 8\nn_steps = 64\nbatch_size = 256\nn_epochs = 1\n"
    "[run]\neval_every = 1024\neval_episodes = 2\ncheckpoint_every = 1024\n"
)


@pytest.fixture
def config(tmp_path):
    path = tmp_path / "train_tiny.toml"
    path.write_text(CONFIG)
    return path


def tmav_train(*args) -> int:
    return cli.main(["train", *map(str, args), "--no-progress"])


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.replace(cli.FIRST_COMPILE_NOTICE, "").strip()  # a first run says it compiles
    assert err.startswith("tmav train: ") and "\n" not in err, err
    return err


def record(run) -> dict:
    return json.loads((run / "record.json").read_text())


def test_an_existing_output_directory_is_refused_unless_forced(config, tmp_path, capsys):
    out = tmp_path / "policy"
    out.mkdir()
    (out / "model.zip").write_text("an earlier policy")
    assert tmav_train(config, "--out", out, "--timesteps", 512) == 2
    assert "--force" in one_line_error(capsys)
    assert (out / "model.zip").read_text() == "an earlier policy"
    assert tmav_train(config, "--out", out, "--timesteps", 512, "--force") == 0
    assert record(out)["timesteps"] >= 512


def test_an_interrupted_run_is_saved_exits_130_and_resumes_with_its_learning_curve(config, tmp_path, monkeypatch, capsys):
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    learn = PPO.learn

    class CtrlC(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 1024:
                raise KeyboardInterrupt
            return True

    def interrupted_learn(self, total_timesteps, callback=None, **kwargs):
        return learn(self, total_timesteps, callback=CallbackList([callback, CtrlC()]), **kwargs)

    run = tmp_path / "run"
    monkeypatch.setattr(PPO, "learn", interrupted_learn)
    assert tmav_train(config, "--out", run, "--timesteps", 4096) == 130
    monkeypatch.setattr(PPO, "learn", learn)
    first = record(run)
    assert first["interrupted"] is True and first["timesteps"] == 1024
    assert (run / "checkpoints" / "ppo_1024_steps.zip").exists()

    # --timesteps is the total: 1024 more steps, in the policy directory resumed from (no --force)
    assert tmav_train(config, "--out", run, "--resume", run, "--timesteps", 2048) == 0
    resumed = record(run)
    assert resumed["timesteps"] == 2048 and resumed["interrupted"] is False
    earlier = first["evaluations"]
    assert resumed["evaluations"][:len(earlier)] == earlier
    later = resumed["evaluations"][len(earlier):]
    assert later and all(e["timesteps"] > 1024 for e in later)
    wall = [e["wall_s"] for e in resumed["evaluations"]]
    assert wall == sorted(wall)

    # from a checkpoint: the evaluations of the run up to the checkpoint's steps
    ckpt_run = tmp_path / "from_checkpoint"
    assert tmav_train(config, "--out", ckpt_run, "--resume", run / "checkpoints" / "ppo_1024_steps.zip",
                      "--timesteps", 1536) == 0
    from_ckpt = record(ckpt_run)
    assert from_ckpt["timesteps"] == 1536
    assert from_ckpt["evaluations"][:len(earlier)] == earlier

    # a model that already has the steps asked for: said, nothing trained or written
    capsys.readouterr()
    assert tmav_train(config, "--out", tmp_path / "nothing", "--resume", run / "model.zip", "--timesteps", 2048) == 0
    assert "already has 2048" in capsys.readouterr().out
    assert not (tmp_path / "nothing").exists()


@pytest.mark.parametrize("text, named", [
    ("[ppo]\nlearning_rat = 1e-3\n", "ppo.learning_rat"),
    ("[ppo]\nlearning_rate = \"fast\"\n", "ppo.learning_rate"),
    ("[ppo]\nnum_envs = 0\n", "ppo.num_envs"),
    ("[env]\ntethred = true\n", "env.tethred"),
    ("[env]\nwind = \"gale\"\n", "gale"),
    ("[ppo\n", "TOML"),
])
def test_a_config_mistake_is_one_line(tmp_path, capsys, text, named):
    path = tmp_path / "train_bad.toml"
    path.write_text(text)
    assert tmav_train(path, "--out", tmp_path / "run") == 2
    assert named in one_line_error(capsys)
    assert not (tmp_path / "run").exists()


def test_missing_files_and_an_unreadable_model_are_one_line(config, tmp_path, capsys):
    assert tmav_train(tmp_path / "no_such.toml") == 2
    assert "no_such.toml" in one_line_error(capsys)
    assert tmav_train(config, "--out", tmp_path / "run", "--resume", tmp_path / "no_such_run") == 2
    assert "no_such_run" in one_line_error(capsys)
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in ("model.zip", "vecnormalize.pkl", "record.json"):
        (broken / f).write_text("not what it should be")
    assert tmav_train(config, "--out", tmp_path / "run", "--resume", broken) == 2
    assert "broken" in one_line_error(capsys)


def test_a_missing_train_extra_is_named(config, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import stable_baselines3 fails
    assert tmav_train(config, "--out", tmp_path / "run") == 2
    assert "pip install 'tmav-gym[train]'" in one_line_error(capsys)
    assert not (tmp_path / "run").exists()
