"""``tmav bench``: speed figures of the simulator and the environments on this machine.

    tmav bench            # a table
    tmav bench --json     # {"sim_realtime_factor": ..., "import_seconds": ..., ...}

Figures (after JIT warm-up; numba's cache makes later processes start fast):
- sim_realtime_factor: simulated seconds per wall second for the paper's tethered 10 s scenario
  (take-off to hover at [0, 0, 10], 9 m/s 0.5 Hz X wind, 9 nodes, controller every 2 ms), one core;
  also for the accurate integrator and for free flight;
- import_seconds: a fresh process importing tmav_gym, making the env, resetting and stepping once;
- env_steps_per_s / vec_env_steps_per_s: ``tmav_gym.envs.bench``.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

FIRST_STEP = (
    "import time; t0 = time.perf_counter(); import gymnasium, tmav_gym; "
    "env = gymnasium.make('TetheredHover-v0'); env.reset(seed=0); env.step(env.action_space.sample()); "
    "print(time.perf_counter() - t0)"
)


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def sim_realtime_factor(tethered: bool = True, integrator: str = "fixed", repeats: int = 5) -> float:
    """Simulated / wall seconds of the paper's 10 s take-off-and-hover case (best of ``repeats``)."""
    from .config import SimConfig
    from .physics.params import N_WIND, W_AMPLITUDE, W_DIR_X, W_FREQUENCY
    from .sim import INTEGRATOR_ACCURATE, INTEGRATOR_FIXED, initial_state, run_baseline

    cfg = SimConfig(tethered=tethered)
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    wind = np.zeros(N_WIND)
    wind[W_AMPLITUDE], wind[W_FREQUENCY], wind[W_DIR_X] = 9.0, 0.5, 1.0
    gusts = np.zeros((0, 3))
    h = cfg.sim.sim_dt
    steps = int(round(10.0 / h))
    y0 = initial_state([0.0, 0.0, 0.0], params=p, n_nodes=n)
    target = np.array([0.0, 0.0, 10.0])
    mode = INTEGRATOR_ACCURATE if integrator == "accurate" else INTEGRATOR_FIXED
    args = (y0, target, 0.0, h, steps, 1, p, c, wind, gusts, n, mode, cfg.sim.substeps, steps)
    run_baseline(*args)  # compile / load from cache
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        states, _ = run_baseline(*args)
        best = min(best, time.perf_counter() - t0)
    if not np.isfinite(states).all():
        raise RuntimeError("benchmark run went non-finite")
    return 10.0 / best


def import_seconds() -> float:
    """Wall time of a fresh interpreter's import + make + reset + first step (run twice: the second
    run is the one reported, so numba's compile cache is warm)."""
    cmd = [sys.executable, "-c", FIRST_STEP]
    env = dict(os.environ)
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
    return float(out.stdout.strip().splitlines()[-1])


def run(num_envs: int = 1024, quick: bool = False) -> dict:
    from .envs.bench import env_speed

    res: dict = {
        "machine": {"cpu": cpu_name(), "cores": os.cpu_count(), "python": platform.python_version()},
        "sim_realtime_factor": sim_realtime_factor(),
        "sim_realtime_factor_accurate": sim_realtime_factor(integrator="accurate", repeats=1 if quick else 3),
        "sim_realtime_factor_free": sim_realtime_factor(tethered=False),
        "import_seconds": import_seconds(),
    }
    res.update(env_speed(num_envs=num_envs, seconds=1.0 if quick else 3.0))
    return res


def main(argv: list[str] | None = None) -> int:
    """``tmav bench [--json] [--quick] [--num-envs N]``."""
    import argparse

    ap = argparse.ArgumentParser(prog="tmav bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print only JSON on stdout")
    ap.add_argument("--quick", action="store_true", help="shorter timing runs")
    ap.add_argument("--num-envs", type=int, default=1024, help="batch size of the vector-env figure")
    args = ap.parse_args(argv)
    res = run(num_envs=args.num_envs, quick=args.quick)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    m = res["machine"]
    print(f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}")
    print(f"simulator, tethered 10 s scenario, 9 nodes, one core: {res['sim_realtime_factor']:.0f}x real time "
          f"(10 s in {1e3 * 10.0 / res['sim_realtime_factor']:.1f} ms)")
    print(f"  accurate integrator: {res['sim_realtime_factor_accurate']:.0f}x; free flight: {res['sim_realtime_factor_free']:.0f}x")
    print(f"first import + make + reset + step (warm cache): {res['import_seconds']:.2f} s")
    for k, v in res.items():
        if k.endswith("per_s"):
            print(f"{k}: {v:,.0f}")
    if "num_envs" in res:
        print(f"num_envs: {res['num_envs']}")
    return 0
