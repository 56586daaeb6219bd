"""Shared fixtures of the agent tests."""

from pathlib import Path

import pytest

from agents.train_ppo import train


@pytest.fixture(scope="session")
def train_tiny(tmp_path_factory):
    """``train_tiny(name, env=..., ppo=..., run=..., timesteps=...)``: a policy directory from a few
    thousand steps of residual tethered PPO (8 envs x 64 steps); ``env`` / ``ppo`` / ``run``: extra
    lines of those tables."""

    def make(name: str, *, env: str = "", ppo: str = "", run: str = "", timesteps: int) -> Path:
        out = tmp_path_factory.mktemp("run") / "policy"
        cfg = tmp_path_factory.mktemp("cfg") / f"train_{name}.toml"
        cfg.write_text(
            f"[env]\ntethered = true\naction_mode = \"residual\"\n{env}"
            f"[ppo]\nnum_envs = 8\nn_steps = 64\nbatch_size = 256\nn_epochs = 2\n{ppo}"
            f"[run]\n{run}"
        )
        train(str(cfg), out=str(out), timesteps=timesteps, progress_bar=False)
        return out

    return make
