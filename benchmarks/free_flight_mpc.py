"""How much lower than the paper's controller does a model-predictive recovery get in free flight,
and what stops it?

    python -m benchmarks.free_flight_mpc [--episodes 100]

``benchmarks.free_flight_bound`` solves the best open-loop recovery on linear models;
``benchmarks.free_flight_tuning`` retunes linear laws on the real env. This one closes the loop
with the optimum: at every control step, for each horizontal axis, a receding-horizon controller
solves the box-constrained least-squares problem of the bound's attitude-lag model
(``scipy.optimize.lsq_linear``) from the state it reads off the observation, and applies the first
commanded acceleration:

    min  sum_k e_k^2 + w_T^2 (e_H^2 + e_dot_H^2) + lambda^2 sum_k (u_k - u_{k-1})^2
    over |u_k| <= a_lim / sqrt(2)      (a square inside the tilt limit, so the norm clip keeps
                                        the direction), horizon H = 1 s of 0.02 s steps

The state [e, e_dot, a, a_dot] of an axis comes from the observation
(``acceleration_and_jerk``, with |T| the last command). lambda (the smoothing of the command)
is chosen on the validation seeds and the result is reported on the test seeds of ``tmav
evaluate`` beside the paper's law, with the vehicle's attitude loop (geometric, through the rotor
limits) and with the ideal attitude (``attitude="ideal"``: Z_B follows the command at once; the
model is then the double integrator). The height loop is the tuning benchmark's stiff PD, its
acceleration clipped to +-3 m/s^2 (the rotors need headroom for the attitude torques); after
``WINDOW`` the PD law of the tuning benchmark takes over (the recovery is over by then). About
4 minutes.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import lsq_linear

from agents.train_ppo import TEST_SEED, VALIDATION_SEED
from benchmarks.free_flight_bound import CTRL_DT, axis_model, free_and_forced
from benchmarks.free_flight_tuning import KD_Z, KP_Z, episodes_argument, mean_rms
from tmav_gym.config import SimConfig
from tmav_gym.envs import TetheredHoverVectorEnv

HORIZON = 1.0  # s, the controller's look-ahead
TERMINAL_WEIGHT = 5.0  # w_T, on e_H (m) and e_dot_H (m/s): keeps a short horizon from leaving the vehicle moving
WINDOW = 2.5  # s of each episode under the predictive law; then kp, kd below
KP, KD = 9.0, 5.0  # 1/s^2, 1/s: the tuning benchmark's best PD law
A_Z_LIMIT = 3.0  # m/s^2, |vertical acceleration| the height loop may ask for
LAMBDAS = (0.1, 0.3, 0.6, 1.0)  # s^2, lambda: a change of command (m/s^2) against position error (m)


def prediction(lag: tuple[float, float] | None, smoothing: float) -> tuple[np.ndarray, np.ndarray, int]:
    """(F, B, k): the stacked least-squares rows ``F x0 + B u`` (tracking, terminal, smoothing) of
    one axis over the horizon; row k of the smoothing block holds lambda u_0, whose right-hand side
    is lambda u_{-1}."""
    ad, bd = axis_model(lag)
    steps = round(HORIZON / CTRL_DT)
    F, B = free_and_forced(ad, bd, HORIZON)
    power = [np.linalg.matrix_power(ad, i) for i in range(steps + 1)]
    F_end = TERMINAL_WEIGHT * power[steps][:2]
    B_end = TERMINAL_WEIGHT * np.column_stack([(power[steps - 1 - j] @ bd)[:2] for j in range(steps)])
    D = smoothing * (np.eye(steps) - np.eye(steps, k=-1))
    rows_f = np.vstack([F, F_end, np.zeros((steps, ad.shape[0]))])
    return rows_f, np.vstack([B, B_end, D]), F.shape[0] + 2


def acceleration_and_jerk(obs: np.ndarray, thrust: np.ndarray, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """The world-frame acceleration from thrust and its rate (n, 3 each) read off the observation:
    a = |T| Z_B / m and, at constant |T|, da/dt = |T| R (omega x e_3) / m = |T| (omega_y X_B -
    omega_x Y_B) / m, with omega the body rate and X_B, Y_B the columns of R."""
    x_b, y_b, z_b, w = obs[:, 6:9], obs[:, 9:12], obs[:, 12:15], obs[:, 15:18]
    scale = thrust[:, None] / mass
    return scale * z_b, scale * (x_b * w[:, 1:2] - y_b * w[:, 0:1])


def mpc_law(cfg: SimConfig, n: int, lag: tuple[float, float] | None, smoothing: float):
    """A thrust-vector law for ``mean_rms``: the receding-horizon controller for ``WINDOW`` seconds
    of each episode (all envs start together), then the PD law."""
    m, g = cfg.vehicle.mass, cfg.vehicle.gravity
    tan_phi = math.tan(math.radians(cfg.controller.phi_max_deg))
    F, B, first = prediction(lag, smoothing)
    rhs = np.zeros(B.shape[0])
    last_u = np.zeros((n, 2))
    last_f = np.full(n, m * g)

    def thrust(obs: np.ndarray) -> np.ndarray:
        e, v = obs[:, 0:3], obs[:, 3:6]
        thrust.max_tilt_deg = max(thrust.max_tilt_deg, math.degrees(math.acos(min(1.0, obs[:, 14].min()))))
        a_z = np.clip(-KP_Z * e[:, 2] - KD_Z * v[:, 2], -A_Z_LIMIT, A_Z_LIMIT)
        a_lim = 0.98 * (g + a_z) * tan_phi
        a_xy = -KP * e[:, :2] - KD * v[:, :2]
        if thrust.steps * CTRL_DT < WINDOW:
            acc, jerk = acceleration_and_jerk(obs, last_f, m)
            for i in range(n):
                bound = a_lim[i] / math.sqrt(2.0)
                for axis in range(2):
                    x0 = np.array([e[i, axis], v[i, axis], acc[i, axis], jerk[i, axis]])[:F.shape[1]]
                    rhs[:first] = -(F[:first] @ x0)
                    rhs[first] = smoothing * last_u[i, axis]
                    a_xy[i, axis] = lsq_linear(B, rhs, bounds=(-bound, bound), method="bvls").x[0]
        norm = np.linalg.norm(a_xy, axis=1, keepdims=True)
        a_xy *= np.minimum(1.0, a_lim[:, None] / np.maximum(norm, 1e-12))
        command = m * np.column_stack([a_xy, g + a_z])
        last_u[:] = a_xy
        last_f[:] = np.linalg.norm(command, axis=1)
        thrust.steps += 1
        return command

    thrust.steps = 0  # control steps taken (all envs start together)
    thrust.max_tilt_deg = 0.0  # the largest body tilt seen (deg; the commands stay within phi_max)
    return thrust


def main() -> None:
    n = episodes_argument(__doc__)
    cfg = SimConfig()
    lag = (cfg.attitude.bandwidth, cfg.attitude.damping_ratio)

    def env(mode: str, attitude: str) -> TetheredHoverVectorEnv:
        return TetheredHoverVectorEnv(num_envs=n, action_mode=mode, tethered=False, wind="random", attitude=attitude)

    print(f"free flight, random winds, {n} episodes; mean episode RMS error (m)")
    print("validation seeds, the vehicle's attitude loop:")
    scores = {}
    for lam in LAMBDAS:
        law = mpc_law(cfg, n, lag, lam)
        scores[lam] = mean_rms(env("direct", "geometric"), VALIDATION_SEED, law)
        print(f"  predictive, lambda {lam:<4g} {scores[lam]:.4f}  (largest body tilt {law.max_tilt_deg:.0f} deg)")
    best = min(scores, key=scores.get)
    print(f"test seeds (the episodes of tmav evaluate's random winds), lambda {best:g} chosen on validation:")
    for attitude, model, lam in (("geometric", lag, best), ("ideal", None, 0.0)):
        paper = mean_rms(env("residual", attitude), TEST_SEED)
        mpc = mean_rms(env("direct", attitude), TEST_SEED, mpc_law(cfg, n, model, lam))
        print(f"  {attitude} attitude: the paper's law {paper:.4f}, predictive (lambda {lam:g}) {mpc:.4f}"
              f"  ({100 * (1 - mpc / paper):+.1f} % below the paper's)")


if __name__ == "__main__":
    main()
