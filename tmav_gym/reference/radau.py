"""The integrator's reference: the same model integrated by scipy's Radau (an implicit Runge-Kutta
method of order 5 with error control), and the comparison of a simulator run with it.

Only the time stepping is independent here: the right-hand side F(y) is the simulator's own
(``physics.lanes.rates``), so a difference is the integrator's error, not the model's.

Both runs hold the rotor wrench over each 2 ms step, computed from their own state by the paper's
controller and the attitude loop; the reference restarts ``scipy.integrate.solve_ivp(Radau,
rtol=1e-8)`` every 2 ms and integrates the tether impulse on the vehicle exactly (extra states),
so the 20 ms force averages include the ~50 us snap impacts. The scheme's averages come from the
vehicle's momentum balance (impulse = m dv - integral of thrust, weight and frame drag).

Cases (9 m/s, 0.5 Hz X wind, the vehicle starting at rest at the target with the tether static):
  taut   target [0, 0, 11] (out of the tether's reach: it stays stretched)
  hover  target [0, 0, 10] (the paper's hover: the controller sags, the tether slackens and snaps)
  slack  target [2, 0, 9.5] (slack, off the ground)
The floor is off in both (``tether.ground = false``): the comparison is of the integrator alone.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..config import SimConfig
from ..control.attitude import attitude_wrench
from ..control.saturated import saturate_thrust_vector
from ..physics.lanes import rates, step_held
from ..physics.params import N_WIND, S_POS, S_QUAT, S_VEL, W_AMPLITUDE, W_DIR_X, W_FREQUENCY
from ..physics.vehicle import frame_drag, rotation_matrix
from ..physics.wind import wind_velocity
from ..sim import baseline_command, initial_state, tether_readout

CASES = {"taut": (0.0, 0.0, 11.0), "hover": (0.0, 0.0, 10.0), "slack": (2.0, 0.0, 9.5)}
HOLD_S = 0.002  # s, controller output held over each step in both runs
WINDOW_S = 0.020  # s, force averaging window (one control step)

# The project's bars: taut 1 mm and 2 % tension; slack-and-snap 1 cm and 5 % of the 20 ms force.
BARS = {
    "taut": {"max_position_error_mm": 1.0, "tension_rms_error_pct": 2.0},
    "hover": {"max_position_error_mm": 10.0, "force_20ms_rms_error_pct": 5.0},
    "slack": {"max_position_error_mm": 10.0, "force_20ms_rms_error_pct": 5.0},
}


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
    """The Radau run of ``case`` over t_end seconds (about a minute per 10 s case)."""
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


def scheme_run(case: str, t_end: float, integrator: str = "fixed", h: float = HOLD_S) -> Run:
    """The simulator's integrator on ``case``: steps of h ("fixed") or the accurate mode's sub-steps,
    under the same held wrench as the reference."""
    cfg, p, c, n, wind, gusts, target, y = setup(case)
    K = int(round(t_end / HOLD_S))
    sub = int(round(HOLD_S / h))
    substeps_per_h = cfg.sim.substeps if integrator == "accurate" else 1
    mass = cfg.vehicle.mass
    times, pos, ten, imp = new_records(y, K, p, wind, gusts, n)
    substeps = 0
    t0 = time.perf_counter()
    for k in range(K):
        wrench, y = held_wrench(y, target, p, c)
        t = times[k]
        for j in range(sub):
            y_old = y
            y = step_held(y, wrench, t, h, substeps_per_h, p, wind, gusts, n)
            substeps += substeps_per_h
            other = 0.5 * h * (non_tether_force(y_old, wrench, t, p, wind, gusts) + non_tether_force(y, wrench, t + h, p, wind, gusts))
            imp[k + 1] += mass * (y[S_VEL:S_VEL + 3] - y_old[S_VEL:S_VEL + 3]) - other
            t += h
        imp[k + 1] += imp[k]
        pos[k + 1] = y[S_POS:S_POS + 3]
        ten[k + 1] = tether_readout(y, times[k + 1], p, wind, gusts, n)[1]
    return Run(times, pos, ten, imp, time.perf_counter() - t0, substeps)


def compare(run: Run, ref: Run) -> dict:
    """Largest position error (mm), RMS tension error at the vehicle and RMS error of the 20 ms tether
    force on the vehicle (% of the reference's RMS), wall time and sub-steps per 2 ms of ``run``."""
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


def meets(case: str, metrics: dict) -> bool:
    return all(metrics[k] <= v for k, v in BARS[case].items())
