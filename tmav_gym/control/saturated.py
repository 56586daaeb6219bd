"""The paper's saturated position controller (Section 3, eqs 18-25; Santos et al. 2013).

Its gains come from the design target (Section 4: overshoot M_p ~ 0.02, peak time t_p ~ 2 s)
through ``tmav_gym.config.gains_from_design``; the controller vector's layout (``C_*``) is in
``physics.params`` with the other flat layouts the kernels share.
"""

import math

import numpy as np
from numba import njit

from ..physics.params import (
    C_F_MAX,
    C_F_MIN,
    C_GRAVITY,
    C_K1,
    C_K2,
    C_K3,
    C_K4,
    C_MASS,
    C_PHI_MAX,
    FASTMATH,
)

# v_3 below this is treated as this (eq 22 divides by it; |phi| <= phi_max keeps v_3 >= 0.87).
MIN_V3 = 0.1


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _saturated_thrust_vector3(x0, x1, x2, u0, u1, u2, v3, target, c):
    """``saturated_thrust_vector`` on scalar position x and velocity u, as a 3-tuple."""
    m, g = c[C_MASS], c[C_GRAVITY]
    v3 = max(v3, MIN_V3)
    # eqs 21-22: height
    alpha3 = m / v3 * (g - c[C_K1] * (x2 - target[2]) - c[C_K2] * u2)
    f = min(max(alpha3, c[C_F_MIN]), c[C_F_MAX])
    # eqs 23-24: horizontal position
    a1 = -m / f * (c[C_K3] * (x0 - target[0]) + c[C_K4] * u0)
    a2 = -m / f * (c[C_K3] * (x1 - target[1]) + c[C_K4] * u1)
    norm = math.sqrt(a1 * a1 + a2 * a2)
    smax = math.sin(c[C_PHI_MAX])
    if norm > smax:
        a1 *= smax / norm
        a2 *= smax / norm
    # eq 25: v is a unit vector
    return f * a1, f * a2, f * math.sqrt(max(1.0 - a1 * a1 - a2 * a2, 0.0))


@njit(cache=True, fastmath=FASTMATH)
def saturated_thrust_vector(position, velocity, v3, target, c):
    """Eqs 18-25: the thrust vector f v (N, world) for the current state.

    ``v3`` is the vertical component of the body Z axis now (eq 22 needs it); eq 24 uses the
    thrust magnitude f just computed by eqs 21-22.
    """
    r = _saturated_thrust_vector3(position[0], position[1], position[2], velocity[0], velocity[1], velocity[2], v3,
                                  target, c)
    out = np.empty(3)
    out[0], out[1], out[2] = r
    return out


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _saturate3(t0, t1, t2, c):
    """``saturate_thrust_vector`` on scalars, as a 3-tuple."""
    f = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if f < 1e-12:
        return 0.0, 0.0, c[C_F_MIN]
    f_sat = min(max(f, c[C_F_MIN]), c[C_F_MAX])
    horiz = math.sqrt(t0 * t0 + t1 * t1)
    tilt = math.atan2(horiz, t2)
    if tilt > c[C_PHI_MAX]:
        s, co = math.sin(c[C_PHI_MAX]), math.cos(c[C_PHI_MAX])
        return f_sat * s * t0 / horiz, f_sat * s * t1 / horiz, f_sat * co
    return f_sat * t0 / f, f_sat * t1 / f, f_sat * t2 / f


@njit(cache=True, fastmath=FASTMATH)
def saturate_thrust_vector(thrust_vector, c):
    """Apply the paper's limits to any thrust-vector command: f in [f_min, f_max], tilt <= phi_max.

    Used on every command a policy gives, so no policy gets more actuator than the baseline. A
    command pointing below the horizon is tipped to the tilt limit on its own azimuth.
    """
    r = _saturate3(thrust_vector[0], thrust_vector[1], thrust_vector[2], c)
    out = np.empty(3)
    out[0], out[1], out[2] = r
    return out
