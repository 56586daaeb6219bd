"""A stronger classical baseline: the paper's saturated controller (eqs 21-25) with integral action
and feed-forward of the measured tether force, with anti-windup.

Why: the paper's law is a PD on position that assumes the only other force is gravity, so the
tether's pull (~3 N down at hover) and the mean wind drag leave a steady error. A drone engineer
would add the load-cell reading as feed-forward and an integrator for what is left.

Law, per axis group, with e = r - r_d, z = integral of e, F_t the tether force measured at the
vehicle (world frame, N), f and v as in the paper:

    alpha_3  = (m (g - k1 e_3 - k2 e_3' - ki z_3) - F_t3) / v_3                      (eq 22 + I + FF)
    f        = clip(alpha_3, f_min, f_max)                                            (eq 21)
    alpha_12 = -(m (k3 e_12 + k4 e_12' + ki z_12) + F_t12) / f                        (eq 24 + I + FF)
    v_12     = alpha_12 limited to |v_12| <= sin(phi_max), v_3 = sqrt(1 - |v_12|^2)    (eqs 23, 25)

Gains by pole placement: the paper's closed-loop pair (zeta, w_n from M_p = 0.02, t_p = 2 s)
plus a real pole at s = -p with p = ``integral_pole_ratio`` w_n, so each axis has
(s^2 + 2 zeta w_n s + w_n^2)(s + p) = s^3 + kd s^2 + kp s + ki:

    kd = 2 zeta w_n + p,  kp = w_n^2 + 2 zeta w_n p,  ki = w_n^2 p.

Anti-windup: conditional integration (an axis group's integrator holds while its command is
saturated: f at a limit for Z, |alpha_12| beyond sin(phi_max) for X-Y) and a clamp |z| <= z_max.

Tuning (a sweep on the validation seeds of ``agents/train_ppo.py``, never the test seeds, 48
random-wind episodes each, free and tethered): p / w_n in {0.25, 0.5, 1}, the load cell used as
read or through a first-order low-pass of 0.1-1 s, and no feed-forward. Defaults: p = 0.25 w_n
and the unfiltered reading (``feedforward_tau`` = 0). A filtered feed-forward was worse the
longer its lag (0.06 m mean RMS at 0 s, 0.12 m at 0.1 s, 0.43 m at 1 s, tethered): the tether
force changes with the vehicle's own motion, and a late cancellation pushes at the wrong time.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.params import C_F_MAX, C_F_MIN, C_GRAVITY, C_MASS, C_PHI_MAX
from .saturated import MIN_V3


def integral_gains(overshoot: float, peak_time_s: float, integral_pole_ratio: float = 0.25) -> tuple[float, float, float]:
    """(kp, kd, ki) placing the paper's second-order pair plus a real pole at integral_pole_ratio * w_n."""
    ln_mp = math.log(overshoot)
    zeta = -ln_mp / math.sqrt(math.pi**2 + ln_mp**2)
    wn = math.pi / (peak_time_s * math.sqrt(1.0 - zeta**2))
    p = integral_pole_ratio * wn
    return wn * wn + 2.0 * zeta * wn * p, 2.0 * zeta * wn + p, wn * wn * p


class IntegralFeedforwardController:
    """Batched (N envs) PID + tether-force feed-forward version of the paper's saturated law.

    ``thrust_vector(position_error, velocity, tether_force, v3)`` with (N, 3), (N, 3), (N, 3), (N,)
    arrays returns (N, 3) thrust vectors (N, world) and advances the integrators by ``dt``.
    ``reset(mask)`` zeroes the integrators of the envs in ``mask`` (all when None).
    """

    def __init__(self, c: np.ndarray, dt: float, num_envs: int, *, overshoot: float = 0.02,
                 peak_time_s: float = 2.0, integral_pole_ratio: float = 0.25, integral_limit: float = 2.0,
                 feedforward_tau: float = 0.0, feedforward: bool = True):
        self.c = np.asarray(c, dtype=np.float64)
        self.dt = float(dt)
        self.kp, self.kd, self.ki = integral_gains(overshoot, peak_time_s, integral_pole_ratio)
        self.integral_limit = float(integral_limit)  # m s
        self.z = np.zeros((num_envs, 3))
        # per-step weight of the load-cell low-pass (1: the reading as is)
        self.alpha_ff = 1.0 if feedforward_tau <= 0.0 else 1.0 - math.exp(-self.dt / feedforward_tau)
        self.ff = np.zeros((num_envs, 3))
        self.ff_started = np.zeros(num_envs, dtype=bool)
        self.feedforward = bool(feedforward)

    def reset(self, mask: np.ndarray | None = None) -> None:
        if mask is None:
            mask = slice(None)
        self.z[mask] = 0.0
        self.ff[mask] = 0.0
        self.ff_started[mask] = False

    def thrust_vector(self, position_error, velocity, tether_force, v3) -> np.ndarray:
        c = self.c
        m, g = c[C_MASS], c[C_GRAVITY]
        e, v, ft = np.asarray(position_error), np.asarray(velocity), np.asarray(tether_force)
        v3 = np.maximum(np.asarray(v3, dtype=np.float64), MIN_V3)
        z = self.z
        # load cell through the low-pass (the first reading initialises the filter)
        new = ~self.ff_started
        self.ff[new] = ft[new]
        self.ff_started[:] = True
        self.ff += self.alpha_ff * (ft - self.ff)
        ft = self.ff if self.feedforward else np.zeros_like(ft)
        alpha3 = (m * (g - self.kp * e[:, 2] - self.kd * v[:, 2] - self.ki * z[:, 2]) - ft[:, 2]) / v3
        f = np.clip(alpha3, c[C_F_MIN], c[C_F_MAX])
        a12 = -(m * (self.kp * e[:, :2] + self.kd * v[:, :2] + self.ki * z[:, :2]) + ft[:, :2]) / f[:, None]
        norm = np.linalg.norm(a12, axis=1)
        smax = math.sin(c[C_PHI_MAX])
        sat12 = norm > smax
        a12[sat12] *= (smax / norm[sat12])[:, None]
        vz = np.sqrt(np.maximum(1.0 - np.sum(a12 * a12, axis=1), 0.0))
        out = np.empty((e.shape[0], 3))
        out[:, :2] = f[:, None] * a12
        out[:, 2] = f * vz
        # conditional integration (anti-windup), then the clamp
        free3 = (alpha3 > c[C_F_MIN]) & (alpha3 < c[C_F_MAX])
        z[free3, 2] += self.dt * e[free3, 2]
        z[~sat12, :2] += self.dt * e[~sat12, :2]
        np.clip(z, -self.integral_limit, self.integral_limit, out=z)
        return out
