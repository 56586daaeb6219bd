"""Compare the paper's controller, the stronger classical baseline and PPO policies on RMS error.

    tmav evaluate                                   # the shipped policies, free and tethered, every task
    tmav evaluate --policies paper paper+I+FF agents/policies/residual_tethered --json
    tmav evaluate --tasks wind_rejection turbulence
    python agents/evaluate.py --random-episodes 100 --paper-episodes 16

Tasks (``--tasks``, default all; the same episodes for every policy: seeds fix the wind, the
target and the start):
- ``hover``: the env's default episode (``TetheredHover-v0``), in two wind sets:
  ``paper``, the paper's four cases, X wind at 0.5 Hz of 3, 5, 7, 9 m/s, ``--paper-episodes``
  starts per amplitude (seeded start offsets, as in the env's default start); and ``random``,
  ``--random-episodes`` random sinusoidal winds (the env's default distribution);
- ``wind_rejection``, ``turbulence``, ``recovery``: the registered tasks (``tmav_gym.TASKS``, e.g.
  ``TetheredWindRejection-v0``), ``--random-episodes`` episodes each; a policy trained on the
  default episodes plays them as they are (how it generalises).
The random winds and the tasks draw from test seed blocks disjoint from every training and
validation seed (``train_ppo.py``); ``--split validation`` plays validation blocks instead, to
choose among trained policies (a shipped seed, a variant) without the test seeds.

Configurations (``--configs``): free and tethered. A saved policy runs in the one it was trained
for; named in ``--policies`` with a ``--configs`` it was not trained for, it is refused.

Per (policy, configuration, task, wind set, amplitude): mean episode RMS error (eq 26) with a
95 % confidence interval (1.96 standard errors), 90th percentile, failure rate (episodes that
terminated: crash, out of bounds, non-finite), ``thrust_mean`` (N: |thrust_vector|, the saturated
command, averaged over each episode's steps, then over the episodes) and ``saturation`` (the
fraction of an episode's steps whose command is at a limit: |thrust| at f_min or f_max, or its
tilt from vertical at phi_max, each within 1e-6 relative; averaged over the episodes). Episodes
run batched; results are deterministic for a given seed list. Writes a CSV and a PNG; ``--json``
prints ``{"results": [{"policy", "config", "task", "wind_set", "wind_amplitude", "rms_mean",
"rms_ci95", "rms_p90", "failure_rate", "episodes", "thrust_mean", "saturation"}, ...]}`` on stdout
(``wind_set`` of a task: "random", or "none" for recovery; ``wind_amplitude`` None).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tmav_gym import TASKS
from tmav_gym.physics.params import C_F_MAX, C_F_MIN, C_PHI_MAX

try:
    from agents.policy import USER_ERRORS, PolicyError, load_policy
    from agents.train_ppo import TEST_SEED, VALIDATION_SEED, positive_int
except ImportError:  # run as a script: python agents/evaluate.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from agents.policy import USER_ERRORS, PolicyError, load_policy
    from agents.train_ppo import TEST_SEED, VALIDATION_SEED, positive_int

SHIPPED = Path(__file__).resolve().parent / "policies"
PAPER_AMPLITUDES = (3.0, 5.0, 7.0, 9.0)
PAPER_SEED = TEST_SEED + 500_000  # start offsets for the paper's cases
TASK_SEED = TEST_SEED + 1_000_000  # the tasks' episodes
# (random winds of hover, the paper's cases, the tasks) per split: ``--split validation`` chooses
# among trained policies without touching the test seeds; its tasks are the episodes ``tmav train``
# validates on (VALIDATION_SEED), its hover blocks sit after them
SEED_BLOCKS = {"test": (TEST_SEED, PAPER_SEED, TASK_SEED),
               "validation": (VALIDATION_SEED + 1_000_000, VALIDATION_SEED + 500_000, VALIDATION_SEED)}
HOVER = "hover"  # the env's default episode: the paper's cases and the random winds
TASK_NAMES = (HOVER, *TASKS)
SATURATION_RTOL = 1e-6  # a command this close (relative) to a limit counts as saturated


@dataclass
class Episodes:
    """Per-episode results of one batch: RMS error (m), failed, mean |thrust| (N), saturated fraction."""

    rms: np.ndarray
    failed: np.ndarray
    thrust_mean: np.ndarray
    saturation: np.ndarray


def saturated(thrust: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Which (N, 3) saturated commands are at a limit: |T| at f_min or f_max, or tilt at phi_max."""
    f = np.linalg.norm(thrust, axis=1)
    tilt = np.arctan2(np.hypot(thrust[:, 0], thrust[:, 1]), thrust[:, 2])
    return ((f <= c[C_F_MIN] * (1.0 + SATURATION_RTOL)) | (f >= c[C_F_MAX] * (1.0 - SATURATION_RTOL))
            | (tilt >= c[C_PHI_MAX] * (1.0 - SATURATION_RTOL)))


# keywords that define the episode (the task's), never taken from the env a policy was trained in
EPISODE_KEYS = ("target", "target_range", "wind", "turbulence", "start", "start_position_noise",
                "start_velocity_noise", "episode_seconds")


def play_episodes(policy, config: str, env_kwargs: dict, seed: int, episodes: int) -> Episodes:
    """``episodes`` episodes on seeds seed, seed+1, ... of the env with ``env_kwargs`` (the episode's
    keywords; the env's defaults for the others of ``EPISODE_KEYS``) on top of the policy's own
    keywords (its action mode, observation, ...; a policy trained on a task keeps none of its episodes)."""
    from tmav_gym.envs import TetheredHoverSB3VecEnv

    kwargs = {k: v for k, v in policy.env_kwargs.items() if k not in EPISODE_KEYS}
    kwargs.update(env_kwargs, tethered=(config == "tethered"))
    vec = TetheredHoverSB3VecEnv(num_envs=episodes, **kwargs)
    vec.seed(seed)
    policy.start(vec)
    c = vec.settings.c
    obs = vec.reset()
    rms = np.full(episodes, np.nan)
    failed = np.zeros(episodes, dtype=bool)
    thrust_sum = np.zeros(episodes)
    saturated_steps = np.zeros(episodes)
    steps = np.zeros(episodes)
    dones = None
    while np.isnan(rms).any():
        running = np.isnan(rms)
        obs, _, dones, infos = vec.step(policy.act(vec, obs, dones))
        thrust = vec.last_info["thrust_vector"]  # this step's, read before the finished envs reset
        thrust_sum += np.where(running, np.linalg.norm(thrust, axis=1), 0.0)
        saturated_steps += running & saturated(thrust, c)
        steps += running
        for i in np.flatnonzero(dones & running):
            rms[i] = infos[i]["episode_rms_error"]
            failed[i] = not infos[i]["TimeLimit.truncated"]
    return Episodes(rms, failed, thrust_sum / steps, saturated_steps / steps)


def run_episodes(policy, config: str, wind, seed: int, episodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Episode RMS errors and failure flags of ``episodes`` default episodes with wind ``wind``."""
    ep = play_episodes(policy, config, {"wind": wind}, seed, episodes)
    return ep.rms, ep.failed


def summarise(rms: np.ndarray, failed: np.ndarray) -> dict:
    n = len(rms)
    sd = float(np.std(rms, ddof=1)) if n > 1 else 0.0
    return {
        "rms_mean": float(np.mean(rms)),
        "rms_ci95": 1.96 * sd / math.sqrt(n),
        "rms_p90": float(np.percentile(rms, 90)),
        "failure_rate": float(np.mean(failed)),
        "episodes": n,
    }


def planned_runs(policies: list[str] | None = None, configs: list[str] | None = None) -> list[tuple]:
    """The (policy, configuration) pairs to run, every policy loaded first so that a bad one is said
    before any episode runs. ``policies`` None: both baselines and the shipped policies. A saved
    policy runs in the configuration it was trained for; one named in ``policies`` and asked for
    another named in ``configs`` raises ``PolicyError``. ``configs`` None: free and tethered."""
    shipped = [str(r.parent) for r in sorted(SHIPPED.glob("*/record.json"))]
    loaded = [load_policy(s) for s in (policies if policies is not None else ["paper", "paper+I+FF", *shipped])]
    runs = []
    for config in configs if configs is not None else ("free", "tethered"):
        for policy in loaded:
            if policy.trained_for in (None, config):
                runs.append((policy, config))
            elif policies is not None and configs is not None:
                raise PolicyError(f"policy {policy.name!r} ({policy.path}) was trained {policy.trained_for}, "
                                  f"not {config}: evaluate it with --configs {policy.trained_for}")
    return runs


def row(policy, config: str, task: str, wind_set: str, amplitude: float | None, ep: Episodes) -> dict:
    return {"policy": policy.name, "config": config, "task": task, "wind_set": wind_set, "wind_amplitude": amplitude,
            **summarise(ep.rms, ep.failed), "thrust_mean": float(np.mean(ep.thrust_mean)),
            "saturation": float(np.mean(ep.saturation))}


def evaluate(policies: list[str] | None = None, configs: list[str] | None = None, paper_episodes: int = 16,
             random_episodes: int = 100, tasks: list[str] | None = None, split: str = "test") -> list[dict]:
    """Results of the runs ``planned_runs(policies, configs)``, configuration by configuration, on
    ``tasks`` (names of ``TASK_NAMES``; None: all). ``random_episodes`` per task and for the random
    winds of ``hover``; ``split``: the seed blocks of ``SEED_BLOCKS`` ("test" or "validation")."""
    tasks = TASK_NAMES if tasks is None else tasks
    random_seed, paper_seed, task_seed = SEED_BLOCKS[split]
    results = []
    for policy, config in planned_runs(policies, configs):
        if HOVER in tasks:
            for amp in PAPER_AMPLITUDES:
                ep = play_episodes(policy, config, {"wind": f"paper-{amp:g}"}, paper_seed, paper_episodes)
                results.append(row(policy, config, HOVER, "paper", amp, ep))
            ep = play_episodes(policy, config, {"wind": "random"}, random_seed, random_episodes)
            results.append(row(policy, config, HOVER, "random", None, ep))
        for task in (t for t in TASKS if t in tasks):
            ep = play_episodes(policy, config, TASKS[task], task_seed, random_episodes)
            wind_set = "none" if TASKS[task].get("wind") == "none" else "random"
            results.append(row(policy, config, task, wind_set, None, ep))
    return results


def print_table(results: list[dict]) -> None:
    print(f"{'config':<9}{'task':<15}{'wind':<8}{'amp m/s':>8}  {'policy':<22}{'RMS mean (m)':>14}{'95% CI':>9}"
          f"{'p90':>9}{'fail':>7}{'thrust N':>10}{'sat':>7}")
    for r in results:
        amp = "-" if r["wind_amplitude"] is None else f"{r['wind_amplitude']:g}"
        print(f"{r['config']:<9}{r['task']:<15}{r['wind_set']:<8}{amp:>8}  {r['policy']:<22}{r['rms_mean']:>14.4f}"
              f"{r['rms_ci95']:>9.4f}{r['rms_p90']:>9.4f}{100 * r['failure_rate']:>6.0f}%{r['thrust_mean']:>10.2f}"
              f"{100 * r['saturation']:>6.1f}%")


def write_csv(results: list[dict], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(results[0]))
        w.writeheader()
        w.writerows(results)


def plot(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def group(r: dict) -> tuple:
        return r["task"], r["wind_set"], r["wind_amplitude"]

    def label(g: tuple) -> str:
        task, wind_set, amp = g
        if task != HOVER:
            return task.replace("_", " ")
        return f"{amp:g} m/s" if wind_set == "paper" else "random"

    configs = sorted({r["config"] for r in results})
    fig, axes = plt.subplots(1, len(configs), figsize=(7 * len(configs), 4), dpi=110, squeeze=False)
    for ax, config in zip(axes[0], configs):
        rows = [r for r in results if r["config"] == config]
        names = list(dict.fromkeys(r["policy"] for r in rows))
        groups = list(dict.fromkeys(group(r) for r in rows))
        width = 0.8 / len(names)
        for k, name in enumerate(names):
            vals, errs = [], []
            for g in groups:
                r = next(r for r in rows if r["policy"] == name and group(r) == g)
                vals.append(r["rms_mean"])
                errs.append(r["rms_ci95"])
            ax.bar(np.arange(len(groups)) + (k - (len(names) - 1) / 2) * width, vals, width, yerr=errs, label=name, capsize=2)
        ax.set_xticks(np.arange(len(groups)), [label(g) for g in groups], fontsize=8)
        ax.set_yscale("log")  # a failing policy sits metres above the rest
        ax.set_ylabel("mean episode RMS error, eq 26 (m, log scale)")
        ax.set_title(f"{config}: paper's cases, held-out random winds and the tasks")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def cli(argv: list[str] | None = None) -> int:
    """``tmav evaluate [options]``."""
    parser = argparse.ArgumentParser(prog="tmav evaluate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        results = evaluate(args.policies, args.configs, args.paper_episodes, args.random_episodes, args.tasks, args.split)
    except USER_ERRORS as exc:
        print(f"tmav evaluate: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    write_csv(results, out / "evaluation.csv")
    plot(results, out / "evaluation.png")
    if args.json:
        print(json.dumps({"results": results}, indent=2))
    else:
        print_table(results)
        print(f"\nwrote {out / 'evaluation.csv'} and {out / 'evaluation.png'}")
    return 0


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--policies", nargs="+", help="paper, paper+I+FF, paper+I+FF-tuned and/or saved policy directories (default: both baselines and the shipped policies)")
    ap.add_argument("--configs", nargs="+", choices=["free", "tethered"],
                    help="default: both, each saved policy in the one it was trained for; a policy named in --policies "
                         "and trained for another configuration than one named here is refused")
    ap.add_argument("--paper-episodes", type=positive_int, default=16, help="episodes per paper amplitude")
    ap.add_argument("--random-episodes", type=positive_int, default=100,
                    help="held-out random winds of the hover task, and episodes of each other task")
    ap.add_argument("--tasks", nargs="+", choices=TASK_NAMES,
                    help="default: all; hover is the default episode (the paper's cases and the random winds)")
    ap.add_argument("--split", choices=list(SEED_BLOCKS), default="test",
                    help="seed blocks: test (default; what is reported) or validation (to choose among trained policies)")
    ap.add_argument("--out", default="out/evaluate")
    ap.add_argument("--json", action="store_true")


if __name__ == "__main__":
    raise SystemExit(cli())
