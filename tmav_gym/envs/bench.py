"""Env speed: steps per second of the single env (through ``gymnasium.make``, wrappers included)
and of the batched env, with where the time goes (the physics kernel vs everything else).

``tmav bench`` calls :func:`env_speed`.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

__all__ = ["env_speed"]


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

    import tmav_gym  # noqa: F401  (registers the ids)
    from .. import sim
    from .vector import TetheredHoverVectorEnv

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


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
    print(json.dumps(env_speed(num_envs=n), indent=2))
