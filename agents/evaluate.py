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
"rms_ci95", "rms_p90", "failure_rate", "episodes", "thrust_mean", "saturation", "drum",
"tension_max", "anchor_tension_max", "slack_fraction", "height_error_mean"}, ...]}`` on stdout
(``wind_set`` of a task: "random", or "none" for recovery; ``wind_amplitude`` None). The last
five: how the drum ran ("fixed": the fixed-length tether; "length", "tension": a winch law;
"learned"), the largest tension per episode at the vehicle and at the anchor (N, averaged over the
episodes; a slack line snapping taut shows here), the share of steps with a slack top element,
and the mean height error e_z (m; the tether's pull shows as a sag).

Winch tasks (``tmav_gym.WINCH_TASKS``, tethered only): the policies that drive the drum (the
classical winch policies of ``agents.policy.WINCH_POLICIES``, e.g. ``paper+I+FF+tension``, and
PPO policies trained with ``winch=True``) play them as they are; every other policy plays the same
episodes (seeds) with the fixed 10 m tether, except ``winch_reach``, whose targets it cannot reach.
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

from tmav_gym import TASKS, WINCH_TASKS
from tmav_gym.physics.params import C_F_MAX, C_F_MIN, C_PHI_MAX

try:
    from agents.policy import USER_ERRORS, WINCH_POLICIES, PolicyError, load_policy
    from agents.train_ppo import TEST_SEED, VALIDATION_SEED, positive_int
except ImportError:  # run as a script: python agents/evaluate.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from agents.policy import USER_ERRORS, WINCH_POLICIES, PolicyError, load_policy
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
TASK_NAMES = (HOVER, *TASKS, *WINCH_TASKS)
SATURATION_RTOL = 1e-6  # a command this close (relative) to a limit counts as saturated


@dataclass
class Episodes:
    """Per-episode results of one batch: RMS error (m), failed, mean |thrust| (N), saturated fraction."""

    rms: np.ndarray
    failed: np.ndarray
    thrust_mean: np.ndarray
    saturation: np.ndarray
    tension_max: np.ndarray  # N, the largest tension at the vehicle in the episode
    anchor_tension_max: np.ndarray  # N, the largest at the anchor (the drum's load cell with a winch)
    slack: np.ndarray  # the fraction of steps with no tension at the vehicle (a slack top element)
    height_error: np.ndarray  # m, mean e_z = z - z_d (negative: below the target, e.g. the tether's pull)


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
    tension_max = np.zeros(episodes)
    anchor_max = np.zeros(episodes)
    slack_steps = np.zeros(episodes)
    ez_sum = np.zeros(episodes)
    dones = None
    while np.isnan(rms).any():
        running = np.isnan(rms)
        obs, _, dones, infos = vec.step(policy.act(vec, obs, dones))
        info = vec.last_info  # this step's, read before the finished envs reset
        thrust = info["thrust_vector"]
        thrust_sum += np.where(running, np.linalg.norm(thrust, axis=1), 0.0)
        saturated_steps += running & saturated(thrust, c)
        tension = info["tether_tension"]
        tension_max = np.where(running, np.maximum(tension_max, tension), tension_max)
        anchor_max = np.where(running, np.maximum(anchor_max, info["anchor_tension"]), anchor_max)
        slack_steps += running & (tension <= 0.0)
        ez_sum += np.where(running, info["position_error"][:, 2], 0.0)
        steps += running
        for i in np.flatnonzero(dones & running):
            rms[i] = infos[i]["episode_rms_error"]
            failed[i] = not infos[i]["TimeLimit.truncated"]
    slack = slack_steps / steps if kwargs.get("tethered", True) else np.zeros(episodes)
    return Episodes(rms, failed, thrust_sum / steps, saturated_steps / steps, tension_max, anchor_max, slack,
                    ez_sum / steps)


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
    before any episode runs. ``policies`` None: the classical laws and the shipped policies. A saved
    policy runs in the configuration it was trained for; one named in ``policies`` and asked for
    another named in ``configs`` raises ``PolicyError``. ``configs`` None: free and tethered."""
    shipped = [str(r.parent) for r in sorted(SHIPPED.glob("*/record.json"))]
    defaults = ["paper", "paper+I+FF", "paper+I+FF+DOB", *WINCH_POLICIES, *shipped]
    loaded = [load_policy(s) for s in (policies if policies is not None else defaults)]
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
            "saturation": float(np.mean(ep.saturation)), "drum": drum_of(policy),
            "tension_max": float(np.mean(ep.tension_max)), "anchor_tension_max": float(np.mean(ep.anchor_tension_max)),
            "slack_fraction": float(np.mean(ep.slack)),
            "height_error_mean": float(np.mean(ep.height_error))}


def drives_winch(policy) -> bool:
    return bool(policy.env_kwargs.get("winch", False))


def drum_of(policy) -> str:
    """How a row's drum was run: "fixed" (no winch: the fixed-length tether), a winch law's name,
    or "learned" (a PPO policy commanding the drum)."""
    if not drives_winch(policy):
        return "fixed"
    return getattr(policy, "law", "learned")


def task_episode(policy, task: str) -> dict | None:
    """The keywords of ``task``'s episodes for ``policy``: a winch task's as they are for a policy that
    drives the drum; for any other, the same episodes with the fixed-length tether (None where the
    fixed tether cannot reach the targets: ``winch_reach``). A policy that drives the drum plays no
    fixed-length task (None)."""
    if task in WINCH_TASKS:
        if drives_winch(policy):
            return WINCH_TASKS[task]
        if task == "winch_reach":
            return None
        return {k: v for k, v in WINCH_TASKS[task].items() if k != "winch"}
    return None if drives_winch(policy) else TASKS[task]


def evaluate(policies: list[str] | None = None, configs: list[str] | None = None, paper_episodes: int = 16,
             random_episodes: int = 100, tasks: list[str] | None = None, split: str = "test") -> list[dict]:
    """Results of the runs ``planned_runs(policies, configs)``, configuration by configuration, on
    ``tasks`` (names of ``TASK_NAMES``; None: all). ``random_episodes`` per task and for the random
    winds of ``hover``; ``split``: the seed blocks of ``SEED_BLOCKS`` ("test" or "validation")."""
    tasks = TASK_NAMES if tasks is None else tasks
    random_seed, paper_seed, task_seed = SEED_BLOCKS[split]
    results = []
    for policy, config in planned_runs(policies, configs):
        if HOVER in tasks and not drives_winch(policy):
            for amp in PAPER_AMPLITUDES:
                ep = play_episodes(policy, config, {"wind": f"paper-{amp:g}"}, paper_seed, paper_episodes)
                results.append(row(policy, config, HOVER, "paper", amp, ep))
            ep = play_episodes(policy, config, {"wind": "random"}, random_seed, random_episodes)
            results.append(row(policy, config, HOVER, "random", None, ep))
        for task in (t for t in (*TASKS, *WINCH_TASKS) if t in tasks):
            kwargs = task_episode(policy, task)
            if kwargs is None or (task in WINCH_TASKS and config != "tethered"):
                continue
            ep = play_episodes(policy, config, kwargs, task_seed, random_episodes)
            wind_set = "none" if kwargs.get("wind") == "none" else "random"
            results.append(row(policy, config, task, wind_set, None, ep))
    return results


def print_table(results: list[dict]) -> None:
    pw = max([22, *(len(r["policy"]) + 2 for r in results)])  # the policy column fits the longest name
    print(f"{'config':<9}{'task':<21}{'wind':<8}{'amp m/s':>8}  {'policy':<{pw}}{'drum':<8}{'RMS mean (m)':>13}"
          f"{'95% CI':>9}{'p90':>9}{'fail':>7}{'thrust N':>10}{'sat':>7}{'T max N':>9}{'T0 max':>8}{'slack':>7}{'e_z m':>8}")
    for r in results:
        amp = "-" if r["wind_amplitude"] is None else f"{r['wind_amplitude']:g}"
        print(f"{r['config']:<9}{r['task']:<21}{r['wind_set']:<8}{amp:>8}  {r['policy']:<{pw}}{r['drum']:<8}"
              f"{r['rms_mean']:>13.4f}{r['rms_ci95']:>9.4f}{r['rms_p90']:>9.4f}{100 * r['failure_rate']:>6.0f}%"
              f"{r['thrust_mean']:>10.2f}{100 * r['saturation']:>6.1f}%{r['tension_max']:>9.1f}"
              f"{r['anchor_tension_max']:>8.1f}"
              f"{100 * r['slack_fraction']:>6.1f}%{r['height_error_mean']:>8.3f}")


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
            for g in groups:  # a policy without a row in a group (a winch law off the winch tasks) gets no bar
                r = next((r for r in rows if r["policy"] == name and group(r) == g), None)
                vals.append(np.nan if r is None else r["rms_mean"])
                errs.append(0.0 if r is None else r["rms_ci95"])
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
    ap.add_argument("--policies", nargs="+", help="paper, paper+I+FF, paper+I+FF-tuned, paper+I+FF+DOB, a winch policy and/or saved policy directories (default: paper, paper+I+FF, paper+I+FF+DOB, the winch policies and the shipped policies)")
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
