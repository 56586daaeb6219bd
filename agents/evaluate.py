"""Compare the paper's controller, the stronger classical baseline and PPO policies on RMS error.

    tmav evaluate                                   # the shipped policies, free and tethered
    tmav evaluate --policies paper paper+I+FF agents/policies/residual_tethered --json
    python agents/evaluate.py --random-episodes 100 --paper-episodes 16

Wind sets (the same episodes for every policy: seeds fix the wind and the start):
- ``paper``: the paper's four cases, X wind at 0.5 Hz of 3, 5, 7, 9 m/s; ``--paper-episodes``
  starts per amplitude (seeded start offsets, as in the env's default start);
- ``random``: ``--random-episodes`` random sinusoidal winds (the env's default distribution) from
  the test seed block, disjoint from every training and validation seed (``train_ppo.py``).

Configurations (``--configs``): free and tethered. A saved policy runs in the one it was trained
for; named in ``--policies`` with a ``--configs`` it was not trained for, it is refused.

Per (policy, configuration, wind set, amplitude): mean episode RMS error (eq 26) with a 95 %
confidence interval (1.96 standard errors), 90th percentile, and failure rate (episodes that
terminated: crash, out of bounds, non-finite). Episodes run batched; results are deterministic
for a given seed list. Writes a CSV and a PNG; ``--json`` prints
``{"results": [{"policy", "config", "wind_set", "wind_amplitude", "rms_mean", "rms_ci95",
"rms_p90", "failure_rate", "episodes"}, ...]}`` on stdout.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

try:
    from agents.policy import USER_ERRORS, PolicyError, load_policy
    from agents.train_ppo import TEST_SEED, positive_int
except ImportError:  # run as a script: python agents/evaluate.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from agents.policy import USER_ERRORS, PolicyError, load_policy
    from agents.train_ppo import TEST_SEED, positive_int

SHIPPED = Path(__file__).resolve().parent / "policies"
PAPER_AMPLITUDES = (3.0, 5.0, 7.0, 9.0)
PAPER_SEED = TEST_SEED + 500_000  # start offsets for the paper's cases


def run_episodes(policy, config: str, wind, seed: int, episodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Episode RMS errors and failure flags of ``episodes`` episodes on seeds seed, seed+1, ..."""
    from tmav_gym.envs import TetheredHoverSB3VecEnv

    kwargs = dict(policy.env_kwargs)
    kwargs.update(tethered=(config == "tethered"), wind=wind)
    vec = TetheredHoverSB3VecEnv(num_envs=episodes, **kwargs)
    vec.seed(seed)
    policy.start(vec)
    obs = vec.reset()
    rms = np.full(episodes, np.nan)
    failed = np.zeros(episodes, dtype=bool)
    dones = None
    while np.isnan(rms).any():
        obs, _, dones, infos = vec.step(policy.act(vec, obs, dones))
        for i in np.flatnonzero(dones & np.isnan(rms)):
            rms[i] = infos[i]["episode_rms_error"]
            failed[i] = not infos[i]["TimeLimit.truncated"]
    return rms, failed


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


def evaluate(policies: list[str] | None = None, configs: list[str] | None = None, paper_episodes: int = 16,
             random_episodes: int = 100) -> list[dict]:
    """Results of the runs ``planned_runs(policies, configs)``, configuration by configuration."""
    results = []
    for policy, config in planned_runs(policies, configs):
        for amp in PAPER_AMPLITUDES:
            rms, failed = run_episodes(policy, config, f"paper-{amp:g}", PAPER_SEED, paper_episodes)
            results.append({"policy": policy.name, "config": config, "wind_set": "paper",
                            "wind_amplitude": amp, **summarise(rms, failed)})
        rms, failed = run_episodes(policy, config, "random", TEST_SEED, random_episodes)
        results.append({"policy": policy.name, "config": config, "wind_set": "random",
                        "wind_amplitude": None, **summarise(rms, failed)})
    return results


def print_table(results: list[dict]) -> None:
    print(f"{'config':<9}{'wind':<8}{'amp m/s':>8}  {'policy':<22}{'RMS mean (m)':>14}{'95% CI':>9}{'p90':>9}{'fail':>7}")
    for r in results:
        amp = "-" if r["wind_amplitude"] is None else f"{r['wind_amplitude']:g}"
        print(f"{r['config']:<9}{r['wind_set']:<8}{amp:>8}  {r['policy']:<22}{r['rms_mean']:>14.4f}"
              f"{r['rms_ci95']:>9.4f}{r['rms_p90']:>9.4f}{100 * r['failure_rate']:>6.0f}%")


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

    configs = sorted({r["config"] for r in results})
    fig, axes = plt.subplots(1, len(configs), figsize=(6 * len(configs), 4), dpi=110, squeeze=False)
    for ax, config in zip(axes[0], configs):
        rows = [r for r in results if r["config"] == config]
        names = list(dict.fromkeys(r["policy"] for r in rows))
        groups = [f"{a:g} m/s" for a in PAPER_AMPLITUDES] + ["random"]
        width = 0.8 / len(names)
        for k, name in enumerate(names):
            vals, errs = [], []
            for g, amp in zip(groups, [*PAPER_AMPLITUDES, None]):
                r = next(r for r in rows if r["policy"] == name and r["wind_amplitude"] == amp)
                vals.append(r["rms_mean"])
                errs.append(r["rms_ci95"])
            ax.bar(np.arange(len(groups)) + (k - (len(names) - 1) / 2) * width, vals, width, yerr=errs, label=name, capsize=2)
        ax.set_xticks(np.arange(len(groups)), groups)
        ax.set_yscale("log")  # a failing policy sits metres above the rest
        ax.set_ylabel("mean episode RMS error, eq 26 (m, log scale)")
        ax.set_title(f"{config}: paper's cases and held-out random winds")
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
        results = evaluate(args.policies, args.configs, args.paper_episodes, args.random_episodes)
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
    ap.add_argument("--policies", nargs="+", help="paper, paper+I+FF and/or saved policy directories (default: both baselines and the shipped policies)")
    ap.add_argument("--configs", nargs="+", choices=["free", "tethered"],
                    help="default: both, each saved policy in the one it was trained for; a policy named in --policies "
                         "and trained for another configuration than one named here is refused")
    ap.add_argument("--paper-episodes", type=positive_int, default=16, help="episodes per paper amplitude")
    ap.add_argument("--random-episodes", type=positive_int, default=100, help="held-out random winds")
    ap.add_argument("--out", default="out/evaluate")
    ap.add_argument("--json", action="store_true")


if __name__ == "__main__":
    raise SystemExit(cli())
