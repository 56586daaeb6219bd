"""A disturbance observer: the unmodelled force on the vehicle, from the change of its measured velocity.

Why: paper+I+FF cancels the tether's pull (its load cell) and integrates what is left, so a gust
is corrected only after it has moved the vehicle, through the integrator's slow pole. The frame's
drag in the wind (eq 7) is the rest of the force on the vehicle, and Newton's law gives it one
control step late from what paper+I+FF already reads (velocity, attitude, load cell) and the
thrust it commanded:

    F_ext = m (v_k - v_(k-1)) / dt - f_(k-1) (R_(k-1) + R_k) e_3 / 2 - (S_(k-1) + S_k) / 2 + m g e_3

(f the saturated thrust magnitude held over the step along the body Z_B axis, R the attitude, S the
tether force at the vehicle, world frame; the means are the step's trapezoid). Low-passed with time
constant ``tau`` and fed forward with the load cell, it cancels the wind's drag as the wind-known
bound of ``benchmarks.tethered_headroom`` does, without an anemometer. No new sensor: the estimate
is a function of earlier observations and the controller's own commands.

The estimate is limited to ``limit`` = 3 N (the frame's drag at about 16 m/s of relative wind):
what the law above cannot see (the rotors clipped while the attitude loop turns the vehicle hard,
the tilt lagging the command) reads as a force too, and fed forward unlimited it drove the
free-flying vehicle from the default start offset into a crash in 4-7 % of the episodes.

Tuning (validation seeds, 100 episodes each, mean RMS of eq 26; paper+I+FF in brackets): unlimited,
tethered turbulence at tau = 0 / 0.05 / 0.1 / 0.2 s: 0.0229 / 0.0186 / 0.0194 / 0.0207 m (0.0290 m);
at tau = 0.05 s, limits 3 N / 5 N / none: free recovery 0.0652 / 0.0704 / 0.2227 m with 7 % failures
unlimited (0.0658 m), free default episodes 0.0616 / 0.0615 / 0.149 m (0.0633 m), tethered
turbulence 0.0201 / 0.0209 / 0.0186 m (0.0290 m). Defaults: tau = 0.05 s, limit 3 N.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.params import C_GRAVITY, C_MASS

DEFAULT_TAU = 0.05  # s
DEFAULT_LIMIT = 3.0  # N, the estimate's largest magnitude


class DisturbanceObserver:
    """The external force (N, world) on N vehicles, estimated every control step of ``dt`` (s).

    ``update(velocity, rotation, tether_force)`` with (N, 3), (N, 3, 3) and (N, 3) arrays (the
    step's observation: world-frame velocity, body -> world rotation, tether force at the vehicle in
    the world frame) returns the (N, 3) estimate (its magnitude at most ``limit``, N) and keeps the
    step's readings; ``applied(thrust)`` tells it the saturated thrust vectors (N, 3) the vehicles
    fly until the next update; ``reset(mask)`` restarts the envs in ``mask`` (all when None): their
    estimate is zero until two readings exist.
    """

    def __init__(self, c: np.ndarray, dt: float, num_envs: int, tau: float = DEFAULT_TAU, limit: float = DEFAULT_LIMIT):
        self.limit = float(limit)
        self.m, self.g = float(c[C_MASS]), float(c[C_GRAVITY])
        self.dt = float(dt)
        self.alpha = 1.0 if tau <= 0.0 else 1.0 - math.exp(-self.dt / tau)
        self.estimate = np.zeros((num_envs, 3))
        self.v = np.zeros((num_envs, 3))
        self.z_axis = np.zeros((num_envs, 3))
        self.tether = np.zeros((num_envs, 3))
        self.thrust = np.zeros(num_envs)  # N, the magnitude flown since the last update
        self.started = np.zeros(num_envs, dtype=bool)

    def reset(self, mask: np.ndarray | None = None) -> None:
        mask = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self.estimate[mask] = 0.0
        self.started[mask] = False

    def update(self, velocity: np.ndarray, rotation: np.ndarray, tether_force: np.ndarray) -> np.ndarray:
        v = np.asarray(velocity, dtype=np.float64)
        z_axis = rotation[:, :, 2]
        ft = np.asarray(tether_force, dtype=np.float64)
        on = self.started
        thrust = self.thrust[:, None] * 0.5 * (self.z_axis + z_axis)
        force = self.m * (v - self.v) / self.dt - thrust - 0.5 * (self.tether + ft)
        force[:, 2] += self.m * self.g
        self.estimate[on] += self.alpha * (force[on] - self.estimate[on])
        size = np.linalg.norm(self.estimate, axis=1)
        big = size > self.limit
        self.estimate[big] *= (self.limit / size[big])[:, None]
        self.v, self.z_axis, self.tether = v.copy(), z_axis.copy(), ft.copy()
        self.started[:] = True
        return self.estimate

    def applied(self, thrust: np.ndarray) -> None:
        self.thrust = np.linalg.norm(np.asarray(thrust, dtype=np.float64), axis=1)


__all__ = ["DEFAULT_LIMIT", "DEFAULT_TAU", "DisturbanceObserver"]
