"""Train a PPO agent (stable-baselines3) on the batched tethered-hover env.

    python agents/train_ppo.py configs/train_residual_tethered.toml
    tmav train configs/train_residual_tethered.toml [--out DIR] [--timesteps N] [--resume RUN] [--ship DIR] [--force]

Read top to bottom: config -> vectorised env with observation/reward normalisation (and, with
``[ppo] frame_stack = k``, the last k normalised observations side by side) -> PPO ->
callbacks (periodic evaluation on held-out seeds, checkpoints) -> learn -> save the policy
directory that ``agents/evaluate.py`` and ``tmav evaluate`` load:

    DIR/model.zip          the SB3 model
    DIR/vecnormalize.pkl   observation/reward normalisation statistics
    DIR/record.json        env keywords, observation layout, frame stack, steps, wall time, machine, evaluations
    DIR/config.toml        the config it was trained from
    DIR/learning_curve.png evaluation RMS error (eq 26) against environment steps
    DIR/tb/                TensorBoard logs;  DIR/checkpoints/  periodic checkpoints

An existing non-empty output directory is refused unless ``--force`` is given (or it is the
policy directory being resumed). ``--ship DIR`` also copies the policy files (not the logs and
checkpoints) to DIR, e.g. ``agents/policies/residual_tethered``, over what is there: that is how
the shipped policies were made.

Ctrl-C stops training, still writes the policy directory from the current weights, and exits with
code 130. ``--resume`` continues from a policy directory (what Ctrl-C leaves, or its model.zip) or
from a checkpoint ``DIR/checkpoints/ppo_N_steps.zip``; record.json and the learning curve keep the
earlier run's evaluations (up to the model's steps) before the new ones. ``total_timesteps``
(``--timesteps``) is the number of environment steps the model has at the end: a resumed run
trains only the remainder, and nothing when the model has them already.

A mistake in what the command is given (config, paths, a model that cannot be loaded, a missing
``train`` extra) is answered in one line with exit code 2. Runs on the CPU by default
(``[ppo] device``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import re
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tmav_gym.config import ConfigError, Rule, Section, check_keys, custom, flag, integer, load, number, table, text

try:
    from agents.policy import (USER_ERRORS, check_layout, load_model, load_normalization, read_record,
                               require_train_extra)
except ImportError:  # run as a script: python agents/train_ppo.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from agents.policy import (USER_ERRORS, check_layout, load_model, load_normalization, read_record,
                               require_train_extra)

# Seeds: training envs use TRAIN_SEED_BASE * run_seed + i; evaluation during training uses the
# VALIDATION block; ``evaluate.py`` reports on the TEST block. The blocks never overlap.
TRAIN_SEED_BASE = 1_000
VALIDATION_SEED = 5_000_000
TEST_SEED = 10_000_000

def _layers(value: Any) -> list[int]:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"must be a list of layer sizes, got {value!r}")
    size = Rule("integer", gt=0)
    out = []
    for i, n in enumerate(value):
        try:
            out.append(size.read(n))
        except ConfigError as exc:
            raise exc.within(f"[{i}]") from None
    return out


def _net_arch(value: Any) -> list[int] | dict[str, list[int]]:
    """A list: the policy and the value function have the same hidden layers; a table
    ``{pi = [...], vf = [...]}``: each its own (``[]`` = linear in the normalised observation)."""
    if not isinstance(value, dict):
        return _layers(value)
    check_keys(value, ("pi", "vf"))
    out = {}
    for key, layers in value.items():
        try:
            out[key] = _layers(layers)
        except ConfigError as exc:
            raise exc.within(key) from None
    return out


@dataclass(frozen=True)
class PPOParams(Section):
    """The ``[ppo]`` table: stable-baselines3 PPO's hyperparameters and what this trainer adds."""

    total_timesteps: int = integer(1_000_000, gt=0)  # env steps the model has at the end
    num_envs: int = integer(64, gt=0)
    n_steps: int = integer(128, gt=0)  # steps per env per rollout
    batch_size: int = integer(4096, gt=0)
    n_epochs: int = integer(5, gt=0)
    learning_rate: float = number(3e-4, gt=0.0)
    gamma: float = number(0.99, gt=0.0, le=1.0)
    gae_lambda: float = number(0.95, ge=0.0, le=1.0)
    clip_range: float = number(0.2, gt=0.0)
    ent_coef: float = number(0.0, ge=0.0)
    vf_coef: float = number(0.5, ge=0.0)
    max_grad_norm: float = number(0.5, gt=0.0)
    normalize_advantage: bool = flag(True)
    log_std_init: float = number(-1.0)
    # generalised state-dependent exploration (gSDE): noise that is a function of the state, redrawn
    # every sde_sample_freq steps (-1: once per rollout), instead of white noise at every step
    use_sde: bool = flag(False)
    sde_sample_freq: int = integer(-1, ge=-1)
    net_arch: list[int] | dict[str, list[int]] = custom(_net_arch, default_factory=lambda: [64, 64])
    device: str = text("cpu")
    # env-steps at the start during which only the value function learns (the policy stays the
    # initial one: a near-zero residual, or exactly the paper's controller with zero_init_action),
    # so the first policy updates follow a fitted critic instead of an untrained one
    critic_warmup_steps: int = integer(0, ge=0)
    # start the policy's mean action at exactly 0 (the action layer's weights and bias zeroed; SB3
    # starts them small, not zero): in residual mode the initial policy is the paper's controller
    zero_init_action: bool = flag(False)
    # the policy sees the last k (normalised) observations: memory a feedforward net lacks, e.g. to
    # integrate an error as the paper's controller with integral action does; 1 = the current only
    frame_stack: int = integer(1, gt=0)


@dataclass(frozen=True)
class RunParams(Section):
    """The ``[run]`` table: seed, evaluation and checkpoint intervals (env steps), the run's name."""

    seed: int = integer(0, ge=0)
    eval_every: int = integer(100_000, gt=0)
    eval_episodes: int = integer(64, gt=0)
    checkpoint_every: int = integer(250_000, gt=0)
    name: str | None = text(None, optional=True)  # None: the config file's stem without "train_"


def _env_table(value: Any) -> dict:
    """The ``[env]`` table: TetheredHover keywords (and ``config``); their values are read by the env."""
    from tmav_gym.envs import DEFAULTS as ENV_DEFAULTS

    if not isinstance(value, dict):
        raise ConfigError(f"must be a table, got {value!r}")
    check_keys(value, ["config", *ENV_DEFAULTS])
    return dict(value)


@dataclass(frozen=True)
class TrainConfig(Section):
    env: dict = custom(_env_table, default_factory=dict)
    ppo: PPOParams = table(PPOParams)
    run: RunParams = table(RunParams)


def load_train_config(path: str | Path) -> dict:
    """``[env]`` (TetheredHover keywords), ``[ppo]`` and ``[run]`` tables as dicts. An unknown section
    or key, a value of the wrong kind or a bad env value raises ``ConfigError`` naming the file and
    the key's path (``FILE: ppo.batch_size: must be > 0, got 0``)."""
    from tmav_gym.envs._settings import build_settings

    cfg = load(TrainConfig, path)
    try:  # the env's own checks of its values, before anything is trained or written
        build_settings(**cfg.env)
    except ConfigError as exc:
        raise (exc if exc.source else exc.within("env").in_file(path)) from None
    run = dataclasses.asdict(cfg.run)
    run["name"] = run["name"] or Path(path).stem.removeprefix("train_")
    return {"env": dict(cfg.env), "ppo": dataclasses.asdict(cfg.ppo), "run": run}


CHECKPOINT = re.compile(r"ppo_(\d+)_steps\.zip")  # CheckpointCallback's names, beside ppo_vecnormalize_N_steps.pkl


def resume_files(path: str | Path) -> tuple[Path, Path, Path | None]:
    """The model, its normalisation statistics and the record.json with the earlier evaluations
    (None when the run never wrote one) of a policy directory, its model.zip, or a checkpoint."""
    model = Path(path) / "model.zip" if Path(path).is_dir() else Path(path)
    checkpoint = CHECKPOINT.fullmatch(model.name)
    if checkpoint:
        stats = model.with_name(f"ppo_vecnormalize_{checkpoint[1]}_steps.pkl")
        record = model.parent.parent / "record.json" if model.parent.name == "checkpoints" else None
        needed = [model, stats]
    else:
        stats, record = model.with_name("vecnormalize.pkl"), model.with_name("record.json")
        needed = [model, stats, record]
    missing = [str(f) for f in needed if not f.exists()]
    if missing:
        raise FileNotFoundError(f"--resume {path}: missing {', '.join(missing)}; resume from a policy directory, "
                                "its model.zip or a checkpoint DIR/checkpoints/ppo_N_steps.zip")
    return model, stats, record if record is not None and record.exists() else None


def make_vec_env(num_envs: int, env_kwargs: dict, seed: int):
    from tmav_gym.envs import TetheredHoverSB3VecEnv

    vec = TetheredHoverSB3VecEnv(num_envs=num_envs, **env_kwargs)
    vec.seed(seed)
    return vec


def stack_frames(norm, frame_stack: int):
    """What the model sees: the normalised observations, the last ``frame_stack`` of them side by side.
    Stacked after normalising, so that the statistics keep the env's layout (vecnormalize.pkl loads
    onto the bare env) and a reset stack's zeros are the observations' means."""
    from stable_baselines3.common.vec_env import VecFrameStack

    return VecFrameStack(norm, n_stack=frame_stack) if frame_stack > 1 else norm


def evaluate_rms(model, norm, env_kwargs: dict, episodes: int, seed: int, frame_stack: int) -> dict:
    """Deterministic episodes on seeds seed .. seed+episodes-1; mean episode RMS error (eq 26)."""
    from stable_baselines3.common.vec_env import VecNormalize

    vec = make_vec_env(episodes, env_kwargs, seed)
    ev = VecNormalize(vec, training=False, norm_reward=False)
    ev.obs_rms = norm.obs_rms  # same statistics as training, frozen
    ev = stack_frames(ev, frame_stack)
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


def plot_learning_curve(out: Path, name: str, evaluations: list[dict], baseline_rms: float | None,
                        baseline_label: str = "paper's controller") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    steps = [e["timesteps"] for e in evaluations]
    ax.plot(steps, [e["rms_mean"] for e in evaluations], "o-", label="PPO (deterministic)")
    if baseline_rms is not None:
        ax.axhline(baseline_rms, color="k", ls="--", label=baseline_label)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("mean episode RMS error, eq 26 (m)")
    ax.set_title(f"{name}: validation winds")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png")
    plt.close(fig)


def train(config_path: str, out: str | None = None, timesteps: int | None = None, resume: str | None = None,
          force: bool = False, progress_bar: bool = True, verbose: int = 0) -> Path | None:
    """Train and save the policy directory; return it, or None when the resumed model already has
    the steps asked for. Ctrl-C saves the directory, then raises KeyboardInterrupt again. A mistake
    in what it is given raises one of ``USER_ERRORS`` before anything is written."""
    require_train_extra("stable_baselines3", "tensorboard", "tqdm", "rich")
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import VecNormalize

    # 1. config, what to resume from, and an output directory that holds no other run
    cfg = load_train_config(config_path)
    env_kwargs, hp, run = cfg["env"], cfg["ppo"], cfg["run"]
    if timesteps is not None:
        hp["total_timesteps"] = int(timesteps)
    out_dir = Path(out or Path("runs") / run["name"])
    if resume is not None:
        model_path, stats_path, record_path = resume_files(resume)
    # resuming a policy directory into itself replaces it by its own continuation
    in_place = resume is not None and (out_dir / "model.zip").resolve() == model_path.resolve()
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (force or in_place):
        raise FileExistsError(f"{out_dir} already holds files: give another --out, or --force to overwrite them")

    # 2. the batched env, with observation and reward normalisation (and the frame stack, in 3.)
    vec = make_vec_env(hp["num_envs"], env_kwargs, TRAIN_SEED_BASE * run["seed"])

    # 3. PPO: new, or resumed with its steps, statistics and the evaluations made up to its steps
    earlier: list[dict] = []
    if resume is not None:
        record = read_record(record_path) if record_path else None
        if record:
            check_layout(record, vec)
        norm = load_normalization(stats_path, vec)
        model = load_model(model_path, env=stack_frames(norm, hp["frame_stack"]), device=hp["device"],
                           tensorboard_log=str(out_dir / "tb"))
        if record:
            earlier = [e for e in record["evaluations"] if e["timesteps"] <= model.num_timesteps]
    else:
        norm = VecNormalize(vec, norm_obs=True, norm_reward=True, gamma=hp["gamma"])
        ppo_kwargs = {k: hp[k] for k in ("n_steps", "batch_size", "n_epochs", "learning_rate", "gamma", "gae_lambda",
                                         "clip_range", "ent_coef", "vf_coef", "max_grad_norm",
                                         "normalize_advantage", "use_sde", "sde_sample_freq")}
        # net_arch: a list gives the policy and the value function the same hidden layers; a table
        # {pi = [...], vf = [...]} gives each its own ([] = linear in the normalised observation)
        arch = hp["net_arch"]
        net_arch = {k: list(v) for k, v in arch.items()} if isinstance(arch, dict) else list(arch)
        policy_kwargs = {"net_arch": net_arch, "log_std_init": hp["log_std_init"]}
        model = PPO("MlpPolicy", stack_frames(norm, hp["frame_stack"]), policy_kwargs=policy_kwargs, seed=run["seed"],
                    device=hp["device"], tensorboard_log=str(out_dir / "tb"), verbose=verbose, **ppo_kwargs)
        if hp["zero_init_action"]:
            with torch.no_grad():
                model.policy.action_net.weight.zero_()
                model.policy.action_net.bias.zero_()
    remaining = hp["total_timesteps"] - model.num_timesteps  # only a resumed model can have them all
    if remaining <= 0:
        print(f"{resume}: the model already has {model.num_timesteps} steps, {hp['total_timesteps']} asked "
              f"(--timesteps is the total): nothing to train")
        return None
    out_dir.mkdir(parents=True, exist_ok=True)
    if Path(config_path).resolve() != (out_dir / "config.toml").resolve():
        shutil.copyfile(config_path, out_dir / "config.toml")

    # 4. callbacks: evaluation on validation seeds (logged and kept), checkpoints with normalisation
    evaluations = list(earlier)
    # wall_s: seconds since the first run started (resumed from a checkpoint: as of its last evaluation before)
    wall_before = earlier[-1]["wall_s"] if earlier else 0.0

    class Evaluate(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_at = earlier[-1]["timesteps"] + run["eval_every"] if earlier else 0

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_at:
                self.next_at = self.num_timesteps + run["eval_every"]
                res = evaluate_rms(self.model, norm, env_kwargs, run["eval_episodes"], VALIDATION_SEED,
                                   hp["frame_stack"])
                res["timesteps"] = int(self.num_timesteps)
                res["wall_s"] = wall_before + time.perf_counter() - t_start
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

    # 5. learn the remaining steps (Ctrl-C keeps what was learnt)
    t_start = time.perf_counter()
    interrupted = False
    try:
        model.learn(remaining, callback=callbacks, progress_bar=progress_bar,
                    reset_num_timesteps=resume is None, tb_log_name="ppo")
    except KeyboardInterrupt:
        interrupted = True
        print("\ninterrupted: saving the current policy", file=sys.stderr)
    wall = time.perf_counter() - t_start

    # 6. save the policy directory
    model.save(out_dir / "model.zip")
    norm.save(str(out_dir / "vecnormalize.pkl"))
    final = evaluate_rms(model, norm, env_kwargs, run["eval_episodes"], VALIDATION_SEED, hp["frame_stack"])
    final["timesteps"] = int(model.num_timesteps)
    final["wall_s"] = wall_before + wall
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
        "frame_stack": hp["frame_stack"],  # the model's input: this many observations of obs_names
        "ppo": hp,
        "seed": run["seed"],
        "timesteps": int(model.num_timesteps),
        "wall_seconds": round(wall_before + wall, 1),
        "interrupted": interrupted,
        "resumed_from": None if resume is None else str(resume),
        "machine": {"cpu": _cpu(), "cores": os.cpu_count(), "python": platform.python_version()},
        # paper_rms_mean: zero residual, i.e. the residual's base (residual_base; the paper's by default)
        "validation": {"seed": VALIDATION_SEED, "episodes": run["eval_episodes"], "paper_rms_mean": baseline,
                       "residual_base": s.residual_base},
        "evaluations": evaluations,
    })
    base = "paper's controller" if s.residual_base == "paper" else s.residual_base
    plot_learning_curve(out_dir, run["name"], evaluations, baseline, base)
    print(f"saved {out_dir} ({model.num_timesteps} steps, {wall:.0f} s; validation RMS {final['rms_mean']:.4f} m, "
          f"{base} {baseline:.4f} m)")
    if interrupted:
        raise KeyboardInterrupt  # the caller still learns that training was stopped
    return out_dir


def evaluate_baseline(env_kwargs: dict, episodes: int) -> float:
    """Zero residual on the validation seeds: the paper's controller, or the env's ``residual_base``."""
    kw = dict(env_kwargs, action_mode="residual")
    vec = make_vec_env(episodes, kw, VALIDATION_SEED)
    vec.reset()
    rms = np.full(episodes, np.nan)
    while np.isnan(rms).any():
        _, _, dones, infos = vec.step(np.zeros((episodes, *vec.action_space.shape)))
        for i in np.flatnonzero(dones & np.isnan(rms)):
            rms[i] = infos[i]["episode_rms_error"]
    return float(rms.mean())


def _cpu() -> str:
    from tmav_gym.machine import cpu_name

    return cpu_name()


SHIPPED_FILES = ("model.zip", "vecnormalize.pkl", "record.json", "config.toml", "learning_curve.png")


def ship(run_dir: str | Path, dest: str | Path) -> Path:
    """Copy a trained policy's files (no logs, no checkpoints) to ``dest``, over what is there."""
    dest = Path(dest)
    if dest.resolve() == Path(run_dir).resolve():  # trained into its shipped place already
        return dest
    dest.mkdir(parents=True, exist_ok=True)
    for f in SHIPPED_FILES:
        shutil.copyfile(Path(run_dir) / f, dest / f)
    return dest


def cli(argv: list[str] | None = None) -> int:
    """``tmav train CONFIG [options]``."""
    parser = argparse.ArgumentParser(prog="tmav train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        out = train(args.config, out=args.out, timesteps=args.timesteps, resume=args.resume, force=args.force,
                    progress_bar=not args.no_progress)
        if out is not None and args.ship:
            print(f"shipped to {ship(out, args.ship)}")
    except USER_ERRORS as exc:
        print(f"tmav train: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # the policy directory is saved (not shipped)
        return 130  # 128 + SIGINT, as a shell reports a Ctrl-C
    return 0


def positive_int(text: str) -> int:
    """argparse type: an integer > 0 (``1_000_000`` as in the configs)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("config", help="a training config, e.g. configs/train_residual_tethered.toml")
    ap.add_argument("--out", help="output directory (default runs/NAME); refused if it holds files, unless --force "
                                  "or it is the policy directory given to --resume")
    ap.add_argument("--force", action="store_true", help="train into --out even if it holds files (they are overwritten)")
    ap.add_argument("--timesteps", type=positive_int, metavar="N",
                    help="the TOTAL number of environment steps the model has at the end (default [ppo] "
                         "total_timesteps); with --resume only the remainder is trained, none if the model has N already")
    ap.add_argument("--resume", metavar="RUN",
                    help="continue from a policy directory (what Ctrl-C saves), its model.zip, or a checkpoint "
                         "DIR/checkpoints/ppo_N_steps.zip; record.json keeps the earlier evaluations")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--ship", metavar="DIR", help="also copy the policy files to DIR (e.g. agents/policies/NAME), "
                                                 "over a policy shipped there")


if __name__ == "__main__":
    raise SystemExit(cli())
