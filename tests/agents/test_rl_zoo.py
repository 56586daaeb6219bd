"""RL Baselines3 Zoo with the shipped hyperparameter file (configs/rl_zoo/ppo.yml): train, enjoy and
record_video as the commands in docs/clients.md, each a subprocess, on a run of a few thousand steps.

Each command runs through ``HOOK``, which runs the same rl_zoo3 module as ``python -m`` would and
only writes down the keywords of every env that module builds (training, evaluation, test), so
that the tests check the envs themselves, not what rl_zoo3 meant to pass them.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
CONF = "configs/rl_zoo/ppo.yml"  # relative, as in the documented command (run from the repo root)
ENV_ID = "TetheredHover-v0"
# the [env] table of configs/train_residual_tethered.toml, as rl_zoo3's --env-kwargs
ENV_KWARGS = ["action_mode:'residual'", "wind:'random'", "tilt_weight:0.0", "action_rate_weight:0.1"]
EXPECTED = {"action_mode": "residual", "wind": "random", "tilt_weight": 0.0, "action_rate_weight": 0.1}
# small enough for a smoke run: 2 envs x 64 steps per update, one evaluation episode at the end
SMALL = ["-n", "1024", "--hyperparams", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1",
         "--eval-freq", "1024", "--eval-episodes", "1", "--seed", "0", "--device", "cpu"]

HOOK = r"""
import json, os, runpy, sys
import rl_zoo3, rl_zoo3.utils
from rl_zoo3.exp_manager import ExperimentManager

def log(kind, env):
    kwargs = [{k: s.kwargs[k] for k in ("action_mode", "wind", "tilt_weight", "action_rate_weight", "error_reward")}
              | {"tethered": bool(s.cfg.tethered)} for s in env.get_attr("settings")]
    with open(os.environ["ZOO_ENV_LOG"], "a") as fh:
        fh.write(json.dumps({"kind": kind, "kwargs": kwargs, "render_mode": env.render_mode}) + "\n")
    return env

create_envs = ExperimentManager.create_envs
ExperimentManager.create_envs = lambda self, n_envs, eval_env=False, no_log=False: log(
    "eval" if eval_env else "train", create_envs(self, n_envs, eval_env=eval_env, no_log=no_log))
create_test_env = rl_zoo3.utils.create_test_env
rl_zoo3.create_test_env = rl_zoo3.utils.create_test_env = lambda *a, **k: log("test", create_test_env(*a, **k))

module = sys.argv.pop(1)
if module == "rl_zoo3.record_video":
    import tmav_gym  # record_video has no --gym-packages (see docs/clients.md)
runpy.run_module(module, run_name="__main__", alter_sys=True)
"""


def zoo(module: str, *args: str, env_log: Path, timeout: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, ZOO_ENV_LOG=str(env_log), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-c", HOOK, module, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)


def envs_built(env_log: Path) -> list[dict]:
    return [json.loads(line) for line in env_log.read_text().splitlines()] if env_log.exists() else []


def check(proc: subprocess.CompletedProcess) -> None:
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One training run: (log folder, the env log of training)."""
    tmp = tmp_path_factory.mktemp("zoo")
    logs, env_log = tmp / "logs", tmp / "train_envs.jsonl"
    proc = zoo("rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "tmav_gym",
               "--conf-file", CONF, "--env-kwargs", *ENV_KWARGS, "-f", str(logs), *SMALL,
               env_log=env_log, timeout=600)
    check(proc)
    return logs, env_log


@pytest.mark.slow
def test_train_and_eval_envs_get_the_same_keywords(trained):
    logs, env_log = trained
    built = envs_built(env_log)
    assert sorted(b["kind"] for b in built) == ["eval", "train"]
    for b in built:
        for kw in b["kwargs"]:
            assert kw == EXPECTED | {"error_reward": "rms", "tethered": True}, b
    run = logs / "ppo" / f"{ENV_ID}_1" / ENV_ID
    # what enjoy and record_video read back: the command line's keywords in args.yml and config.yml
    args = yaml.load((run / "args.yml").read_text(), Loader=yaml.UnsafeLoader)
    config = yaml.load((run / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert args["env_kwargs"] == EXPECTED and config["env_kwargs"] == EXPECTED
    assert config["normalize"] and config["n_envs"] == 2  # the file's entry, with the command line's overrides
    assert config["policy_kwargs"] == "dict(net_arch=[128, 128], log_std_init=-2.0)"
    assert (run / "vecnormalize.pkl").exists() and (run.parent / f"{ENV_ID}.zip").exists()


def test_a_run_without_env_kwargs_stops_at_once(tmp_path):
    # the hyperparameter file's placeholder: no silent training on the defaults (direct mode)
    proc = zoo("rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "tmav_gym",
               "--conf-file", CONF, "-f", str(tmp_path / "logs"), *SMALL, env_log=tmp_path / "envs.jsonl", timeout=300)
    assert proc.returncode != 0
    assert "action_mode: must be one of" in proc.stderr and "pass --env-kwargs" in proc.stderr
    assert not list((tmp_path / "logs").rglob("*.zip"))


def test_every_env_id_has_hyperparameters():
    hp = yaml.safe_load((ROOT / CONF).read_text())
    assert set(hp) == {"TetheredHover-v0", "FreeHover-v0"}
    for entry in hp.values():
        assert {"normalize", "n_envs", "n_timesteps", "n_steps", "batch_size", "n_epochs", "learning_rate", "gamma",
                "gae_lambda", "policy_kwargs"} <= set(entry)


@pytest.mark.slow
def test_free_hover_entry_trains(tmp_path):
    # its own net_arch (a linear policy) and reward keywords; one update, no evaluation
    env_log = tmp_path / "envs.jsonl"
    kwargs = ["action_mode:'residual'", "wind:'random'", "tilt_weight:0.0", "action_rate_weight:0.0",
              "error_reward:'squared'"]
    proc = zoo("rl_zoo3.train", "--algo", "ppo", "--env", "FreeHover-v0", "--gym-packages", "tmav_gym",
               "--conf-file", CONF, "--env-kwargs", *kwargs, "-f", str(tmp_path / "logs"),
               "-n", "128", "--hyperparams", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1",
               "--eval-freq", "-1", "--device", "cpu", env_log=env_log, timeout=300)
    check(proc)
    [train_env] = envs_built(env_log)
    assert train_env["kwargs"][0] == {"action_mode": "residual", "wind": "random", "tilt_weight": 0.0,
                                      "action_rate_weight": 0.0, "error_reward": "squared", "tethered": False}
    assert (tmp_path / "logs" / "ppo" / "FreeHover-v0_1" / "FreeHover-v0.zip").exists()


@pytest.mark.slow
def test_enjoy_uses_the_training_keywords(trained, tmp_path):
    # rl_zoo3.enjoy imports requests (through load_from_hub), which rl_zoo3 2.9 does not declare:
    # the zoo extra installs it
    logs, _ = trained
    env_log = tmp_path / "envs.jsonl"
    proc = zoo("rl_zoo3.enjoy", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "tmav_gym", "-f", str(logs),
               "--no-render", "-n", "100", "--deterministic", env_log=env_log, timeout=300)
    check(proc)
    [test_env] = envs_built(env_log)
    assert test_env["kind"] == "test" and test_env["kwargs"][0] == EXPECTED | {"error_reward": "rms", "tethered": True}


@pytest.mark.slow
def test_record_video(trained, tmp_path):
    logs, _ = trained
    env_log, videos = tmp_path / "envs.jsonl", tmp_path / "videos"
    proc = zoo("rl_zoo3.record_video", "--algo", "ppo", "--env", ENV_ID, "-f", str(logs), "-n", "50",
               "-o", str(videos), "--deterministic", env_log=env_log, timeout=300)
    check(proc)
    [test_env] = envs_built(env_log)
    assert test_env["render_mode"] == "rgb_array"
    assert test_env["kwargs"][0] == EXPECTED | {"error_reward": "rms", "tethered": True}
    [video] = videos.glob("*.mp4")
    assert video.stat().st_size > 1000
