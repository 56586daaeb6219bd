"""How much lower than the paper's controller can any policy get in free flight? A lower bound on
the start-recovery part of the episode RMS error (eq 26), on the evaluation's own starts.

    python -m benchmarks.free_flight_bound [--episodes 100]

In free flight the episode RMS error is mostly the recovery from the start offset (the env draws
U(-0.5, 0.5) m and U(-0.5, 0.5) m/s per axis): the paper's controller scores 0.062 m at every
wind amplitude. This script takes the first ``--episodes`` starts of the held-out random-wind set
(``agents/evaluate.py``'s test seeds) and, per axis, compares

* the paper's saturated PD law (eqs 21-24, gains from M_p = 0.02, t_p = 2 s) and
* the best open-loop acceleration history for that start (a box-constrained least-squares problem,
  ``scipy.optimize.lsq_linear``: minimise the integral of e^2 over 4 s),

on two linear models of each axis:

1. a relaxation, hence a true lower bound: a double integrator whose acceleration may take any
   value in the box that contains every thrust vector the limits allow (|a_xy| <= f_max
   sin(phi_max) / m per horizontal axis, a_z between f_min cos(phi_max) / m - g and f_max / m - g),
   with no attitude lag;
2. a closer estimate: each horizontal axis driven through the attitude loop (a second-order lag,
   w_a and zeta_a from ``config.AttitudeParams``) with its acceleration limited to g tan(phi_max)
   (the tilt limit at constant height); the vertical axis limited by f_min and f_max.

The optimum knows the start exactly and ignores the coupling of the axes through the tilt limit
and the rotor limits; in model 1 no real policy can do better than it. Wind is left out (it adds
a few mm in free flight).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.optimize import lsq_linear

from agents.headroom import CTRL_DT, axis_model, free_and_forced
from tmav_gym.config import SimConfig

HORIZON = 4.0  # s, long enough for every recovery to end
EPISODE = 10.0  # s, the env's episode (the RMS averages over it)


def optimal_cost(F, B, x0, lo, hi) -> float:
    """min over bounded held accelerations of the integral of e^2 (m^2 s) from state x0
    (bounded-variable least squares)."""
    free = F @ x0
    res = lsq_linear(B, -free, bounds=(lo, hi), method="bvls")
    return CTRL_DT * float(np.sum((free + B @ res.x) ** 2))


def pd_cost(ad, bd, x0, kp, kd, lo, hi) -> float:
    """The same integral under the paper's law u = sat(-k_p e - k_d e_dot)."""
    s = x0.copy()
    total = 0.0
    for _ in range(round(HORIZON / CTRL_DT)):
        u = min(max(-kp * s[0] - kd * s[1], lo), hi)
        s = ad @ s + bd * u
        total += CTRL_DT * s[0] ** 2
    return total


def evaluation_starts(episodes: int) -> np.ndarray:
    """(episodes, 6) start errors and velocities of the held-out random-wind episodes."""
    from agents.train_ppo import TEST_SEED
    from tmav_gym.envs import TetheredHoverSB3VecEnv

    vec = TetheredHoverSB3VecEnv(num_envs=episodes, tethered=False, action_mode="residual")
    vec.seed(TEST_SEED)
    vec.reset()
    return np.hstack([vec.states[:, 0:3] - vec.targets, vec.states[:, 3:6]])


def compare(starts, models, kp, kd) -> tuple[float, float]:
    """Mean episode RMS (eq 26, start recovery only) of the paper's law and of the optimum on the
    per-axis ``models`` [(ad, bd, lo, hi)] * 3."""
    rms_pd, rms_opt = [], []
    responses = [free_and_forced(ad, bd, HORIZON) for ad, bd, _, _ in models]
    for e in starts:
        j_pd = j_opt = 0.0
        for axis, ((ad, bd, lo, hi), (F, B)) in enumerate(zip(models, responses)):
            x0 = np.zeros(ad.shape[0])
            x0[0], x0[1] = e[axis], e[3 + axis]
            j_pd += pd_cost(ad, bd, x0, kp, kd, lo, hi)
            j_opt += optimal_cost(F, B, x0, lo, hi)
        rms_pd.append(math.sqrt(j_pd / (3 * EPISODE)))
        rms_opt.append(math.sqrt(j_opt / (3 * EPISODE)))
    return float(np.mean(rms_pd)), float(np.mean(rms_opt))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=100)
    args = ap.parse_args(argv)

    cfg = SimConfig()
    m, g = cfg.vehicle.mass, cfg.vehicle.gravity
    c = cfg.controller
    kp, kd = c.gains()[:2]
    phi = math.radians(c.phi_max_deg)
    no_lag = axis_model(None)
    lag = axis_model((cfg.attitude.bandwidth, cfg.attitude.damping_ratio))
    # (1) a relaxation, so a true lower bound: every thrust vector the limits allow
    # (f_min <= |T| <= f_max, tilt <= phi_max) lies in this box of accelerations, and no lag
    a_h = c.f_max * math.sin(phi) / m
    relaxed = [(*no_lag, -a_h, a_h)] * 2 + [(*no_lag, c.f_min * math.cos(phi) / m - g, c.f_max / m - g)]
    # (2) an estimate closer to the vehicle: the attitude loop as a linear lag, the tilt limit at
    # constant height, the thrust range vertically
    a_h = g * math.tan(phi)
    closer = [(*lag, -a_h, a_h)] * 2 + [(*no_lag, c.f_min / m - g, c.f_max / m - g)]

    starts = evaluation_starts(args.episodes)
    print(f"{args.episodes} held-out free-flight starts, start recovery only (no wind), mean episode RMS (eq 26):")
    for name, models in (("lower bound (box relaxation, no lag)", relaxed), ("estimate (attitude lag, level tilt limit)", closer)):
        pd_mean, opt_mean = compare(starts, models, kp, kd)
        gain = 1.0 - opt_mean / pd_mean
        print(f"  {name}: paper's law {pd_mean:.4f} m, best possible {opt_mean:.4f} m ({100 * gain:.1f} % lower); "
              f"25 % lower is {100 * 0.25 / gain:.0f} % of the way to it")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
