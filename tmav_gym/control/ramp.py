"""A set-point ramp: the position reference moves from where an episode starts to its target at a
limited speed, instead of stepping there at once.

Why: from the ground with 3 m of cable paid out (the winch take-off), the paper's law climbs to the
target at up to its thrust limit, faster than the drum can pay out (2 m/s), and the line snaps
taut at the vehicle (peaks near 1 kN). A drone engineer shapes the reference instead, so that the
vehicle never asks the drum for more than it has: the ramp moves the reference along the straight
line from the start to the target at ``speed`` (m/s), and the position law tracks it (error and
its rate taken against the moving reference, ``r - r_ref`` and ``v - v_ref``). Once the reference
has arrived the law is exactly the law without a ramp; an episode that starts at its target never
ramps.

It does not remove the take-off's snaps, only lowers them: the line hangs slack under the climbing
vehicle, and its top element still snaps taut now and then; its damper (eq 10, d = 650 kg/s) then
pulls with d times the closing speed, so the slower the climb the smaller the snaps.

Default speed (``DEFAULT_SPEED``), chosen on the validation take-offs among 1.0, 1.5 and 1.9 m/s
(half, three quarters and nearly all of the drum's 2 m/s): 1.0 m/s, the lowest peak tension at the
vehicle with the tension law (``docs/winch.md`` has the runs).
"""

from __future__ import annotations

import numpy as np

DEFAULT_SPEED = 1.0  # m/s


class SetpointRamp:
    """Batched (N envs): ``reset(mask, start, target)`` starts the envs in ``mask`` (all when None)
    at ``start`` (N, 3; m) toward ``target`` (N, 3; m); ``reference()`` returns this control step's
    reference position and velocity ((N, 3) each; m, m/s) and advances it by ``dt``."""

    def __init__(self, num_envs: int, dt: float, speed: float = DEFAULT_SPEED):
        if not speed > 0.0:
            raise ValueError(f"SetpointRamp: speed must be > 0 m/s, got {speed!r}")
        self.dt, self.speed = float(dt), float(speed)
        self.start = np.zeros((num_envs, 3))
        self.target = np.zeros((num_envs, 3))
        self.steps = np.zeros(num_envs, dtype=np.int64)  # control steps since the start

    def reset(self, mask: np.ndarray | None, start: np.ndarray, target: np.ndarray) -> None:
        m = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self.start[m] = np.asarray(start, dtype=np.float64)[m]
        self.target[m] = np.asarray(target, dtype=np.float64)[m]
        self.steps[m] = 0

    def reference(self) -> tuple[np.ndarray, np.ndarray]:
        span = self.target - self.start
        distance = np.linalg.norm(span, axis=1)
        travelled = self.steps * (self.speed * self.dt)  # m along the line (not a running sum: no drift)
        moving = travelled < distance
        frac = np.divide(travelled, distance, out=np.ones_like(distance), where=distance > 0.0)
        position = np.where(moving[:, None], self.start + frac[:, None] * span, self.target)
        unit = np.divide(span, distance[:, None], out=np.zeros_like(span), where=distance[:, None] > 0.0)
        velocity = np.where(moving[:, None], self.speed * unit, 0.0)
        self.steps += 1
        return position, velocity
