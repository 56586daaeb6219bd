"""Train seeds x configs on Ray and gather the results into one table.

    tmav sweep configs/train_residual_iff_tethered.toml --seeds 0 1 2
    tmav sweep CONFIG [CONFIG ...] --seeds 0 1 2 [--address ray://HOST:10001] [--out DIR] [--timesteps N]
               [--cpus-per-trial C] [--csv FILE]

Every (config, seed) pair is one trial: ``tmav train`` of a copy of the config whose ``[run] seed``
is the trial's (the copy is the ``config.toml`` the run records), into ``OUT/NAME_sSEED``. Without
``--address`` the trials run on a Ray instance started on this machine (all its cores; a trial
asks for ``--cpus-per-trial`` of them, so ``--cpus-per-trial`` = the core count runs one training
at a time, each timed as it would be alone); with an address they run on that existing cluster,
which gets this checkout's code (Ray's ``working_dir``) and needs the ``train`` extra installed.
Each policy directory stays on the node that trained it (``host`` in the table).

The table (printed, and written to ``OUT/sweep.csv`` or ``--csv``) has one row per trial: the
final and the best validation RMS error (eq 26, m, on ``train_ppo.VALIDATION_SEED``), the residual
base's on the same episodes, failure rate, steps and training wall time; then the mean and the
spread (sample standard deviation) over seeds of each config's final validation RMS. A trial that
raises is a row with its ``error`` and no figures; the command then exits 1.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import re
import sys
import time
from pathlib import Path

from tmav_gym.config import ConfigError, parse_toml

PROJECT_ROOT = Path(__file__).resolve().parents[1]
SWEEP_EXTRA = "pip install 'tmav-gym[train,sweep]'"
COLUMNS = ("config", "seed", "run_dir", "host", "timesteps", "wall_seconds", "validation_rms",
           "validation_rms_best", "best_at_timesteps", "base_rms", "residual_base", "failure_rate", "error")
# what a cluster does not need of this checkout: runs, shipped models, caches, the venv
UPLOAD_EXCLUDES = ["runs/", "out/", ".git/", ".venv/", "**/__pycache__/", "agents/policies/", "*.zip", "*.pkl"]


def config_for_seed(text: str, seed: int) -> str:
    """The config's text with ``[run] seed = seed`` (replacing a seed set there, adding a ``[run]``
    table if there is none); comments and everything else kept as written."""
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if re.fullmatch(r"\s*\[run\]\s*(#.*)?", line)), None)
    if start is None:
        lines += ["", "[run]", f"seed = {seed}"]
    else:
        end = next((i for i in range(start + 1, len(lines)) if re.match(r"\s*\[", lines[i])), len(lines))
        body = [line for line in lines[start + 1:end] if not re.match(r"\s*seed\s*=", line)]
        lines = lines[:start + 1] + [f"seed = {seed}"] + body + lines[end:]
    out = "\n".join(lines) + "\n"
    # parsed here, not in an assert (gone under python -O): a config that is not TOML fails now
    if parse_toml(out)["run"]["seed"] != seed:
        raise ConfigError(f"could not be set to {seed} in the config's text", "run.seed")
    return out


def run_trial(config_name: str, config_text: str, seed: int, out_dir: str, timesteps: int | None,
              threads: int, niceness: int | None = None) -> dict:
    """One training run (on whichever Ray worker gets it); returns its row of the table."""
    import socket

    import torch

    from agents.train_ppo import train

    torch.set_num_threads(threads)  # the trial's share of the node, not every core
    if niceness is not None:
        # Ray starts its workers at nice 15: on a shared machine a trial would then get almost no
        # CPU and its wall time would say nothing; a local trial runs at the priority tmav train has
        try:
            os.setpriority(os.PRIO_PROCESS, 0, niceness)
        except PermissionError:  # only a privileged user may raise a priority
            pass
    out = Path(out_dir)
    # under the config's own file name, so that the run keeps its name (train_NAME.toml -> NAME)
    config_path = out.parent / "configs" / f"s{seed}" / Path(config_name).name
    config_path.parent.mkdir(parents=True, exist_ok=True)
    config_path.write_text(config_for_seed(config_text, seed))
    row = {"config": config_name, "seed": seed, "run_dir": str(out), "host": socket.gethostname()}
    try:
        train(str(config_path), out=str(out), timesteps=timesteps, progress_bar=False)
    except Exception as exc:  # noqa: BLE001 -- one failed trial is a row, the sweep goes on
        return row | {"error": f"{type(exc).__name__}: {exc}".partition("\n")[0]}
    import json

    record = json.loads((out / "record.json").read_text())
    evaluations = record["evaluations"]
    final = evaluations[-1]
    best = min(evaluations, key=lambda e: e["rms_mean"])
    return row | {
        "timesteps": record["timesteps"],
        "wall_seconds": record["wall_seconds"],
        "validation_rms": final["rms_mean"],
        "validation_rms_best": best["rms_mean"],
        "best_at_timesteps": best["timesteps"],
        "base_rms": record["validation"]["paper_rms_mean"],
        "residual_base": record["validation"]["residual_base"],
        "failure_rate": final["failure_rate"],
    }


def sweep(configs: list[str], seeds: list[int], out: str | Path = "runs/sweep", address: str | None = None,
          timesteps: int | None = None, cpus_per_trial: int = 1) -> list[dict]:
    """Run every (config, seed) trial on Ray; the rows in (config, seed) order."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"ray is not installed ({exc}): {SWEEP_EXTRA}") from exc

    texts = {c: Path(c).read_text() for c in configs}  # read here: a cluster's nodes lack these paths
    for c, text in texts.items():
        config_for_seed(text, 0)  # a config that is not TOML fails now, not on a worker
    out = Path(out).resolve()
    if address is None:
        # workers import agents/ and tmav_gym/ from this checkout, as this process does
        path = os.pathsep.join(filter(None, [str(PROJECT_ROOT), os.environ.get("PYTHONPATH")]))
        ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"PYTHONPATH": path}})
    else:
        ray.init(address=address, log_to_driver=False,
                 runtime_env={"working_dir": str(PROJECT_ROOT), "excludes": UPLOAD_EXCLUDES})
    niceness = os.getpriority(os.PRIO_PROCESS, 0) if address is None else None
    try:
        remote = ray.remote(num_cpus=cpus_per_trial, max_retries=0)(run_trial)
        pending = [remote.remote(c, texts[c], s, str(out / f"{Path(c).stem.removeprefix('train_')}_s{s}"),
                                 timesteps, cpus_per_trial, niceness)
                   for c in configs for s in seeds]
        rows = ray.get(pending)
    finally:
        ray.shutdown()
    return rows


def seed_summary(rows: list[dict]) -> list[dict]:
    """Per config: mean and sample standard deviation over seeds of the final validation RMS."""
    summary = []
    for config in dict.fromkeys(r["config"] for r in rows):
        values = [r["validation_rms"] for r in rows if r["config"] == config and r.get("validation_rms") is not None]
        mean = sum(values) / len(values) if values else math.nan
        spread = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1)) if len(values) > 1 else math.nan
        base = next((r["base_rms"] for r in rows if r["config"] == config and r.get("base_rms") is not None), math.nan)
        summary.append({"config": config, "seeds": len(values), "validation_rms_mean": mean,
                        "validation_rms_std": spread, "base_rms": base})
    return summary


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: r.get(k) for k in COLUMNS})


def format_table(rows: list[dict]) -> str:
    def f(v, digits=4):
        return "-" if v is None else f"{v:.{digits}f}" if isinstance(v, float) else str(v)

    lines = ["config | seed | validation RMS (m) | best (at steps) | base | failures | steps | wall (s) | run"]
    for r in rows:
        if r.get("error"):
            lines.append(f"{r['config']} | {r['seed']} | error: {r['error']}")
            continue
        lines.append(f"{r['config']} | {r['seed']} | {f(r['validation_rms'])} | {f(r['validation_rms_best'])} "
                     f"({r['best_at_timesteps']}) | {r['residual_base']} {f(r['base_rms'])} | "
                     f"{f(r['failure_rate'], 2)} | {r['timesteps']} | {f(r['wall_seconds'], 0)} | "
                     f"{r['host']}:{r['run_dir']}")
    for s in seed_summary(rows):
        lines.append(f"{s['config']}: {s['seeds']} seeds, validation RMS {f(s['validation_rms_mean'])} "
                     f"± {f(s['validation_rms_std'])} m (mean ± std over seeds; base {f(s['base_rms'])} m)")
    return "\n".join(lines)


def cli(argv: list[str] | None = None) -> int:
    """``tmav sweep CONFIG [CONFIG ...] --seeds ... [options]``."""
    from agents.train_ppo import positive_int

    ap = argparse.ArgumentParser(prog="tmav sweep", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("configs", nargs="+", metavar="CONFIG", help="training configs, e.g. configs/train_*.toml")
    ap.add_argument("--seeds", nargs="+", type=int, required=True, help="[run] seed of each trial")
    ap.add_argument("--address", help="an existing Ray cluster, e.g. ray://HOST:10001 (default: a local Ray instance)")
    ap.add_argument("--out", default="runs/sweep", help="where the trials' policy directories go (default runs/sweep)")
    ap.add_argument("--timesteps", type=positive_int, metavar="N", help="override [ppo] total_timesteps")
    ap.add_argument("--cpus-per-trial", type=positive_int, default=1, metavar="C",
                    help="cores a trial asks Ray for and its torch threads (default 1)")
    ap.add_argument("--csv", help="the table's CSV (default OUT/sweep.csv)")
    args = ap.parse_args(argv)
    missing = [c for c in args.configs if not Path(c).is_file()]
    if missing:
        print(f"tmav sweep: no such config: {', '.join(missing)}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    try:
        rows = sweep(args.configs, args.seeds, out=args.out, address=args.address, timesteps=args.timesteps,
                     cpus_per_trial=args.cpus_per_trial)
    except (ImportError, ConfigError, ConnectionError) as exc:
        print(f"tmav sweep: {str(exc).partition(chr(10))[0]}", file=sys.stderr)
        return 2
    csv_path = Path(args.csv or Path(args.out) / "sweep.csv")
    write_csv(csv_path, rows)
    print(format_table(rows))
    print(f"{len(rows)} trials in {time.perf_counter() - t0:.0f} s; table in {csv_path}")
    return 1 if any(r.get("error") for r in rows) else 0


if __name__ == "__main__":
    raise SystemExit(cli())
