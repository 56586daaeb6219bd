"""``tmav bench``: speed figures of the simulator and the environments on this machine.

    tmav bench            # a table
    tmav bench --json     # {"sim_realtime_factor": ..., "import_seconds": ..., ...}

Figures (after JIT warm-up; numba's cache makes later processes start fast):
- sim_realtime_factor: simulated seconds per wall second for the paper's tethered 10 s scenario
  (take-off to hover at [0, 0, 10], 9 m/s 0.5 Hz X wind, 9 nodes, controller every 2 ms), one core;
  also for the accurate integrator and for free flight;
- import_seconds: a fresh process importing tmav_gym, making the env, resetting and stepping once;
- env_steps_per_s / vec_env_steps_per_s: ``env_speed`` (the single env through ``gymnasium.make``,
  and the batched env), with where the time goes.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from typing import Any

import numpy as np

from tmav_gym.machine import cpu_name

FIRST_STEP = (
    "import time; t0 = time.perf_counter(); import gymnasium, tmav_gym; "
    "env = gymnasium.make('TetheredHover-v0'); env.reset(seed=0); env.step(env.action_space.sample()); "
    "print(time.perf_counter() - t0)"
)


def sim_realtime_factor(tethered: bool = True, integrator: str = "fixed", repeats: int = 5) -> float:
    """Simulated / wall seconds of the paper's 10 s take-off-and-hover case (best of ``repeats``)."""
    from tmav_gym.config import SimConfig
    from tmav_gym.physics.params import N_WIND, W_AMPLITUDE, W_DIR_X, W_FREQUENCY
    from tmav_gym.sim import INTEGRATOR_ACCURATE, INTEGRATOR_FIXED, initial_state, run_baseline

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


def _loop(step, budget_steps: int | None, budget_s: float | None) -> tuple[int, float]:
    """Run ``step()`` until either budget is used; returns (count, seconds)."""
    n = 0
    t0 = time.perf_counter()
    while True:
        step()
        n += 1
        if budget_steps is not None and n >= budget_steps:
            break
        if budget_s is not None and n % 8 == 0 and time.perf_counter() - t0 >= budget_s:
            break
    return n, time.perf_counter() - t0


def env_speed(num_envs: int = 1024, steps: int | None = None, seconds: float | None = 3.0, *,
              env_id: str = "TetheredHover-v0", seed: int = 0, **env_kwargs: Any) -> dict[str, Any]:
    """Measure env steps per second with random actions (9-node tether and the paper's parameters
    by default; ``env_kwargs`` go to both envs).

    ``steps``: steps per measurement (single-env steps; batch steps of ``num_envs`` env-steps each);
    ``seconds``: time budget per measurement; the first reached ends it (give one or both).
    Compilation and a short warm-up are excluded.

    Returns a dict with ``env_steps_per_s`` (one env made with ``gymnasium.make``, wrappers
    included), ``vec_env_steps_per_s`` (``TetheredHoverVectorEnv`` with ``num_envs`` envs, all
    numba threads), ``num_envs``, ``threads``, the step counts and times, and the breakdown:
    ``env_step_us`` / ``env_kernel_us`` (``sim.advance`` alone on the same inputs) /
    ``env_overhead_us`` (the rest: Python, wrappers, the observation/reward kernels), and the same
    per batch step (``vec_step_ms`` / ``vec_kernel_ms`` for ``sim.advance_batch`` /
    ``vec_overhead_ms``).
    """
    if steps is None and seconds is None:
        raise ValueError("env_speed: give steps, seconds or both")
    import gymnasium as gym
    import numba

    from tmav_gym import sim  # (the import registers the ids)
    from tmav_gym.envs import TetheredHoverVectorEnv

    out: dict[str, Any] = {"num_envs": int(num_envs), "threads": int(numba.get_num_threads())}

    # ---- single env, through gymnasium.make (OrderEnforcing + PassiveEnvChecker)
    env = gym.make(env_id, **env_kwargs)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    actions = [env.action_space.sample() for _ in range(256)]
    for k in range(20):  # compile + warm-up
        _, _, term, trunc, _ = env.step(actions[k])
        if term or trunc:
            env.reset()
    counter = [0]

    def single_step():
        a = actions[counter[0] & 255]
        counter[0] += 1
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()

    n1, t1 = _loop(single_step, steps, seconds)
    out["env_steps"] = n1
    out["env_seconds"] = t1
    out["env_steps_per_s"] = n1 / t1
    out["env_step_us"] = 1e6 * t1 / n1

    # the kernel alone on the same kind of inputs (the env's current state and episode)
    u = env.unwrapped
    s = u.settings
    ep = u._episode
    state = u.state
    cmd = u.action_to_thrust(np.zeros(3))
    reps = max(50, min(n1, 2000))
    sim.advance(state, cmd, 0.0, s.h, s.n_substeps, s.p, s.c, ep.wind, ep.gusts, s.n, s.integrator, s.accurate_substeps)
    t0 = time.perf_counter()
    for _ in range(reps):
        sim.advance(state, cmd, 0.0, s.h, s.n_substeps, s.p, s.c, ep.wind, ep.gusts, s.n, s.integrator,
                    s.accurate_substeps)
    kern = (time.perf_counter() - t0) / reps
    out["env_kernel_us"] = 1e6 * kern
    out["env_overhead_us"] = out["env_step_us"] - out["env_kernel_us"]
    env.close()

    # ---- batched env
    venv = TetheredHoverVectorEnv(num_envs=num_envs, **env_kwargs)
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    vacts = [rng.uniform(-1.0, 1.0, size=(num_envs, 3)).astype(np.float32) for _ in range(8)]
    for k in range(3):
        venv.step(vacts[k])
    vcount = [0]

    def vec_step():
        venv.step(vacts[vcount[0] & 7])
        vcount[0] += 1

    n2, t2 = _loop(vec_step, steps, seconds)
    out["vec_steps"] = n2
    out["vec_seconds"] = t2
    out["vec_env_steps_per_s"] = n2 * num_envs / t2
    out["vec_step_ms"] = 1e3 * t2 / n2

    b = venv._batch
    cmds = np.tile(cmd, (num_envs, 1))
    times = np.zeros(num_envs)
    vreps = max(3, min(n2, 50))
    sim.advance_batch(b.states, cmds, times, s.h, s.n_substeps, s.p, s.c, b.winds, b.gusts, s.n, s.integrator,
                      s.accurate_substeps, numba.get_num_threads())  # compile
    t0 = time.perf_counter()
    for _ in range(vreps):
        sim.advance_batch(b.states, cmds, times, s.h, s.n_substeps, s.p, s.c, b.winds, b.gusts, s.n, s.integrator,
                          s.accurate_substeps, numba.get_num_threads())
    vk = (time.perf_counter() - t0) / vreps
    out["vec_kernel_ms"] = 1e3 * vk
    out["vec_overhead_ms"] = out["vec_step_ms"] - out["vec_kernel_ms"]
    venv.close()
    return out


def run(num_envs: int = 1024, quick: bool = False) -> dict:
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


if __name__ == "__main__":  # python -m benchmarks.speed
    sys.exit(main())
