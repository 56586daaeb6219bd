"""Classical controllers that measure how much room learning has: what the best law we can build
reaches on the env's own episodes (free flight). The benchmarks ``free_flight_bound``,
``free_flight_tuning`` and ``free_flight_mpc`` sweep and report them; tests check their properties.

* ``mean_rms``: one episode per env of a batched env under a thrust-vector law (or the zero residual);
* ``pd_law``: a PD law on the acceleration under the paper's tilt limit, with a stiff height loop;
* ``mpc_law``: a receding-horizon (model-predictive) law on the attitude-lag model of each
  horizontal axis (``axis_model``, ``free_and_forced``), from the state read off the observation
  (``acceleration_and_jerk``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm
from scipy.optimize import lsq_linear

from tmav_gym.config import SimConfig
from tmav_gym.envs import TetheredHoverVectorEnv

CTRL_DT = 0.02  # s, the env's control step (the command is held over it)
KP_Z, KD_Z = 40.0, 8.0  # 1/s^2, 1/s: the height loop of the PD law
MPC_HORIZON = 1.0  # s, the predictive law's look-ahead
TERMINAL_WEIGHT = 5.0  # w_T, on e_H (m) and e_dot_H (m/s): keeps a short horizon from leaving the vehicle moving
WINDOW = 2.5  # s of each episode under the predictive law; then kp, kd below
KP, KD = 9.0, 5.0  # 1/s^2, 1/s: the tuning benchmark's best PD law
A_Z_LIMIT = 3.0  # m/s^2, |vertical acceleration| the height loop may ask for


def mean_rms(env: TetheredHoverVectorEnv, seed: int, thrust=None) -> float:
    """Mean episode RMS error (eq 26) of one episode per env from seeds seed.. ; ``thrust``: a function
    of the observations giving thrust vectors (direct mode), or None for the zero residual."""
    n = env.num_envs
    obs, _ = env.reset(seed=seed)
    rms = np.full(n, np.nan)
    zeros = np.zeros((n, 3))
    while np.isnan(rms).any():
        action = zeros if thrust is None else env.thrust_to_action(thrust(obs.astype(np.float64)))
        obs, _, terminated, truncated, info = env.step(action)
        done = (terminated | truncated) & np.isnan(rms)
        rms[done] = info["episode_rms_error"][done]
    return float(rms.mean())


def pd_law(kp: float, kd: float, cfg: SimConfig):
    m, g = cfg.vehicle.mass, cfg.vehicle.gravity
    a_max = 0.98 * g * math.tan(math.radians(cfg.controller.phi_max_deg))

    def thrust(obs: np.ndarray) -> np.ndarray:
        e, v = obs[:, 0:3], obs[:, 3:6]
        a_xy = -kp * e[:, :2] - kd * v[:, :2]
        norm = np.linalg.norm(a_xy, axis=1, keepdims=True)
        a_xy *= np.minimum(1.0, a_max / np.maximum(norm, 1e-12))
        a_z = np.clip(-KP_Z * e[:, 2] - KD_Z * v[:, 2], -0.7 * g, 8.0)
        return m * np.column_stack([a_xy, g + a_z])

    return thrust


def axis_model(lag: tuple[float, float] | None) -> tuple[np.ndarray, np.ndarray]:
    """Discrete (A, b) of one axis, state [e, e_dot] or [e, e_dot, a, a_dot], input the commanded
    acceleration held over a control step; ``lag`` = (w_a, zeta_a) puts the attitude loop between."""
    if lag is None:
        a = np.array([[0.0, 1.0], [0.0, 0.0]])
        b = np.array([0.0, 1.0])
    else:
        w, z = lag
        a = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, -w * w, -2 * z * w]], dtype=float)
        b = np.array([0.0, 0.0, 0.0, w * w])
    k = a.shape[0]
    m = expm(np.block([[a, b[:, None]], [np.zeros((1, k + 1))]]) * CTRL_DT)
    return m[:k, :k], m[:k, k]


def free_and_forced(ad, bd, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """The position error's response to the start (``F x0``: rows = steps) and to the inputs
    (``B u``, lower-triangular Toeplitz) over ``horizon`` (s)."""
    steps = round(horizon / CTRL_DT)
    k = ad.shape[0]
    F = np.empty((steps, k))
    impulse = np.empty(steps)
    p = np.eye(k)
    s = bd.copy()
    for i in range(steps):
        p = ad @ p
        F[i] = p[0]
        impulse[i] = s[0]
        s = ad @ s
    B = np.zeros((steps, steps))
    for j in range(steps):
        B[j:, j] = impulse[:steps - j]
    return F, B


def prediction(lag: tuple[float, float] | None, smoothing: float) -> tuple[np.ndarray, np.ndarray, int]:
    """(F, B, k): the stacked least-squares rows ``F x0 + B u`` (tracking, terminal, smoothing) of
    one axis over the horizon; row k of the smoothing block holds lambda u_0, whose right-hand side
    is lambda u_{-1}."""
    ad, bd = axis_model(lag)
    steps = round(MPC_HORIZON / CTRL_DT)
    F, B = free_and_forced(ad, bd, MPC_HORIZON)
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
