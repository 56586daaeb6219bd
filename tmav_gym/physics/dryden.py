"""Dryden turbulence, low-altitude form of MIL-HDBK-1797 / MIL-F-8785C (h < 1000 ft).

Two public functions:

* :func:`dryden_scales` - turbulence length scales ``L_u, L_v, L_w`` (m) and intensities
  ``sigma_u, sigma_v, sigma_w`` (m/s) from altitude and the wind speed at 20 ft.
* :func:`dryden_gusts` - a sampled time series of gust velocity (m/s) in the world frame
  (x, y horizontal, z up), made by passing unit white noise through the Dryden forming filters.

Units
-----
The handbook writes the low-altitude model in feet:

    L_w = h,    L_u = L_v = h / (0.177 + 0.000823 h)^1.2                 (h, L in ft)
    sigma_w = 0.1 W20,    sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

Everything here is SI. The only dimensional constant is the ``0.000823`` per foot, which becomes
``0.000823 / 0.3048`` per metre (~0.0027001 1/m); ``h`` in the leading factor of ``L_u`` scales
linearly, so the length comes out in the unit ``h`` goes in. The exponent terms are
dimensionless and ``sigma_w = 0.1 W20`` is a pure ratio, so W20 in m/s gives sigma in m/s.

Frozen turbulence (Taylor's hypothesis): the spatial spectra are turned into temporal ones with
the speed ``V`` of the vehicle through the air mass. For a vehicle hovering in a mean wind that
speed is the mean wind speed at its altitude, not its ground speed - callers should pass that.

Forming filters (MIL-HDBK-1797, low-altitude Dryden, with T = L / V):

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2
    H_w(s) = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) T_w s) / (1 + T_w s)^2

The handbook's ``pi`` belongs to its one-sided-PSD convention; rather than carry it, each filter
is realised here in time normalised by ``T`` with a gain that gives exactly unit stationary
variance, then multiplied by ``sigma``. The resulting autocorrelations are the handbook's:

    R_u(tau) = sigma_u^2 exp(-V tau / L_u)
    R_v(tau) = sigma_v^2 (1 - V tau / (2 L_v)) exp(-V tau / L_v)        (same form for w)

The filters are discretised *exactly* for a white-noise input (the sampled output has exactly
the autocorrelation above at lags ``k dt``, for any ``dt``, no zero-order-hold error), and the
filter state starts from its stationary distribution, so sample 0 already has variance sigma^2.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter
from scipy.special import gammainc

__all__ = [
    "FT_TO_M",
    "MIN_ALTITUDE_M",
    "MAX_ALTITUDE_M",
    "MIN_AIRSPEED_MPS",
    "dryden_scales",
    "dryden_gusts",
]

FT_TO_M = 0.3048  # m per international foot (exact)

# 0.000823 1/ft of MIL-HDBK-1797's low-altitude model, expressed per metre.
_LOWALT_SLOPE_PER_M = 0.000823 / FT_TO_M
_LOWALT_OFFSET = 0.177  # dimensionless, MIL-HDBK-1797 low-altitude model

MIN_ALTITUDE_M = 1.0
"""Altitudes below this (m) are raised to it: ``L_w = h`` would be zero at the ground, which
makes the filters singular (T = L / V = 0). 1 m is well below any hover height of interest."""

MAX_ALTITUDE_M = 1000.0 * FT_TO_M
"""Upper end (304.8 m) of the low-altitude model's range; higher altitudes are lowered to it.
At exactly 1000 ft the model is isotropic (L_u = L_v = L_w = 1000 ft, sigma_u = sigma_v =
sigma_w); extrapolating the formulas above it would give sigma_u < sigma_w, which the handbook
does not intend (it switches to its medium/high-altitude model there)."""

MIN_AIRSPEED_MPS = 0.5
"""Floor (m/s) on the airspeed used in the filters. T = L / V diverges as V -> 0 (a vehicle
hovering in calm air), and the frozen-turbulence picture then no longer holds anyway; 0.5 m/s
keeps time constants finite (e.g. T_u ~ 130 s at 10 m altitude) while leaving every real
windy case untouched."""

_SQRT3 = math.sqrt(3.0)


def _clamped_altitude_m(altitude_m: float) -> float:
    """Altitude (m) limited to [MIN_ALTITUDE_M, MAX_ALTITUDE_M]; raises on non-finite input."""
    h = float(altitude_m)
    if not math.isfinite(h):
        raise ValueError(f"altitude_m must be finite, got {altitude_m!r}")
    return min(max(h, MIN_ALTITUDE_M), MAX_ALTITUDE_M)


def dryden_scales(
    altitude_m: float, wind_speed_20ft_mps: float
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Low-altitude Dryden length scales and intensities (MIL-HDBK-1797 / MIL-F-8785C).

    Parameters
    ----------
    altitude_m:
        Height above ground, m. Clamped to ``[MIN_ALTITUDE_M, MAX_ALTITUDE_M]`` = [1, 304.8] m
        (see those constants for why).
    wind_speed_20ft_mps:
        Mean wind speed at 20 ft (6.096 m) above ground, ``W20``, m/s, >= 0. MIL-HDBK-1797 uses
        15 kt (7.7 m/s) for light, 30 kt for moderate, 45 kt for severe turbulence.

    Returns
    -------
    ((L_u, L_v, L_w), (sigma_u, sigma_v, sigma_w))
        Length scales in m and gust standard deviations in m/s. ``u`` is along the mean wind,
        ``v`` across it (horizontal), ``w`` vertical.
    """
    w20 = float(wind_speed_20ft_mps)
    if not math.isfinite(w20) or w20 < 0.0:
        raise ValueError(f"wind_speed_20ft_mps must be finite and >= 0, got {wind_speed_20ft_mps!r}")
    h = _clamped_altitude_m(altitude_m)

    # MIL-HDBK-1797 low-altitude: the common factor (0.177 + 0.000823 h), h in ft; in SI the
    # slope is 0.000823 / 0.3048 per metre, so here h is in m and the factor is unchanged.
    factor = _LOWALT_OFFSET + _LOWALT_SLOPE_PER_M * h

    # MIL-HDBK-1797 low-altitude: L_w = h; L_u = L_v = h / (0.177 + 0.000823 h)^1.2.
    # The leading h is linear, so with h in m the scales come out in m.
    l_w = h
    l_u = h / factor**1.2
    l_v = l_u

    # MIL-HDBK-1797 low-altitude: sigma_w = 0.1 W20; sigma_u / sigma_w = sigma_v / sigma_w
    # = 1 / (0.177 + 0.000823 h)^0.4. Both are ratios, so W20 in m/s gives sigma in m/s.
    sigma_w = 0.1 * w20
    sigma_u = sigma_w / factor**0.4
    sigma_v = sigma_u

    return (l_u, l_v, l_w), (sigma_u, sigma_v, sigma_w)


def _first_order_unit(h: float, n0: float, noise: np.ndarray) -> np.ndarray:
    """Unit-variance Dryden longitudinal process sampled every ``h`` time constants.

    The continuous filter 1 / (1 + T s) (MIL-HDBK-1797 H_u without its gain) driven by white noise
    is an Ornstein-Uhlenbeck process; its exact sampled form is the AR(1) recursion
    ``x_k = a x_{k-1} + sqrt(1 - a^2) e_k`` with ``a = exp(-h)``, ``h = dt / T = V dt / L_u``,
    whose stationary variance is 1 and autocorrelation exp(-k h) = exp(-V tau / L_u).

    ``n0``: unit normal for the stationary initial state (x_0 ~ N(0, 1)).
    ``noise``: (n - 1,) unit normals driving steps 1..n-1. Returns x_0..x_{n-1}, shape (n,).
    """
    n = noise.shape[0] + 1
    a = math.exp(-h)
    q = math.sqrt(-math.expm1(-2.0 * h))  # sqrt(1 - a^2), accurate for small h
    drive = np.zeros(n)
    drive[1:] = q * noise
    k = np.arange(n, dtype=np.float64)
    # x_k = a^k x_0 + sum_{j=1..k} a^(k-j) drive_j ; the sum is a one-pole IIR filter.
    return np.exp(-h * k) * n0 + lfilter([1.0], [1.0, -a], drive)


def _second_order_noise_chol(h: float) -> np.ndarray:
    """Cholesky factor of the exact discrete process-noise covariance of the v/w filter.

    Normalised-time state space of (1 + sqrt(3) p) / (1 + p)^2 (p = T s), controllable form:
        x' = A x + B xi,   A = [[0, 1], [-1, -2]],   B = [0, 1]^T,   y = [1, sqrt(3)] x,
    xi unit white noise. Stationary covariance P solves A P + P A^T + B B^T = 0: P = I / 4,
    so var(y) = 1/4 + 3/4 = 1. Over a step of h time constants,
        exp(A s) B = exp(-s) [s, 1 - s]^T,
        Q_d = int_0^h exp(-2 s) [[s^2, s (1 - s)], [s (1 - s), (1 - s)^2]] ds,
    and int_0^h s^m exp(-2 s) ds = m! / 2^(m+1) * P(m + 1, 2 h) with P the regularised lower
    incomplete gamma function, which is accurate for tiny h (no 1 - exp(..) cancellation).
    """
    x = 2.0 * h
    g1, g2, g3 = gammainc(1.0, x), gammainc(2.0, x), gammainc(3.0, x)
    i0, i1, i2 = 0.5 * g1, 0.25 * g2, 0.25 * g3  # int s^0, s^1, s^2 times exp(-2 s), 0..h
    q11 = i2
    q12 = i1 - i2
    q22 = i0 - 2.0 * i1 + i2
    l11 = math.sqrt(max(q11, 0.0))
    l21 = q12 / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return np.array([[l11, 0.0], [l21, l22]])


def _second_order_unit(h: float, n0: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """Unit-variance Dryden transverse (v or w) process sampled every ``h`` time constants.

    Exact sampling of the state space in :func:`_second_order_noise_chol`:
    ``x_k = A_d x_{k-1} + L e_k`` with ``A_d = exp(A h) = exp(-h) (I + h N)``,
    ``N = [[1, 1], [-1, -1]]`` (nilpotent, N^2 = 0), so ``A_d^m = exp(-m h) (I + m h N)`` and
        x_k = A_d^k x_0 + S0_k + h N S1_k,
        S0_k = sum_j a^(k-j) w_j,  S1_k = sum_j (k-j) a^(k-j) w_j,   a = exp(-h),
    both computed as cascaded one-pole filters (well conditioned even for a close to 1).
    Output autocorrelation (1 - k h / 2) exp(-k h), MIL-HDBK-1797's R_v / R_w.

    ``n0``: (2,) unit normals for the stationary initial state (x_0 ~ N(0, I/4)).
    ``noise``: (n - 1, 2) unit normals driving steps 1..n-1. Returns y_0..y_{n-1}, shape (n,).
    """
    n = noise.shape[0] + 1
    a = math.exp(-h)
    chol = _second_order_noise_chol(h)
    drive = np.zeros((n, 2))
    drive[1:] = noise @ chol.T
    s0 = lfilter([1.0], [1.0, -a], drive, axis=0)
    # sum_m m a^m z^-m = [a z^-1 / (1 - a z^-1)] * [1 / (1 - a z^-1)]: one more pole after S0.
    s1 = lfilter([0.0, a], [1.0, -a], s0, axis=0)

    x0 = 0.5 * np.asarray(n0, dtype=np.float64)  # stationary P = I / 4 -> std 1/2 per state
    k = np.arange(n, dtype=np.float64)
    ak = np.exp(-h * k)
    n_x0 = x0[0] + x0[1]  # N x0 = (x0_1 + x0_2) [1, -1]
    n_s1 = s1[:, 0] + s1[:, 1]  # N S1 = (S1_1 + S1_2) [1, -1]
    x1 = ak * (x0[0] + k * h * n_x0) + s0[:, 0] + h * n_s1
    x2 = ak * (x0[1] - k * h * n_x0) + s0[:, 1] - h * n_s1
    return x1 + _SQRT3 * x2


def dryden_gusts(
    rng: np.random.Generator,
    n_samples: int,
    dt_s: float,
    airspeed_mps: float,
    altitude_m: float,
    wind_speed_20ft_mps: float,
    mean_wind_direction_rad: float = 0.0,
) -> np.ndarray:
    """Sampled Dryden gust velocity (MIL-HDBK-1797 low-altitude), world frame, m/s.

    Parameters
    ----------
    rng:
        Source of the white noise; exactly ``5 * n_samples`` draws are taken with one call
        ``rng.standard_normal((n_samples, 5))`` (row 0: stationary initial states of the u, v, w
        filters; rows 1..: their driving noise), so the series is a deterministic function of
        the generator's state and the generator advances by the same amount every call.
    n_samples:
        Number of samples, >= 0. Sample ``k`` is the gust at time ``k * dt_s``.
    dt_s:
        Sample spacing, s, > 0. Any value is exact (no discretisation error).
    airspeed_mps:
        Speed of the vehicle relative to the mean air mass, m/s, >= 0 (for a hovering vehicle:
        the mean wind speed at its altitude). Floored at ``MIN_AIRSPEED_MPS`` = 0.5 m/s.
        It sets only the time scale T = L / V, not the gust intensity.
    altitude_m:
        Height above ground, m; clamped to [1, 304.8] m as in :func:`dryden_scales`.
    wind_speed_20ft_mps:
        Mean wind speed at 20 ft, ``W20``, m/s, >= 0; sets the intensities.
    mean_wind_direction_rad:
        Direction the mean wind blows *toward*, rad, measured in the horizontal plane from
        world +x toward +y. The longitudinal gust ``u`` is along it, the lateral gust ``v`` is
        90 deg counter-clockwise from it (seen from above, z up).

    Returns
    -------
    ndarray, shape (n_samples, 3), float64
        Gust velocity (x, y, z) in m/s, zero mean, with z up. Stationary from sample 0:
        std of the horizontal components along/across the wind is sigma_u / sigma_v, of z
        sigma_w (the sign of w is immaterial, the process being symmetric). Each call yields an
        independent segment; consecutive calls do not join continuously.
    """
    n = int(n_samples)
    if n != n_samples or n < 0:
        raise ValueError(f"n_samples must be a non-negative integer, got {n_samples!r}")
    dt = float(dt_s)
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
    v_air = float(airspeed_mps)
    if not math.isfinite(v_air) or v_air < 0.0:
        raise ValueError(f"airspeed_mps must be finite and >= 0, got {airspeed_mps!r}")
    psi = float(mean_wind_direction_rad)
    if not math.isfinite(psi):
        raise ValueError(f"mean_wind_direction_rad must be finite, got {mean_wind_direction_rad!r}")

    (l_u, l_v, l_w), (sigma_u, sigma_v, sigma_w) = dryden_scales(altitude_m, wind_speed_20ft_mps)
    out = np.zeros((n, 3), dtype=np.float64)
    if n == 0:
        return out

    # Floor on V (see MIN_AIRSPEED_MPS): keeps T = L / V finite for a vehicle in calm air.
    v_air = max(v_air, MIN_AIRSPEED_MPS)

    z = rng.standard_normal((n, 5))
    init, drive = z[0], z[1:]

    # Step length in filter time constants, h = dt / T = V dt / L (MIL-HDBK-1797: T = L / V).
    u = sigma_u * _first_order_unit(v_air * dt / l_u, init[0], drive[:, 0])
    v = sigma_v * _second_order_unit(v_air * dt / l_v, init[1:3], drive[:, 1:3])
    w = sigma_w * _second_order_unit(v_air * dt / l_w, init[3:5], drive[:, 3:5])

    # Turbulence axes (u along the mean wind, v across, w up) -> world x, y, z.
    c, s = math.cos(psi), math.sin(psi)
    out[:, 0] = c * u - s * v
    out[:, 1] = s * u + c * v
    out[:, 2] = w
    return out
