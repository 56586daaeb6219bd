"""Integrator accuracy against a Radau reference of the same model.

Both runs hold the rotor wrench over each 2 ms step, computed from their own state by the paper's
controller and the attitude loop; the reference restarts ``scipy.integrate.solve_ivp(Radau,
rtol=1e-8)`` every 2 ms and integrates the tether impulse on the vehicle exactly (extra states),
so the 20 ms force averages include the ~50 us snap impacts. The scheme's averages come from the
vehicle's momentum balance (impulse = m dv - integral of thrust, weight and frame drag).

    python benchmarks/accuracy.py            # all cases, fixed and accurate integrators, convergence
    python benchmarks/accuracy.py --quick    # 2 s instead of 10 s

Cases (9 m/s, 0.5 Hz X wind, the vehicle starting at rest at the target with the tether static):
  taut   target [0, 0, 11] (out of the tether's reach: it stays stretched)
  hover  target [0, 0, 10] (the paper's hover: the controller sags, the tether slackens and snaps)
  slack  target [2, 0, 9.5] (slack, off the ground)
The floor is off in both (``tether.ground = false``): the comparison is of the integrator alone.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from tmav_gym.config import SimConfig
from tmav_gym.control.attitude import attitude_wrench
from tmav_gym.physics.integrate import rates, step_fixed, step_substepped
from tmav_gym.physics.params import N_WIND, S_POS, S_QUAT, S_VEL, W_AMPLITUDE, W_DIR_X, W_FREQUENCY
from tmav_gym.physics.vehicle import frame_drag, rotation_matrix
from tmav_gym.physics.wind import wind_velocity
from tmav_gym.sim import baseline_command, initial_state, tether_readout
from tmav_gym.control.saturated import saturate_thrust_vector

CASES = {"taut": (0.0, 0.0, 11.0), "hover": (0.0, 0.0, 10.0), "slack": (2.0, 0.0, 9.5)}
HOLD_S = 0.002  # s, controller output held over each step in both runs
WINDOW_S = 0.020  # s, force averaging window (one control step)


@dataclass
class Run:
    times: np.ndarray  # (K+1,) s
    positions: np.ndarray  # (K+1, 3) m
    tension: np.ndarray  # (K+1,) N, at the vehicle
    impulse: np.ndarray  # (K+1, 3) N s, tether impulse on the vehicle since t = 0
    seconds: float  # wall time
    substeps: int = 0


def setup(case: str):
    cfg = SimConfig().replace(tether={"ground": False})
    p, c, n = cfg.params_array(), cfg.controller_array(), cfg.n_nodes
    wind = np.zeros(N_WIND)
    wind[W_AMPLITUDE], wind[W_FREQUENCY], wind[W_DIR_X] = 9.0, 0.5, 1.0
    gusts = np.zeros((0, 3))
    target = np.array(CASES[case], dtype=float)
    # start inside the tether's reach: at the target, or where thrust balances a stretched tether
    reach = cfg.tether.length * (1.0 + (cfg.controller.f_max - cfg.vehicle.mass * cfg.vehicle.gravity) / cfg.tether.axial_stiffness)
    dist = np.linalg.norm(target)
    start = target if dist <= reach else target * (reach / dist)
    y0 = initial_state(start, params=p, n_nodes=n)
    return cfg, p, c, n, wind, gusts, target, y0


def held_wrench(y, target, p, c):
    """The command both runs hold over a step: controller -> saturation -> attitude loop -> rotors."""
    y = y.copy()
    cmd = saturate_thrust_vector(baseline_command(y, target, c), c)
    return attitude_wrench(y, cmd, p), y


def non_tether_force(y, wrench, t, p, wind, gusts):
    R = rotation_matrix(y[S_QUAT:S_QUAT + 4])
    f = wrench[0] * R[:, 2] + frame_drag(y[S_VEL:S_VEL + 3], wind_velocity(t, wind, gusts), p)
    f[2] -= p[0] * p[1]
    return f


def new_records(y, K: int, p, wind, gusts, n):
    """Sample times and (position, tension at the vehicle, tether impulse) records, sample 0 filled."""
    times = np.arange(K + 1) * HOLD_S
    pos = np.empty((K + 1, 3))
    ten = np.empty(K + 1)
    imp = np.zeros((K + 1, 3))
    pos[0] = y[S_POS:S_POS + 3]
    ten[0] = tether_readout(y, 0.0, p, wind, gusts, n)[1]
    return times, pos, ten, imp


def reference_run(case: str, t_end: float, rtol: float = 1e-8) -> Run:
    cfg, p, c, n, wind, gusts, target, y = setup(case)
    K = int(round(t_end / HOLD_S))
    m = y.shape[0]
    times, pos, ten, imp = new_records(y, K, p, wind, gusts, n)
    t0 = time.perf_counter()
    for k in range(K):
        wrench, y = held_wrench(y, target, p, c)

        def rhs(t, z, wrench=wrench):
            dz = np.empty(m + 3)
            dz[:m] = rates(z[:m], wrench, t, p, wind, gusts, n)
            dz[m:] = tether_readout(z[:m], t, p, wind, gusts, n)[0]
            return dz

        z0 = np.concatenate([y, np.zeros(3)])
        sol = solve_ivp(rhs, (times[k], times[k + 1]), z0, method="Radau", rtol=rtol, atol=rtol * 1e-2)
        if not sol.success:
            raise RuntimeError(f"reference failed at t={times[k]}: {sol.message}")
        y = sol.y[:m, -1].copy()
        qn = np.linalg.norm(y[S_QUAT:S_QUAT + 4])
        y[S_QUAT:S_QUAT + 4] /= qn
        pos[k + 1] = y[S_POS:S_POS + 3]
        ten[k + 1] = tether_readout(y, times[k + 1], p, wind, gusts, n)[1]
        imp[k + 1] = imp[k] + sol.y[m:, -1]
    return Run(times, pos, ten, imp, time.perf_counter() - t0)


def cached_reference(case: str, t_end: float, cache: str | None) -> Run:
    """``reference_run``, kept as .npz under ``cache`` (the reference takes about a minute per case)."""
    if cache is None:
        return reference_run(case, t_end)
    from pathlib import Path

    path = Path(cache) / f"reference_{case}_{t_end:g}s.npz"
    if path.exists():
        d = np.load(path)
        return Run(d["times"], d["positions"], d["tension"], d["impulse"], float(d["seconds"]))
    ref = reference_run(case, t_end)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, times=ref.times, positions=ref.positions, tension=ref.tension, impulse=ref.impulse, seconds=ref.seconds)
    return ref


def scheme_run(case: str, t_end: float, integrator: str = "fixed", h: float = HOLD_S) -> Run:
    cfg, p, c, n, wind, gusts, target, y = setup(case)
    K = int(round(t_end / HOLD_S))
    sub = int(round(HOLD_S / h))
    mass = cfg.vehicle.mass
    times, pos, ten, imp = new_records(y, K, p, wind, gusts, n)
    substeps = 0
    t0 = time.perf_counter()
    for k in range(K):
        wrench, y = held_wrench(y, target, p, c)
        t = times[k]
        for j in range(sub):
            y_old = y
            if integrator == "accurate":
                y = step_substepped(y, wrench, t, h, p, wind, gusts, n, cfg.sim.substeps)
                substeps += cfg.sim.substeps
            else:
                y = step_fixed(y, wrench, t, h, p, wind, gusts, n)
                substeps += 1
            other = 0.5 * h * (non_tether_force(y_old, wrench, t, p, wind, gusts) + non_tether_force(y, wrench, t + h, p, wind, gusts))
            imp[k + 1] += mass * (y[S_VEL:S_VEL + 3] - y_old[S_VEL:S_VEL + 3]) - other
            t += h
        imp[k + 1] += imp[k]
        pos[k + 1] = y[S_POS:S_POS + 3]
        ten[k + 1] = tether_readout(y, times[k + 1], p, wind, gusts, n)[1]
    return Run(times, pos, ten, imp, time.perf_counter() - t0, substeps)


def compare(run: Run, ref: Run) -> dict:
    pos_err = np.linalg.norm(run.positions - ref.positions, axis=1)
    ten_rms = math.sqrt(np.mean((run.tension - ref.tension) ** 2)) / math.sqrt(np.mean(ref.tension**2))
    w = int(round(WINDOW_S / HOLD_S))
    idx = np.arange(0, len(ref.times), w)
    f_run = np.diff(run.impulse[idx], axis=0) / WINDOW_S
    f_ref = np.diff(ref.impulse[idx], axis=0) / WINDOW_S
    f_rms = math.sqrt(np.mean(np.sum((f_run - f_ref) ** 2, axis=1))) / math.sqrt(np.mean(np.sum(f_ref**2, axis=1)))
    return {
        "max_position_error_mm": 1e3 * float(pos_err.max()),
        "tension_rms_error_pct": 100.0 * ten_rms,
        "force_20ms_rms_error_pct": 100.0 * f_rms,
        "wall_s": run.seconds,
        "substeps_per_2ms": run.substeps / max(len(run.times) - 1, 1),
    }


# The bars: taut 1 mm and 2 % tension; slack-and-snap 1 cm and 5 % of the 20 ms force.
BARS = {
    "taut": {"max_position_error_mm": 1.0, "tension_rms_error_pct": 2.0},
    "hover": {"max_position_error_mm": 10.0, "force_20ms_rms_error_pct": 5.0},
    "slack": {"max_position_error_mm": 10.0, "force_20ms_rms_error_pct": 5.0},
}


def meets(case: str, metrics: dict) -> bool:
    return all(metrics[k] <= v for k, v in BARS[case].items())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--quick", action="store_true", help="2 s runs")
    ap.add_argument("--cases", nargs="*", default=list(CASES))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--cache", help="directory to keep reference runs in between invocations")
    args = ap.parse_args(argv)
    t_end = 2.0 if args.quick else args.seconds
    out = {}
    for case in args.cases:
        ref = cached_reference(case, t_end, args.cache)
        rows = {}
        for label, integ, h in (
            ("fixed 2 ms", "fixed", 2e-3),
            ("fixed 1 ms", "fixed", 1e-3),
            ("fixed 0.5 ms", "fixed", 5e-4),
            ("fixed 0.25 ms", "fixed", 2.5e-4),
            ("fixed 0.125 ms", "fixed", 1.25e-4),
            ("fixed 0.0625 ms", "fixed", 6.25e-5),
            ("fixed 0.03125 ms", "fixed", 3.125e-5),
            ("accurate 2 ms", "accurate", 2e-3),
        ):
            rows[label] = compare(scheme_run(case, t_end, integ, h), ref)
            rows[label]["meets_bar"] = meets(case, rows[label])
        out[case] = {"reference_wall_s": ref.seconds, "rows": rows}
        if not args.json:
            print(f"\n{case}: target {CASES[case]}, {t_end:g} s, reference Radau rtol 1e-8 ({ref.seconds:.1f} s wall)")
            print(f"  {'scheme':<16}{'max |dr| mm':>12}{'tension RMS %':>15}{'F(20ms) RMS %':>15}{'sub/2ms':>9}{'wall s':>8}  bar")
            for label, r in rows.items():
                print(
                    f"  {label:<16}{r['max_position_error_mm']:>12.4f}{r['tension_rms_error_pct']:>15.3f}"
                    f"{r['force_20ms_rms_error_pct']:>15.3f}{r['substeps_per_2ms']:>9.2f}{r['wall_s']:>8.2f}  "
                    f"{'meets' if r['meets_bar'] else 'misses'}"
                )
    if args.json:
        print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
