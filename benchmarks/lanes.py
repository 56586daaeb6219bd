"""Where the batched step's time goes: each part of one physics step of a block of lanes, per lane,
on one core, and the cost of an env reset.

    python -m benchmarks.lanes              # about a minute after compiling
    python -m benchmarks.lanes --lanes 1    # a block of one lane: the single env's step
    python -m benchmarks.lanes --quick      # fewer, shorter runs

The kernels get borrowed views of their arrays, as in the env's step (``tmav_gym.physics.views``).
The block is 32 envs (``--lanes``) of the default env (9-node tether) after 30 control steps of
random direct actions (``TetheredHoverVectorEnv``); every part runs ``REPEATS`` times on the same
inputs and the best of ``RUNS`` is printed, in ns per lane. A physics step is: the attitude loop and rotor
allocation once, two force evaluations, one axial Jacobian and block factorisation (more when an
element snaps taut), two block solves, the active-set marks and the projection.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from numba import njit

from tmav_gym import sim
from tmav_gym.envs import _kernels as K
from tmav_gym.envs.vector import TetheredHoverVectorEnv
from tmav_gym.physics import lanes as L
from tmav_gym.physics.params import P_MASS
from tmav_gym.physics.tether import tether_constants
from tmav_gym.physics.views import borrowed, keep_alive

LANES = 32  # a full block (``sim.BLOCK_LANES``)
REPEATS = 500
RUNS = 20  # the best of many short runs: the machine is shared, and other load only adds time


@njit(cache=True)
def _attitude(Y, CMD, p, reps):
    w = Y.shape[1]
    owned = (np.empty((4, w)), np.empty((10, w)))
    wrench, att = borrowed(owned)  # as the step passes its arrays (``physics.views``)
    Y, CMD, p = borrowed((Y, CMD, p))
    sim._command_attitude_lanes(CMD, p, att)
    for _ in range(reps):
        sim._attitude_wrench_lanes(Y, CMD, att, p, wrench)
    keep_alive(owned)
    return owned[0]


@njit(cache=True)
def _rates(Y, p, winds, gusts, n, reps):
    owned = (L.lane_workspace(n, Y.shape[0], Y.shape[1]), np.zeros((4, Y.shape[1])), np.zeros(Y.shape[1]))
    ws, wrench, t = borrowed(owned)
    Y, p, winds, gusts = borrowed((Y, p, winds, gusts))
    wrench[0] = 60.0
    for _ in range(reps):
        L.rates_lanes(Y, wrench, t, 0.0, p, winds, gusts, 0, n, ws.f0, ws, Y.shape[1], None)
    keep_alive(owned)
    return owned[0].f0


@njit(cache=True)
def _prepared(Y, p, winds, gusts, n, h):
    """A workspace with forces, Jacobian and factorisation of Y, every element implicit."""
    ws = L.lane_workspace(n, Y.shape[0], Y.shape[1])
    wrench = np.zeros((4, Y.shape[1]))
    wrench[0] = 60.0
    L.rates_lanes(Y, wrench, np.zeros(Y.shape[1]), 0.0, p, winds, gusts, 0, n, ws.f0, ws, Y.shape[1], None)
    ws.active[:] = True
    ws.todo[:] = np.arange(Y.shape[1])
    return ws


@njit(cache=True)
def _jacobian(Y, p, ws, n, reps):
    Y, p, ws = borrowed((Y, p, ws))
    for _ in range(reps):
        L._axial_jacobian_lanes(ws.axis, ws.length, ws.rate, Y, ws.tension, ws.active, p, n, ws.kx, ws.kv, ws.todo,
                                ws.todo.shape[0], None)
    return ws.kx


@njit(cache=True)
def _factorise(p, ws, n, h, reps):
    p, ws = borrowed((p, ws))
    for _ in range(reps):
        L._factorise_all(ws.kx, ws.kv, tether_constants(n, p).node_mass, p[P_MASS], L.GAMMA * h, n - 1, ws.factors,
                         ws.todo, ws.todo.shape[0], ws.first, None)
    return ws.factors


@njit(cache=True)
def _solve(p, ws, n, h, reps):
    p, ws = borrowed((p, ws))
    for _ in range(reps):
        ws.k1[:] = ws.f0
        L._solve_all(ws.kx, ws.factors, tether_constants(n, p).node_mass, p[P_MASS], L.GAMMA * h, ws.k1, ws.sb, n,
                     ws.todo, ws.todo.shape[0], None)
    return ws.k1


@njit(cache=True)
def _step(Y, p, winds, gusts, n, h, reps):
    owned = (L.lane_workspace(n, Y.shape[0], Y.shape[1]), np.zeros((4, Y.shape[1])), np.zeros(Y.shape[1]), Y.copy())
    ws, wrench, t, y = borrowed(owned)
    Y, p, winds, gusts = borrowed((Y, p, winds, gusts))
    wrench[0] = 60.0
    for _ in range(reps):
        y[:] = Y
        L.ros2_lanes(y, wrench, t, h, p, winds, gusts, 0, n, ws, None)
    keep_alive(owned)
    return owned[3]


def _best_ns(lanes: int, runs: int, fn, *args) -> float:
    """ns per lane and repeat of ``fn(*args)`` on a block of ``lanes`` (its last argument: the
    repeats), the best of ``runs``."""
    fn(*args)
    best = np.inf
    for _ in range(runs):
        t0 = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best / args[-1] / lanes * 1e9


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer, shorter runs")
    ap.add_argument("--lanes", type=int, default=LANES, help=f"lanes of the block (default {LANES})")
    args = ap.parse_args(argv)
    reps, runs = (REPEATS // 10, 3) if args.quick else (REPEATS, RUNS)
    lanes = args.lanes
    numba.set_num_threads(1)
    venv = TetheredHoverVectorEnv(num_envs=lanes)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        venv.step(rng.uniform(-1.0, 1.0, (lanes, 3)).astype(np.float32))
    b = venv._batch
    s = b.s
    _, cmd = K.prepare_batch(np.zeros((lanes, 3)), b.states, b.targets, s.c, s.e)
    Y = np.ascontiguousarray(b.states.T)
    CMD = np.ascontiguousarray(cmd.T)
    ws = _prepared(Y, s.p, b.winds, b.gusts, s.n, s.h)
    rows = [
        ("attitude loop + rotor allocation", _best_ns(lanes, runs, _attitude, Y, CMD, s.p, reps)),
        ("force evaluation (x2 per step)", _best_ns(lanes, runs, _rates, Y, s.p, b.winds, b.gusts, s.n, reps)),
        ("axial Jacobian", _best_ns(lanes, runs, _jacobian, Y, s.p, ws, s.n, reps)),
        ("block factorisation", _best_ns(lanes, runs, _factorise, s.p, ws, s.n, s.h, reps)),
        ("block solve (x2 per step)", _best_ns(lanes, runs, _solve, s.p, ws, s.n, s.h, reps)),
        ("whole ROS2 step (without the attitude loop)",
         _best_ns(lanes, runs, _step, Y, s.p, b.winds, b.gusts, s.n, s.h, reps)),
    ]
    print(f"block of {lanes} lanes, {s.n} nodes, one thread; ns per lane")
    for name, ns in rows:
        print(f"  {name:46s} {ns:8.1f}")
    idx = np.arange(lanes)
    b.reset_envs(idx[:4])
    t0 = time.perf_counter()
    for _ in range(5):
        b.reset_envs(idx)
    print(f"  env reset (wind, start state, static tether)  {(time.perf_counter() - t0) / (5 * lanes) * 1e6:8.1f} us")


if __name__ == "__main__":
    main()
