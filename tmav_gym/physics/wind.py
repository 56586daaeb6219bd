"""Wind at time t: a mean, one sinusoid along a horizontal direction (the paper's disturbance), and
optional gusts sampled beforehand (e.g. Dryden turbulence, ``dryden.py``), uniform in space.

``wind`` is the vector laid out in ``params`` (W_*); ``gusts`` is an (m, 3) series in m/s with
spacing ``wind[W_GUST_DT]`` seconds, linearly interpolated and held after its end.
"""

import math

import numpy as np
from numba import njit

from .params import (
    FASTMATH,
    W_AMPLITUDE,
    W_DIR_X,
    W_DIR_Y,
    W_FREQUENCY,
    W_GUST_DT,
    W_MEAN_X,
    W_MEAN_Y,
    W_MEAN_Z,
    W_PHASE,
)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _wind_velocity3(t, wind, gusts):
    """``wind_velocity`` as a 3-tuple (no allocation)."""
    s = wind[W_AMPLITUDE] * math.sin(2.0 * math.pi * wind[W_FREQUENCY] * t + wind[W_PHASE])
    o0 = wind[W_MEAN_X] + s * wind[W_DIR_X]
    o1 = wind[W_MEAN_Y] + s * wind[W_DIR_Y]
    o2 = wind[W_MEAN_Z]
    dt = wind[W_GUST_DT]
    m = gusts.shape[0]
    if dt > 0.0 and m > 0:
        x = t / dt
        i = int(math.floor(x))
        if i < 0:
            i, frac = 0, 0.0
        elif i >= m - 1:
            i, frac = m - 1, 0.0
        else:
            frac = x - i
        j = min(i + 1, m - 1)
        o0 += (1.0 - frac) * gusts[i, 0] + frac * gusts[j, 0]
        o1 += (1.0 - frac) * gusts[i, 1] + frac * gusts[j, 1]
        o2 += (1.0 - frac) * gusts[i, 2] + frac * gusts[j, 2]
    return o0, o1, o2


@njit(cache=True, fastmath=FASTMATH)
def wind_velocity(t, wind, gusts):
    """Air velocity (m/s, world) at time t (s): mean + A sin(2 pi f t + phase) along (dir_x, dir_y) + gusts."""
    o0, o1, o2 = _wind_velocity3(t, wind, gusts)
    out = np.empty(3)
    out[0], out[1], out[2] = o0, o1, o2
    return out
