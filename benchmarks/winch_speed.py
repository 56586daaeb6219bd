"""Env-steps per second of the winch env beside the fixed-length env, batched, in one run.

    python -m benchmarks.winch_speed              # 1,024 and 64 envs, about two minutes after compiling
    python -m benchmarks.winch_speed --windows    # also the ratio per 100 steps of the episode
    python -m benchmarks.winch_speed --physics    # also the physics alone, one thread (steadier)
    python -m benchmarks.winch_speed --slack      # also where the line is slack (why the winch costs more)
    python -m benchmarks.winch_speed --quick      # shorter runs

Both envs are ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`` on the same
episodes: ``TetheredWindRejection-v0`` (the fixed 10 m tether) and ``TetheredWinchWindRejection-v0``
(the same seeds: the same winds, targets and starts, with the drum on the length law). Residual mode,
zero actions (the paper's law; the winch env's drum follows its length law). Each measurement is
one whole episode from ``reset(seed=0)`` (its 500 steps), so both envs do the same work: the cost of
a step depends on the episode's phase (the winch's step costs about the fixed one's in the first
100 steps, more after: ``--windows``), and a fixed-time window would catch the two envs at
different phases. The two alternate, ``REPEATS`` times, so machine load falls on both alike;
printed: the median rates and their ratio (winch / fixed).

``--physics`` times the physics alone (``sim.advance_batch``, one thread) on what the two envs hand
it at a few steps of the same episodes (``HoverBatch.physics_inputs``), alternating the two at each
step, the best of many short rounds: ns per env and physics step, and the ratio of the rates. The
env's own Python work is left out, and the machine's slow spells fall out of the best of short
rounds, so this ratio moves by about 0.02 between runs where the whole-episode one moves by 0.1;
at each step it shows how the winch's extra cost follows the episode's phase.

``--slack`` prints, at the same steps, the share of the envs in which each element (from the anchor
or drum to the vehicle) is slack (strain <= 0: its axial force is off) and its median strain. An
element near zero strain crosses taut within steps, and each crossing costs its lane a stage re-solve
(``physics.lanes``); one that lies slack on the ground costs nothing. For the winch it also prints
the spread of the drum's speed over the envs.
"""

from __future__ import annotations

import argparse
import inspect
import time

import gymnasium as gym
import numba
import numpy as np

import tmav_gym  # noqa: F401  (registers the ids)
from tmav_gym import sim
from tmav_gym.physics.params import D_LENGTH, D_RATE, P_TETHER_LENGTH, drum_row, has_drum_rows
from tmav_gym.physics.tether import element_geometry, tether_arrays, tether_constants_at

IDS = {"fixed": "TetheredWindRejection-v0", "winch": "TetheredWinchWindRejection-v0"}
REPEATS = 5
WINDOW = 100  # steps per row of --windows
PHASES = (25, 75, 150, 250, 350, 450)  # the episode steps --physics times
ROUNDS = 40


def _make_envs(num_envs: int) -> dict[str, tuple]:
    """Per env: (the batched env, its zero residual action)."""
    out = {}
    for name, env_id in IDS.items():
        env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                           action_mode="residual")
        out[name] = env, np.zeros(env.action_space.shape)
    return out


def _episode_step_times(env, action: np.ndarray, steps: int) -> np.ndarray:
    """Seconds of each of the first ``steps`` batch steps after ``reset(seed=0)``."""
    env.reset(seed=0)
    times = np.empty(steps)
    for i in range(steps):
        t0 = time.perf_counter()
        env.step(action)
        times[i] = time.perf_counter() - t0
    return times


def measure(num_envs: int, steps: int | None, repeats: int) -> dict[str, np.ndarray]:
    """Per env: the step times (s), (repeats, steps), of ``repeats`` episodes at ``num_envs``;
    ``steps`` None: the whole episode."""
    envs = _make_envs(num_envs)
    for env, action in envs.values():
        _episode_step_times(env, action, 5)  # warm-up
    if steps is None:
        steps = min(env.spec.max_episode_steps for env, _ in envs.values())
    times = {name: [] for name in IDS}
    for _ in range(repeats):
        for name, (env, action) in envs.items():
            times[name].append(_episode_step_times(env, action, steps))
    for env, _ in envs.values():
        env.close()
    return {name: np.array(t) for name, t in times.items()}


def physics_inputs(num_envs: int, phases: tuple[int, ...]) -> dict[str, list[tuple]]:
    """Per env: what its physics gets (``HoverBatch.physics_inputs``) at each step of ``phases`` of the
    episodes from ``reset(seed=0)`` under the benchmark's zero residuals."""
    out = {}
    for name, (env, action) in _make_envs(num_envs).items():
        batch = env.unwrapped._batch
        env.reset(seed=0)
        out[name] = []
        for k in range(max(phases) + 1):
            if k in phases:
                out[name].append(batch.physics_inputs(action))
            env.step(action)
        env.close()
    return out


def physics_ns(inputs: dict[str, list[tuple]], rounds: int) -> dict[str, np.ndarray]:
    """Per env and phase: ns per env and physics step of ``sim.advance_batch`` on one thread, the best
    of ``rounds``; each round times every phase, the two envs one after the other."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for runs in inputs.values():
            for args, drum in runs:
                sim.advance_batch(*args, 1, drum)  # compiled before timing
        n_phases = len(inputs["fixed"])
        best = {name: np.full(n_phases, np.inf) for name in inputs}
        for _ in range(rounds):
            for i in range(n_phases):
                for name, runs in inputs.items():
                    args, drum = runs[i]
                    t0 = time.perf_counter()
                    sim.advance_batch(*args, 1, drum)
                    per_step = (time.perf_counter() - t0) / (args[0].shape[0] * args[4]) * 1e9
                    best[name][i] = min(best[name][i], per_step)
    finally:
        numba.set_num_threads(threads)
    return best


def element_strains(states: np.ndarray, p: np.ndarray, n: int) -> np.ndarray:
    """The strain of every element of every state (N, m): (N, n - 1), the anchor's (drum's) first."""
    out = np.empty((states.shape[0], n - 1))
    for i, state in enumerate(states):
        length = state[drum_row(n) + D_LENGTH] if has_drum_rows(state, n) else p[P_TETHER_LENGTH]
        l_u = tether_constants_at(n, p, length).l_u
        out[i] = (element_geometry(*tether_arrays(state, n))[1] - l_u) / l_u
    return out


def _median_rates(times: dict[str, np.ndarray], num_envs: int, a: int, b: int) -> dict[str, float]:
    """Per env: the median over the repeats of the env-steps/s of steps a..b-1."""
    return {name: float(np.median(num_envs * (b - a) / x[:, a:b].sum(axis=1))) for name, x in times.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="shorter runs: 50 steps, one repeat")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 64])
    ap.add_argument("--windows", action="store_true", help="also the rates per 100 steps of the episode")
    ap.add_argument("--physics", action="store_true", help="also the physics alone, one thread")
    ap.add_argument("--slack", action="store_true", help="also the share of envs each element is slack in")
    args = ap.parse_args(argv)
    steps, repeats = (50, 1) if args.quick else (None, REPEATS)
    phases, rounds = ((5, 25), 2) if args.quick else (PHASES, ROUNDS)
    print(f"{'envs':>6} {'fixed env-steps/s':>18} {'winch env-steps/s':>18} {'winch / fixed':>14}")
    for n in args.sizes:
        t = measure(n, steps, repeats)
        total = t["fixed"].shape[1]
        rate = _median_rates(t, n, 0, total)
        print(f"{n:>6} {rate['fixed']:>18,.0f} {rate['winch']:>18,.0f} {rate['winch'] / rate['fixed']:>14.2f}")
        if args.windows:
            for a in range(0, total, WINDOW):
                b = min(a + WINDOW, total)
                w = _median_rates(t, n, a, b)
                print(f"{'':>6} steps {a:>3}-{b - 1:<3} {w['fixed']:>10,.0f} {w['winch']:>18,.0f} "
                      f"{w['winch'] / w['fixed']:>14.2f}")
        inputs = physics_inputs(n, phases) if args.physics or args.slack else None  # both read the same steps
        if args.physics:
            ns = physics_ns(inputs, rounds)
            print(f"{'':>6} physics alone, one thread, ns per env and physics step (best of {rounds} rounds):")
            for k, f, w in zip(phases, ns["fixed"], ns["winch"]):
                print(f"{'':>6} at step {k:>3} {f:>10,.0f} {w:>18,.0f} {f / w:>14.2f}")
            f, w = ns["fixed"].mean(), ns["winch"].mean()
            print(f"{'':>6} mean        {f:>10,.0f} {w:>18,.0f} {f / w:>14.2f}")
        if args.slack:
            print(f"{'':>6} slack elements, anchor (drum) first: % of envs slack / median strain (1e-6)")
            bind = inspect.signature(sim.advance_batch).bind_partial
            for name, runs in inputs.items():
                for k, (batch_args, _) in zip(phases, runs):
                    named = bind(*batch_args).arguments
                    states, p, n_nodes = named["states"], named["p"], named["n"]
                    eps = element_strains(states, p, n_nodes)
                    cells = " ".join(f"{100 * s:3.0f}/{1e6 * e:<8.3g}" for s, e in
                                     zip((eps <= 0.0).mean(axis=0), np.median(eps, axis=0)))
                    print(f"{'':>6} {name:>5} step {k:>3}  {cells}".rstrip())
                    if has_drum_rows(states[0], n_nodes):
                        speed = states[:, drum_row(n_nodes) + D_RATE]
                        print(f"{'':>6} {'':>5} {'':>8}  drum speed 10/50/90 %: "
                              f"{' / '.join(f'{v:+.3f}' for v in np.percentile(speed, [10, 50, 90]))} m/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
