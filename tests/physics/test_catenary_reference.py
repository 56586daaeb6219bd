"""Tests of the elastic-catenary reference (``tmav_gym.reference.catenary``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from tmav_gym.reference.catenary import elastic_catenary

W_TETHER = 0.028 * 9.796  # N/m
EA_TETHER = 2e9 * math.pi * 0.005**2  # N

# (top, L, w, EA): slack, V_a < 0 (dips below anchor), out-of-plane azimuth,
# stretched (L shorter than the chord), nearly taut stiff tether.
CASES = [
    ((2.0, 0.0, 9.5), 10.0, W_TETHER, EA_TETHER),
    ((8.0, 0.0, 1.0), 12.0, 1.0, 1e5),
    ((3.0, -4.0, 6.0), 11.0, 0.5, 2e4),
    ((3.0, 0.0, 4.0), 4.99, 1.0, 1e3),
    ((1.0, 2.0, 29.0), 29.1, W_TETHER, EA_TETHER),
]


@pytest.mark.parametrize("top,L,w,EA", CASES)
def test_end_point_reproduces_top(top, L, w, EA):
    r = elastic_catenary(top, L, w, EA)
    np.testing.assert_allclose(r["points"][0], 0.0, atol=1e-12)
    np.testing.assert_allclose(r["points"][-1], top, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.point_at(L), top, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r["point_at"](0.0), 0.0, atol=1e-12)
    assert r["points"].shape == (200, 3)
    np.testing.assert_allclose(r["s"], np.linspace(0, L, 200))
    # the curve lies in the vertical plane through both ends
    n = np.cross(r["e_h"], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(r["points"] @ n, 0.0, atol=1e-12)


def test_inextensible_limit_matches_textbook_symmetric_catenary():
    d, L, w = 10.0, 12.0, 1.3
    r = elastic_catenary((d, 0.0, 0.0), L, w, 1e12)
    # L = 2 a sinh(d / 2a), sag = a (cosh(d / 2a) - 1), H = w a
    a = brentq(lambda a: 2 * a * math.sinh(d / (2 * a)) - L, 0.1, 1e3, xtol=1e-14)
    sag = a * (math.cosh(d / (2 * a)) - 1.0)
    assert r["H"] == pytest.approx(w * a, rel=1e-8)
    assert r["V_top"] == pytest.approx(w * L / 2, rel=1e-8)
    assert r["V_anchor"] == pytest.approx(-w * L / 2, rel=1e-8)
    assert r["s_at_z_min"] == pytest.approx(L / 2, rel=1e-9)
    assert r["z_min"] == pytest.approx(-sag, abs=1e-8)
    assert r["dips_below_ground"]
    np.testing.assert_allclose(r.point_at(L / 2), [d / 2, 0.0, -sag], atol=1e-8)
    # whole shape: z = a cosh((x - d/2)/a) - a cosh(d/2a)
    x, z = r["points"][:, 0], r["points"][:, 2]
    z_ref = a * np.cosh((x - d / 2) / a) - a * math.cosh(d / (2 * a))
    np.testing.assert_allclose(z, z_ref, atol=1e-8)
    assert np.min(r["points"][:, 2]) >= r["z_min"] - 1e-12


@pytest.mark.parametrize("top,L,w,EA", CASES)
def test_force_balance(top, L, w, EA):
    r = elastic_catenary(top, L, w, EA)
    H, Vt, Va = r["H"], r["V_top"], r["V_anchor"]
    assert H > 0
    assert Vt - Va == pytest.approx(w * L, rel=1e-12)
    assert r["tension_top"] ** 2 == pytest.approx(H**2 + Vt**2, rel=1e-12)
    assert r["tension_anchor"] ** 2 == pytest.approx(H**2 + Va**2, rel=1e-12)

    # Recover tension components from the *shape* alone (finite differences
    # of point_at) and Hooke's law; H must be constant and T_v(s) = V_a + w s.
    s = np.linspace(0.0, L, 401)[1:-1]
    ds = 1e-5 * L
    tang = (r.point_at(s + ds) - r.point_at(s - ds)) / (2 * ds)  # dr/ds
    stretch = np.linalg.norm(tang, axis=1)  # = 1 + T/EA
    T = (stretch - 1.0) * EA
    T_expected = np.hypot(H, Va + w * s)
    if T_expected.min() / EA > 1e-4:  # strain resolvable by finite differences
        np.testing.assert_allclose(T, T_expected, rtol=1e-4)
    unit = tang / stretch[:, None]
    T_h = T_expected * (unit @ r["e_h"])
    T_v = T_expected * unit[:, 2]
    np.testing.assert_allclose(T_h, H, rtol=1e-7)
    np.testing.assert_allclose(T_v, Va + w * s, atol=1e-7 * r["tension_top"])
    np.testing.assert_allclose(r.tension_at(L), r["tension_top"], rtol=1e-12)
    np.testing.assert_allclose(r.tension_at(0.0), r["tension_anchor"], rtol=1e-12)


@pytest.mark.parametrize("top,L,w,EA", CASES)
def test_shape_matches_ode_integration(top, L, w, EA):
    """Closed form vs. direct integration of dx/ds = H/T (1+T/EA),
    dz/ds = T_v/T (1+T/EA) with the solved H, V_a."""
    r = elastic_catenary(top, L, w, EA)
    H, Va = r["H"], r["V_anchor"]

    def rhs(s, y):
        Tv = Va + w * s
        T = math.hypot(H, Tv)
        k = 1.0 + T / EA
        return [H / T * k, Tv / T * k]

    s_eval = np.linspace(0, L, 51)
    sol = solve_ivp(rhs, (0, L), [0.0, 0.0], t_eval=s_eval, rtol=1e-11, atol=1e-12)
    p = r.point_at(s_eval)
    np.testing.assert_allclose(p @ r["e_h"], sol.y[0], atol=1e-8)
    np.testing.assert_allclose(p[:, 2], sol.y[1], atol=1e-8)
    # stretched length = integral of (1 + T/EA) ds
    Lp = solve_ivp(lambda s, y: [1 + math.hypot(H, Va + w * s) / EA], (0, L), [0.0],
                   rtol=1e-12, atol=1e-14).y[0, -1]
    assert r["stretched_length_m"] == pytest.approx(Lp, rel=1e-10)


def test_taut_tether_case_is_physically_sensible():
    top, L = (2.0, 0.0, 9.5), 10.0
    r = elastic_catenary(top, L, W_TETHER, EA_TETHER)
    print(
        f"\nH={r['H']:.6f} N  V_top={r['V_top']:.6f} N  V_anchor={r['V_anchor']:.6f} N"
        f"  T_top={r['tension_top']:.6f} N  T_anchor={r['tension_anchor']:.6f} N"
        f"  z_min={r['z_min']:.3e} m  stretched L={r['stretched_length_m']:.9f} m"
    )
    # independent planning value 2.768 N
    assert r["tension_top"] == pytest.approx(2.768, rel=0.01)
    # weight of cable is w L = 2.743 N; top carries almost all of it here
    assert 0 < r["V_anchor"] < r["V_top"] < W_TETHER * L + r["V_anchor"] + 1e-12
    assert 0 < r["H"] < r["tension_top"]
    assert r["tension_anchor"] < r["tension_top"]
    assert not r["dips_below_ground"] and r["z_min"] == 0.0
    # tiny elastic stretch: T/EA ~ 1e-5
    assert 0 < r["stretched_length_m"] - L < 1e-3
    # curve bows below the chord (sags), stays within the chord's bounding box
    chord = np.outer(r["s"] / L, top)
    assert np.all(r["points"][1:-1, 2] <= chord[1:-1, 2] + 1e-12)
    assert np.all((r["points"][:, 0] >= -1e-12) & (r["points"][:, 0] <= 2 + 1e-12))


def test_distance_to_curve():
    r = elastic_catenary((8.0, 0.0, 1.0), 12.0, 1.0, 1e5)
    s = np.array([0.0, 0.37, 3.3, 6.01, 11.9, 12.0])
    on = r.point_at(s)
    np.testing.assert_allclose(r.distance_to_curve(on), 0.0, atol=1e-9)
    # offsets along the in-plane normal and out of plane
    ds = 1e-6
    tang = (r.point_at(s[1:-1] + ds) - r.point_at(s[1:-1] - ds)) / (2 * ds)
    tang /= np.linalg.norm(tang, axis=1)[:, None]
    out_of_plane = np.cross(r["e_h"], [0.0, 0.0, 1.0])
    normal = np.cross(tang, out_of_plane)
    delta = 0.01
    np.testing.assert_allclose(
        r.distance_to_curve(on[1:-1] + delta * normal), delta, rtol=1e-6)
    np.testing.assert_allclose(
        r.distance_to_curve(on[1:-1] + delta * out_of_plane), delta, rtol=1e-6)
    # a single point returns a scalar; far point beyond the top end
    far = np.array([8.0, 0.0, 4.0])
    assert r.distance_to_curve(far) == pytest.approx(3.0, rel=1e-9)


def test_vertical_top_directly_above_anchor():
    L, w, EA = 10.0, W_TETHER, EA_TETHER
    # taut vertical cable: straight line, T(s) = V_a + w s
    h = 10.0005
    r = elastic_catenary((0.0, 0.0, h), L, w, EA)
    assert r["H"] == 0.0
    np.testing.assert_allclose(r["points"][-1], [0, 0, h], atol=1e-12)
    np.testing.assert_allclose(r["points"][:, :2], 0.0)
    assert r["V_top"] - r["V_anchor"] == pytest.approx(w * L)
    assert r["V_anchor"] > 0
    # slack with no horizontal offset: no hanging shape -> clear error
    with pytest.raises(ValueError, match="slack"):
        elastic_catenary((0.0, 0.0, 9.5), L, w, EA)
    # a tiny (but nonzero) offset still solves as a catenary
    r2 = elastic_catenary((1e-3, 0.0, 9.5), L, w, EA)
    np.testing.assert_allclose(r2["points"][-1], [1e-3, 0, 9.5], atol=1e-9)


def test_bad_inputs():
    with pytest.raises(ValueError):
        elastic_catenary((1.0, 0.0, 1.0), -1.0, 1.0, 1e3)
    with pytest.raises(ValueError):
        elastic_catenary((1.0, 0.0), 2.0, 1.0, 1e3)
