"""Train a PPO agent (stable-baselines3) on the batched tethered-hover env.

    python agents/train_ppo.py configs/train_residual_tethered.toml
    tmav train configs/train_residual_tethered.toml [--out DIR] [--timesteps N] [--resume CKPT.zip] [--ship DIR]

Read top to bottom: config -> vectorised env with observation/reward normalisation -> PPO ->
callbacks (periodic evaluation on held-out seeds, checkpoints) -> learn -> save the policy
directory that ``agents/evaluate.py`` and ``tmav evaluate`` load:

    DIR/model.zip          the SB3 model
    DIR/vecnormalize.pkl   observation/reward normalisation statistics
    DIR/record.json        env keywords, observation layout, steps, wall time, machine, evaluations
    DIR/config.toml        the config it was trained from
    DIR/learning_curve.png evaluation RMS error (eq 26) against environment steps
    DIR/tb/                TensorBoard logs;  DIR/checkpoints/  periodic checkpoints

``--ship DIR`` also copies the policy files (not the logs and checkpoints) to DIR, e.g.
``agents/policies/residual_tethered``: that is how the shipped policies were made.
Ctrl-C stops training and still writes the policy directory from the current weights.
Runs on the CPU by default (``[ppo] device``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import time
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

# Seeds: training envs use TRAIN_SEED_BASE * run_seed + i; evaluation during training uses the
# VALIDATION block; ``evaluate.py`` reports on the TEST block. The blocks never overlap.
TRAIN_SEED_BASE = 1_000
VALIDATION_SEED = 5_000_000
TEST_SEED = 10_000_000

PPO_DEFAULTS = {
    "total_timesteps": 1_000_000,
    "num_envs": 64,
    "n_steps": 128,
    "batch_size": 4096,
    "n_epochs": 5,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "normalize_advantage": True,
    "log_std_init": -1.0,
    # generalised state-dependent exploration (gSDE): noise that is a function of the state, redrawn
    # every sde_sample_freq steps (-1: once per rollout), instead of white noise at every step
    "use_sde": False,
    "sde_sample_freq": -1,
    "net_arch": [64, 64],
    "device": "cpu",
    # env-steps at the start during which only the value function learns (the policy stays the
    # initial one: a near-zero residual, or exactly the paper's controller with zero_init_action),
    # so the first policy updates follow a fitted critic instead of an untrained one
    "critic_warmup_steps": 0,
    # start the policy's mean action at exactly 0 (the action layer's weights and bias zeroed; SB3
    # starts them small, not zero): in residual mode the initial policy is the paper's controller
    "zero_init_action": False,
}
RUN_DEFAULTS = {"seed": 0, "eval_every": 100_000, "eval_episodes": 64, "checkpoint_every": 250_000, "name": None}


def load_train_config(path: str | Path) -> dict:
    """``[env]`` (TetheredHover keywords), ``[ppo]`` and ``[run]`` tables; unknown keys are errors."""
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    unknown = set(raw) - {"env", "ppo", "run"}
    if unknown:
        raise ValueError(f"{path}: unknown section(s) {sorted(unknown)}; known: env, ppo, run")
    cfg = {"env": dict(raw.get("env", {})), "ppo": dict(PPO_DEFAULTS), "run": dict(RUN_DEFAULTS)}
    for section in ("ppo", "run"):
        for key, value in raw.get(section, {}).items():
            if key not in cfg[section]:
                raise ValueError(f"{path}: unknown key {section}.{key}; known: {', '.join(cfg[section])}")
            cfg[section][key] = value
    cfg["run"]["name"] = cfg["run"]["name"] or Path(path).stem.removeprefix("train_")
    return cfg


def make_vec_env(num_envs: int, env_kwargs: dict, seed: int):
    from tmav_gym.envs import TetheredHoverSB3VecEnv

    vec = TetheredHoverSB3VecEnv(num_envs=num_envs, **env_kwargs)
    vec.seed(seed)
    return vec


def evaluate_rms(model, norm, env_kwargs: dict, episodes: int, seed: int) -> dict:
    """Deterministic episodes on seeds seed .. seed+episodes-1; mean episode RMS error (eq 26)."""
    from stable_baselines3.common.vec_env import VecNormalize

    vec = make_vec_env(episodes, env_kwargs, seed)
    ev = VecNormalize(vec, training=False, norm_reward=False)
    ev.obs_rms = norm.obs_rms  # same statistics as training, frozen
    obs = ev.reset()
    rms = np.full(episodes, np.nan)
    failed = np.zeros(episodes, dtype=bool)
    while np.isnan(rms).any():
        action, _ = model.predict(obs, deterministic=True)
        obs, _, dones, infos = ev.step(action)
        for i in np.flatnonzero(dones & np.isnan(rms)):
            rms[i] = infos[i]["episode_rms_error"]
            failed[i] = not infos[i]["TimeLimit.truncated"]
    return {"rms_mean": float(rms.mean()), "failure_rate": float(failed.mean())}


def write_record(out: Path, record: dict) -> None:
    (out / "record.json").write_text(json.dumps(record, indent=2) + "\n")


def plot_learning_curve(out: Path, name: str, evaluations: list[dict], baseline_rms: float | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    steps = [e["timesteps"] for e in evaluations]
    ax.plot(steps, [e["rms_mean"] for e in evaluations], "o-", label="PPO (deterministic)")
    if baseline_rms is not None:
        ax.axhline(baseline_rms, color="k", ls="--", label="paper's controller")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("mean episode RMS error, eq 26 (m)")
    ax.set_title(f"{name}: validation winds")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png")
    plt.close(fig)


def train(config_path: str, out: str | None = None, timesteps: int | None = None, resume: str | None = None,
          progress_bar: bool = True, verbose: int = 0) -> Path:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import VecNormalize

    # 1. config
    cfg = load_train_config(config_path)
    env_kwargs, hp, run = cfg["env"], cfg["ppo"], cfg["run"]
    if timesteps is not None:
        hp["total_timesteps"] = int(timesteps)
    out_dir = Path(out or Path("runs") / run["name"])
    out_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(config_path, out_dir / "config.toml")

    # 2. the batched env, with observation and reward normalisation
    vec = make_vec_env(hp["num_envs"], env_kwargs, TRAIN_SEED_BASE * run["seed"])
    if resume:
        # CheckpointCallback writes ppo_N_steps.zip beside ppo_vecnormalize_N_steps.pkl
        stats = Path(resume).with_name(Path(resume).stem.replace("ppo_", "ppo_vecnormalize_", 1) + ".pkl")
        norm = VecNormalize.load(str(stats), vec)
    else:
        norm = VecNormalize(vec, norm_obs=True, norm_reward=True, gamma=hp["gamma"])

    # 3. PPO
    ppo_kwargs = {k: hp[k] for k in ("n_steps", "batch_size", "n_epochs", "learning_rate", "gamma", "gae_lambda",
                                     "clip_range", "ent_coef", "vf_coef", "max_grad_norm",
                                     "normalize_advantage", "use_sde", "sde_sample_freq")}
    # net_arch: a list gives the policy and the value function the same hidden layers; a table
    # {pi = [...], vf = [...]} gives each its own ([] = linear in the normalised observation)
    arch = hp["net_arch"]
    net_arch = {k: list(v) for k, v in arch.items()} if isinstance(arch, dict) else list(arch)
    policy_kwargs = {"net_arch": net_arch, "log_std_init": hp["log_std_init"]}
    if resume:
        model = PPO.load(resume, env=norm, device=hp["device"], tensorboard_log=str(out_dir / "tb"))
    else:
        model = PPO("MlpPolicy", norm, policy_kwargs=policy_kwargs, seed=run["seed"], device=hp["device"],
                    tensorboard_log=str(out_dir / "tb"), verbose=verbose, **ppo_kwargs)
        if hp["zero_init_action"]:
            with torch.no_grad():
                model.policy.action_net.weight.zero_()
                model.policy.action_net.bias.zero_()

    # 4. callbacks: evaluation on validation seeds (logged and kept), checkpoints with normalisation
    evaluations: list[dict] = []

    class Evaluate(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_at = 0

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_at:
                self.next_at = self.num_timesteps + run["eval_every"]
                res = evaluate_rms(self.model, norm, env_kwargs, run["eval_episodes"], VALIDATION_SEED)
                res["timesteps"] = int(self.num_timesteps)
                res["wall_s"] = time.perf_counter() - t_start
                evaluations.append(res)
                self.logger.record("eval/rms_mean", res["rms_mean"])
                self.logger.record("eval/failure_rate", res["failure_rate"])
            return True

    class CriticWarmup(BaseCallback):
        """Freeze the policy's own parameters (not the value function's) for the first steps."""

        def _actor_parameters(self):
            p = self.model.policy
            yield p.log_std
            yield from p.action_net.parameters()
            yield from p.mlp_extractor.policy_net.parameters()

        def _on_rollout_start(self) -> None:
            frozen = self.num_timesteps < hp["critic_warmup_steps"]
            for param in self._actor_parameters():
                param.requires_grad_(not frozen)

        def _on_step(self) -> bool:
            return True

    callbacks = CallbackList([
        CriticWarmup(),
        Evaluate(),
        CheckpointCallback(max(run["checkpoint_every"] // hp["num_envs"], 1), str(out_dir / "checkpoints"),
                           name_prefix="ppo", save_vecnormalize=True),
    ])

    # 5. learn (Ctrl-C keeps what was learnt)
    t_start = time.perf_counter()
    interrupted = False
    try:
        model.learn(hp["total_timesteps"], callback=callbacks, progress_bar=progress_bar,
                    reset_num_timesteps=not resume, tb_log_name="ppo")
    except KeyboardInterrupt:
        interrupted = True
        print("\ninterrupted: saving the current policy", file=sys.stderr)
    wall = time.perf_counter() - t_start

    # 6. save the policy directory
    model.save(out_dir / "model.zip")
    norm.save(str(out_dir / "vecnormalize.pkl"))
    final = evaluate_rms(model, norm, env_kwargs, run["eval_episodes"], VALIDATION_SEED)
    final["timesteps"] = int(model.num_timesteps)
    final["wall_s"] = wall
    evaluations.append(final)
    baseline = evaluate_baseline(env_kwargs, run["eval_episodes"])
    s = vec.settings
    write_record(out_dir, {
        "name": run["name"],
        "env_kwargs": env_kwargs,
        "action_mode": s.action_mode,
        "tethered": bool(s.cfg.tethered),
        "obs_names": list(s.obs_names),
        "action_shape": list(vec.action_space.shape),
        "ppo": hp,
        "seed": run["seed"],
        "timesteps": int(model.num_timesteps),
        "wall_seconds": round(wall, 1),
        "interrupted": interrupted,
        "machine": {"cpu": _cpu(), "cores": os.cpu_count(), "python": platform.python_version()},
        "validation": {"seed": VALIDATION_SEED, "episodes": run["eval_episodes"], "paper_rms_mean": baseline},
        "evaluations": evaluations,
    })
    plot_learning_curve(out_dir, run["name"], evaluations, baseline)
    print(f"saved {out_dir} ({model.num_timesteps} steps, {wall:.0f} s; validation RMS {final['rms_mean']:.4f} m, "
          f"paper's controller {baseline:.4f} m)")
    return out_dir


def evaluate_baseline(env_kwargs: dict, episodes: int) -> float:
    """The paper's controller on the validation seeds (residual mode, zero residual)."""
    kw = dict(env_kwargs, action_mode="residual")
    vec = make_vec_env(episodes, kw, VALIDATION_SEED)
    vec.reset()
    rms = np.full(episodes, np.nan)
    while np.isnan(rms).any():
        _, _, dones, infos = vec.step(np.zeros((episodes, 3)))
        for i in np.flatnonzero(dones & np.isnan(rms)):
            rms[i] = infos[i]["episode_rms_error"]
    return float(rms.mean())


def _cpu() -> str:
    from tmav_gym.bench import cpu_name

    return cpu_name()


SHIPPED_FILES = ("model.zip", "vecnormalize.pkl", "record.json", "config.toml", "learning_curve.png")


def ship(run_dir: str | Path, dest: str | Path) -> Path:
    """Copy a trained policy's files (no logs, no checkpoints) to ``dest``."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for f in SHIPPED_FILES:
        shutil.copyfile(Path(run_dir) / f, dest / f)
    return dest


def cli(argv: list[str] | None = None) -> int:
    """``tmav train CONFIG [options]``."""
    parser = argparse.ArgumentParser(prog="tmav train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    args = parser.parse_args(argv)
    out = train(args.config, out=args.out, timesteps=args.timesteps, resume=args.resume, progress_bar=not args.no_progress)
    if args.ship:
        print(f"shipped to {ship(out, args.ship)}")
    return 0


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("config", help="a training config, e.g. configs/train_residual_tethered.toml")
    ap.add_argument("--out", help="output directory (default runs/NAME)")
    ap.add_argument("--timesteps", type=int, help="override [ppo] total_timesteps")
    ap.add_argument("--resume", help="a checkpoint .zip from DIR/checkpoints (its _vecnormalize.pkl beside it)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--ship", metavar="DIR", help="also copy the policy files to DIR (e.g. agents/policies/NAME)")


if __name__ == "__main__":
    raise SystemExit(cli())
