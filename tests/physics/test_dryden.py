"""Tests of the low-altitude Dryden turbulence model (tmav_gym/physics/dryden.py).

Expected scales are computed here from MIL-HDBK-1797's formulas in *feet* (the handbook's own
units), independently of the module's SI code path, and checked against hand-computed numbers.
The statistical tests use seeded generators, so they are deterministic; the tolerances are
nevertheless chosen at about 4 standard deviations of each estimator (derived below), so they
would hold for essentially any seed and only fail if the model is wrong.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

try:
    from tmav_gym.physics.dryden import (
        MIN_AIRSPEED_MPS,
        dryden_gusts,
        dryden_scales,
    )
except ImportError:  # package not installed and repo root not on sys.path (plain `pytest`)
    import pathlib
    import sys

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
    from tmav_gym.physics.dryden import (
        MIN_AIRSPEED_MPS,
        dryden_gusts,
        dryden_scales,
    )

FT = 0.3048  # m per ft
KNOT_FTPS = 6076.12 / 3600.0  # ft/s per knot (1 nmi = 1852 m = 6076.12 ft)
KNOT_MPS = 1852.0 / 3600.0  # m/s per knot


def _scales_in_feet(h_m: float, w20_knots: float):
    """MIL-HDBK-1797 low-altitude Dryden, evaluated in ft and ft/s, returned in m and m/s."""
    h = h_m / FT  # ft
    w20 = w20_knots * KNOT_FTPS  # ft/s
    f = 0.177 + 0.000823 * h
    l_w = h
    l_u = h / f**1.2
    s_w = 0.1 * w20
    s_u = s_w / f**0.4
    return (l_u * FT, l_u * FT, l_w * FT), (s_u * FT, s_u * FT, s_w * FT)


# ---------------------------------------------------------------------------------- scales


def test_scales_match_feet_formula_at_10m_15kt():
    (l_u, l_v, l_w), (s_u, s_v, s_w) = dryden_scales(10.0, 15.0 * KNOT_MPS)
    (e_lu, e_lv, e_lw), (e_su, e_sv, e_sw) = _scales_in_feet(10.0, 15.0)
    assert l_u == pytest.approx(e_lu, rel=1e-6)
    assert l_v == pytest.approx(e_lv, rel=1e-6)
    assert l_w == pytest.approx(e_lw, rel=1e-6)
    assert s_u == pytest.approx(e_su, rel=1e-6)
    assert s_v == pytest.approx(e_sv, rel=1e-6)
    assert s_w == pytest.approx(e_sw, rel=1e-6)


def test_scales_hand_computed_10m_15kt():
    # By hand: h = 10 m = 32.808 ft; 0.177 + 0.000823 * 32.808 = 0.204001;
    # 0.204001^1.2 = 0.148443 -> L_u = 32.808 / 0.148443 ft = 221.02 ft = 67.37 m; L_w = 10 m.
    # W20 = 15 kt = 7.7167 m/s -> sigma_w = 0.77167 m/s; 0.204001^0.4 = 0.52944
    # -> sigma_u = 0.77167 / 0.52944 = 1.4575 m/s.
    (l_u, l_v, l_w), (s_u, s_v, s_w) = dryden_scales(10.0, 15.0 * KNOT_MPS)
    assert l_u == pytest.approx(67.37, abs=0.01)
    assert l_v == l_u
    assert l_w == pytest.approx(10.0, abs=1e-12)
    assert s_w == pytest.approx(0.7717, abs=1e-4)
    assert s_u == pytest.approx(1.4575, abs=2e-4)
    assert s_v == s_u


@pytest.mark.parametrize("h_m", [1.0, 3.0, 30.0, 150.0, 300.0])
@pytest.mark.parametrize("w20_kt", [0.0, 15.0, 45.0])
def test_scales_match_feet_formula_over_range(h_m, w20_kt):
    got = dryden_scales(h_m, w20_kt * KNOT_MPS)
    exp = _scales_in_feet(h_m, w20_kt)
    np.testing.assert_allclose(got[0], exp[0], rtol=1e-6)
    np.testing.assert_allclose(got[1], exp[1], rtol=1e-6, atol=1e-12)


def test_scales_altitude_clamped():
    w20 = 10.0
    # below 1 m (incl. ground and negative heights) -> the 1 m values
    assert dryden_scales(0.0, w20) == dryden_scales(1.0, w20)
    assert dryden_scales(-5.0, w20) == dryden_scales(1.0, w20)
    # above 1000 ft -> the 1000 ft values, where the low-altitude model is isotropic
    (l_u, l_v, l_w), (s_u, s_v, s_w) = dryden_scales(2000.0, w20)
    assert (l_u, l_v, l_w) == pytest.approx((304.8, 304.8, 304.8), rel=1e-12)
    assert (s_u, s_v, s_w) == pytest.approx((1.0, 1.0, 1.0), rel=1e-12)


def test_scales_reject_bad_input():
    with pytest.raises(ValueError):
        dryden_scales(10.0, -1.0)
    with pytest.raises(ValueError):
        dryden_scales(float("nan"), 5.0)


# ------------------------------------------------------------------------------ statistics

# Long series: h = 2 m, V = 30 m/s -> T_u = L_u / V = 15.41 m / 30 m/s = 0.514 s, T_w = 0.067 s.
# 200,000 samples at dt = 0.01 s are 2000 s = ~3900 u correlation times. For the AR(1) u process
# the relative sd of the sample std is sqrt(T_u / (2 * 2000 s)) = 1.1 %, so the 5 % tolerance is
# ~4.4 sd; the sd of the sample mean is sigma_u sqrt(2 T_u / 2000 s) = 0.023 sigma_u, tolerance
# 0.1 sigma_u is ~4.4 sd. Bartlett's formula gives the sd of the sample autocorrelation at lag
# T_u: sqrt((1 - 3 e^-2) * T_u / 2000 s) = 0.012, so 0.05 is ~4 sd. v has the same T and smaller
# estimator spread (its autocorrelation integrates to T/2, not T), w a far shorter T.
H_M = 2.0
V_MPS = 30.0
DT = 0.01
N = 200_000
W20 = 15.0 * KNOT_MPS


@pytest.fixture(scope="module")
def long_series():
    rng = np.random.default_rng(20240611)
    g = dryden_gusts(rng, N, DT, V_MPS, H_M, W20, mean_wind_direction_rad=0.0)
    return g, dryden_scales(H_M, W20)


def _acf(x: np.ndarray, k: int) -> float:
    x = x - x.mean()
    return float(x[:-k] @ x[k:] / (x @ x))


def test_series_shape_and_dtype(long_series):
    g, _ = long_series
    assert g.shape == (N, 3)
    assert g.dtype == np.float64
    assert np.all(np.isfinite(g))


def test_std_and_mean(long_series):
    g, (_, sigmas) = long_series
    for i, sigma in enumerate(sigmas):
        assert np.std(g[:, i]) == pytest.approx(sigma, rel=0.05), f"component {i}"
        assert abs(np.mean(g[:, i])) < 0.1 * sigma, f"component {i}"


def test_u_autocorrelation_exponential(long_series):
    g, ((l_u, _, _), _) = long_series
    t_u = l_u / V_MPS
    # sd of the estimator at these lags is <= ~0.013 (Bartlett), tolerance 0.05
    k1 = round(t_u / DT)
    assert math.exp(-k1 * DT / t_u) == pytest.approx(math.exp(-1.0), abs=0.01)  # lag ~ L_u / V
    for k in (round(0.5 * t_u / DT), k1, round(2.0 * t_u / DT)):
        assert _acf(g[:, 0], k) == pytest.approx(math.exp(-k * DT / t_u), abs=0.05), k
    # integral time scale: sum of the autocorrelation out to 4 T_u ~ T_u (1 - e^-4)
    # (estimator sd ~ 0.04 T_u here, measured over 30 seeds; tolerance 0.25 T_u)
    lags = range(1, round(4.0 * t_u / DT))
    integral = DT * (0.5 + sum(_acf(g[:, 0], k) for k in lags))
    assert integral == pytest.approx(t_u * (1 - math.exp(-4.0)), abs=0.25 * t_u)


def test_vw_autocorrelation_dryden_transverse(long_series):
    g, ((_, l_v, l_w), _) = long_series
    # R(tau) / sigma^2 = (1 - V tau / (2 L)) exp(-V tau / L): 0.5 e^-1 = 0.184 at tau = L / V and
    # zero at tau = 2 L / V (the exponential of u would give 0.37 and 0.135 there).
    for i, length in ((1, l_v), (2, l_w)):
        t = length / V_MPS
        for mult in (1.0, 2.0):
            k = round(mult * t / DT)
            tau_n = k * DT / t
            expected = (1.0 - 0.5 * tau_n) * math.exp(-tau_n)
            assert _acf(g[:, i], k) == pytest.approx(expected, abs=0.05), (i, mult)


def test_stationary_from_first_sample():
    # Across many independent short series, samples 0 and 1 must already have variance sigma^2
    # (no transient from a zero initial state). 4000 realisations: relative sd of a sample
    # variance is sqrt(2 / 4000) = 2.2 %, tolerance 10 %.
    rng = np.random.default_rng(7)
    h_m, v, w20 = 10.0, 8.0, 12.0
    _, sigmas = dryden_scales(h_m, w20)
    first = np.array([dryden_gusts(rng, 2, 0.05, v, h_m, w20) for _ in range(4000)])
    for i, sigma in enumerate(sigmas):
        for k in (0, 1):
            assert np.var(first[:, k, i]) == pytest.approx(sigma**2, rel=0.10), (i, k)


def test_mean_wind_direction_rotates_u_v():
    psi = 0.7
    g0 = dryden_gusts(np.random.default_rng(3), 2000, 0.02, 6.0, 15.0, 8.0, 0.0)
    g1 = dryden_gusts(np.random.default_rng(3), 2000, 0.02, 6.0, 15.0, 8.0, psi)
    c, s = math.cos(psi), math.sin(psi)
    rot = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose(g1[:, :2], g0[:, :2] @ rot.T, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(g1[:, 2], g0[:, 2])
    # direction pi/2: world x is minus the lateral gust, world y the longitudinal one
    g2 = dryden_gusts(np.random.default_rng(3), 2000, 0.02, 6.0, 15.0, 8.0, math.pi / 2)
    np.testing.assert_allclose(g2[:, 1], g0[:, 0], atol=1e-12)
    np.testing.assert_allclose(g2[:, 0], -g0[:, 1], atol=1e-12)


# ---------------------------------------------------------------------------- determinism


def test_same_seed_same_series_bit_for_bit():
    a = dryden_gusts(np.random.default_rng(42), 5000, 0.01, 5.0, 20.0, 10.0, 0.3)
    b = dryden_gusts(np.random.default_rng(42), 5000, 0.01, 5.0, 20.0, 10.0, 0.3)
    assert a.tobytes() == b.tobytes()


def test_different_seed_different_series():
    a = dryden_gusts(np.random.default_rng(42), 5000, 0.01, 5.0, 20.0, 10.0, 0.3)
    b = dryden_gusts(np.random.default_rng(43), 5000, 0.01, 5.0, 20.0, 10.0, 0.3)
    assert not np.array_equal(a, b)
    assert np.all(a != b)  # not even one sample in common


def test_rng_consumption_is_fixed():
    # exactly one standard_normal((n, 5)) draw: the generator ends where that draw leaves it
    rng = np.random.default_rng(5)
    dryden_gusts(rng, 100, 0.01, 5.0, 20.0, 10.0)
    ref = np.random.default_rng(5)
    ref.standard_normal((100, 5))
    assert rng.standard_normal() == ref.standard_normal()


# ------------------------------------------------------------------------------ edge cases


@pytest.mark.parametrize("altitude", [0.0, -1.0, 1e-9])
@pytest.mark.parametrize("airspeed", [0.0, 1e-12, MIN_AIRSPEED_MPS])
def test_no_nan_at_ground_and_zero_airspeed(altitude, airspeed):
    g = dryden_gusts(np.random.default_rng(0), 10_000, 0.01, airspeed, altitude, 15.0 * KNOT_MPS)
    assert g.shape == (10_000, 3)
    assert np.all(np.isfinite(g))
    assert np.any(g != 0.0)


def test_zero_airspeed_uses_floor():
    a = dryden_gusts(np.random.default_rng(1), 500, 0.01, 0.0, 10.0, 8.0)
    b = dryden_gusts(np.random.default_rng(1), 500, 0.01, MIN_AIRSPEED_MPS, 10.0, 8.0)
    np.testing.assert_array_equal(a, b)
    # with V = 0 taken literally, T = L / V is infinite and the series would be frozen
    assert MIN_AIRSPEED_MPS > 0.0
    assert np.all(np.diff(a, axis=0) != 0.0)


@pytest.mark.parametrize("dt", [1e-6, 1e-3, 1.0, 100.0])
def test_extreme_steps_finite(dt):
    # h = V dt / L from ~1e-7 to ~1e4 filter time constants per step
    g = dryden_gusts(np.random.default_rng(2), 1000, dt, 30.0, 1.0, 20.0)
    assert np.all(np.isfinite(g))
    _, sigmas = dryden_scales(1.0, 20.0)
    assert np.max(np.abs(g)) < 8.0 * max(sigmas)  # nothing blows up (8 sigma: p ~ 1e-15)


def test_calm_wind_gives_zero_gusts():
    g = dryden_gusts(np.random.default_rng(0), 100, 0.01, 5.0, 10.0, 0.0)
    assert np.array_equal(g, np.zeros((100, 3)))


def test_small_and_empty_series():
    assert dryden_gusts(np.random.default_rng(0), 0, 0.01, 5.0, 10.0, 8.0).shape == (0, 3)
    one = dryden_gusts(np.random.default_rng(0), 1, 0.01, 5.0, 10.0, 8.0)
    assert one.shape == (1, 3) and np.all(np.isfinite(one))


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(n_samples=-1),
        dict(dt_s=0.0),
        dict(dt_s=float("inf")),
        dict(airspeed_mps=-1.0),
        dict(wind_speed_20ft_mps=-2.0),
        dict(altitude_m=float("nan")),
    ],
)
def test_rejects_bad_input(kwargs):
    args = dict(
        n_samples=10, dt_s=0.01, airspeed_mps=5.0, altitude_m=10.0, wind_speed_20ft_mps=8.0
    )
    args.update(kwargs)
    with pytest.raises(ValueError):
        dryden_gusts(np.random.default_rng(0), **args)
