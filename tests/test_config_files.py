"""Every TOML file the project ships loads through the one config layer, and a training config's
errors name the file and the key's path."""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.train_ppo import load_train_config
from tmav_gym.config import ConfigError, SimConfig, load_config, load_toml
from tmav_gym.envs._settings import build_settings

ROOT = Path(__file__).resolve().parents[1]
TOML_FILES = sorted(ROOT.glob("configs/**/*.toml")) + sorted(ROOT.glob("agents/policies/*/config.toml"))


def _kind(path: Path) -> str:
    """train (has [ppo] or [run], or is named as one), env (has [env]) or sim (the simulator's sections only)."""
    data = load_toml(path)
    if {"ppo", "run"} & set(data) or path.name.startswith("train_") or "experiments" in path.parts \
            or "policies" in path.parts:
        return "train"
    return "env" if "env" in data else "sim"


def test_the_files_are_found():
    kinds = [_kind(p) for p in TOML_FILES]
    assert len(TOML_FILES) >= 30 and {"train", "env", "sim"} <= set(kinds)


@pytest.mark.parametrize("path", TOML_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_toml_loads(path):
    kind = _kind(path)
    if kind == "train":
        cfg = load_train_config(path)
        assert set(cfg) == {"env", "ppo", "run"} and cfg["run"]["name"]
    else:
        settings = build_settings(config=path)
        assert isinstance(settings.cfg, SimConfig)
        if kind == "sim":
            assert load_config(path) == settings.cfg


def _train_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "train_x.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, message",
    [
        ("[ppo]\nbatch_sise = 4096\n", "ppo.batch_sise: unknown key; known: batch_size,"),
        ("[ppo]\nbatch_size = 0\n", "ppo.batch_size: must be > 0, got 0"),
        ("[ppo]\ngamma = 1.5\n", "ppo.gamma: must be at most 1, got 1.5"),
        ("[ppo]\nlearning_rate = \"fast\"\n", "ppo.learning_rate: must be a number, got 'fast'"),
        ("[ppo]\nnet_arch = { pi = [64, 0] }\n", "ppo.net_arch.pi[1]: must be > 0, got 0"),
        ("[ppo]\nnet_arch = { qf = [64] }\n", "ppo.net_arch.qf: unknown key; known: pi, vf"),
        ("[run]\nname = 3\n", "run.name: must be a string, got 3"),
        ("[runs]\nseed = 1\n", "runs: unknown key; known: env, ppo, run"),
        ("[env]\nctrl_dt = 0.003\n", "env.ctrl_dt: must be a positive multiple of the physics step"),
        ("[env]\nwindd = 3\n", "env.windd: unknown key"),
        ("[env]\nwind = { type = \"random\", amplitude = [5.0, 1.0] }\n", "env.wind.amplitude: must have low <= high"),
        ("[env]\nturbulence = { dt = 1e-7 }\n", "env.turbulence.dt: must be >= 0.001 s"),
        ("[env]\ntarget_range = { height = [8.0, 9.0] }\n", "env.target_range.radius: missing"),
    ],
)
def test_a_training_config_error_names_the_file_and_the_keys_path(tmp_path, text, message):
    path = _train_file(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_train_config(path)
    assert str(exc.value).startswith(f"{path}: {message}"), str(exc.value)


def test_an_error_in_the_env_config_a_training_config_names_is_reported_in_that_file(tmp_path):
    sim = tmp_path / "sim.toml"
    sim.write_text("[tether]\nlength = -1.0\n")
    path = _train_file(tmp_path, f"[env]\nconfig = {str(sim)!r}\n")
    with pytest.raises(ConfigError, match=rf"^{sim}: tether\.length: must be > 0, got -1\.0$"):
        load_train_config(path)


def test_training_defaults_are_fresh_per_load(tmp_path):
    path = _train_file(tmp_path, "[ppo]\nnum_envs = 8\n")
    first = load_train_config(path)
    first["ppo"]["net_arch"].append(7)
    first["env"]["wind"] = "none"
    second = load_train_config(path)
    assert second["ppo"]["net_arch"] == [64, 64] and second["env"] == {}
    assert second["ppo"]["num_envs"] == 8 and second["run"]["name"] == "x"
