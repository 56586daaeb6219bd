"""Classical winch laws: what a drum speed command (m/s, positive pays out) should be.

Two laws, each combined with the paper's or paper+I+FF's position law (``agents.policy``):

Both feed the drum the rate at which the vehicle's distance from the anchor changes,
``d_dot = r . r_dot / |r|`` (what the paid-out length must follow), and correct around it:

* **length law** (``length_law_speed``): keep the paid-out length at the vehicle's distance plus a
  slack margin, ``v = d_dot + gain (clip(|r| + margin, length_min, length_max) - L)``. Memoryless;
  it is the base of the env's residual drum action.
* **tension law** (``TensionController``): PI on the winch's own load cell at the drum to a
  tension set-point, ``v = d_dot + kp (T_0 - T_set) + ki integral(T_0 - T_set)``: more tension
  than the set-point pays out, less reels in, so the line stays taut and the vehicle carries the
  set-point plus the line's weight. The integrator holds while the command is at the drum's speed
  limit (anti-windup) and restarts with an episode.

Why the feed-forward and the small tension gains: a taut line is stiff. Its axial stiffness seen
from the drum is EA / L = 1.6e4 N/m at 10 m, so a tension gain kp closes a loop of rate kp EA / L;
at the 50 Hz control step it must stay well below 50 1/s, hence kp = 2e-3 m/s per N (31 1/s at
10 m, 10 1/s at 30 m). With kp = 0.2 the loop was unstable: the drum element chattered between
slack and 60 N snaps. The vehicle's own motion is then followed by the feed-forward, not the loop.

Defaults: margin 0.5 m and gain 2 1/s (length law); set-point 2 N (just taut: about 10 % of the
hover thrust beside the line's own 2.7 N at 10 m), kp = 2e-3 m/s per N, ki = 4e-3 m/s per N s.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", forceinline=True)
def length_law_speed(distance, distance_rate, length, margin, gain, length_min, length_max):
    """The length law's drum speed (m/s) at the vehicle's ``distance`` (m) from the anchor, changing at
    ``distance_rate`` (m/s), and the paid-out ``length`` (m)."""
    goal = min(max(distance + margin, length_min), length_max)
    return distance_rate + gain * (goal - length)


class TensionController:
    """The tension law (module docstring) for N envs at control step ``dt`` (s).

    ``speed(tension, distance_rate)`` with the (N,) drum load-cell readings (N) and the vehicles'
    distance rates (m/s) returns the (N,) drum speed commands (m/s) and advances the integrators;
    ``reset(mask)`` restarts the envs in ``mask`` (all: None)."""

    def __init__(self, num_envs: int, dt: float, speed_max: float, setpoint: float = 2.0, kp: float = 2e-3,
                 ki: float = 4e-3):
        self.dt, self.speed_max = dt, speed_max
        self.setpoint, self.kp, self.ki = setpoint, kp, ki
        self.z = np.zeros(num_envs)  # N s, integral of the tension error

    def reset(self, mask: np.ndarray | None = None) -> None:
        if mask is None:
            self.z[:] = 0.0
        else:
            self.z[np.asarray(mask, dtype=bool)] = 0.0

    def speed(self, tension: np.ndarray, distance_rate: np.ndarray) -> np.ndarray:
        err = np.asarray(tension, dtype=np.float64) - self.setpoint
        v = distance_rate + self.kp * err + self.ki * self.z
        free = np.abs(v) < self.speed_max  # conditional integration: hold while at the speed limit
        self.z = np.where(free, self.z + err * self.dt, self.z)
        return np.clip(v, -self.speed_max, self.speed_max)


def distance_from_obs(obs: np.ndarray, targets: np.ndarray, i_err: int, i_vel: int) -> tuple[np.ndarray, np.ndarray]:
    """(|r| (m), d|r|/dt (m/s)) of N vehicles from their observations' position error (r - r_d) and
    velocity, and their targets r_d."""
    o = np.asarray(obs, dtype=np.float64)
    pos = o[:, i_err:i_err + 3] + targets
    dist = np.sqrt(np.sum(pos * pos, axis=1))
    return dist, np.sum(pos * o[:, i_vel:i_vel + 3], axis=1) / np.maximum(dist, 1e-9)


__all__ = ["TensionController", "distance_from_obs", "length_law_speed"]
