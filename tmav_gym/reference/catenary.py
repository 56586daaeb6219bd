"""Independent reference: static shape of an elastic (extensible) catenary.

Used by the statics tests and ``benchmarks.statics``.  It is deliberately written from
the textbook equations (Irvine, *Cable Structures*, ch. 2; the same form is
used by FAST/MAP mooring solvers) and shares no code with the simulator.

Set-up and conventions
----------------------
* The cable is fixed at the anchor A = (0, 0, 0) and at the top end
  B = ``top`` = (x, y, z) (normally z > 0; z <= 0 is accepted when the
  horizontal span is > 0, e.g. the symmetric z = 0 textbook case).  It hangs in still air under its own weight only
  (no drag, no ground contact; if the curve dips below z = 0 this is only
  reported via ``z_min`` / ``dips_below_ground``).
* The cable lies in the vertical plane through A and B.  ``e_h`` is the unit
  vector of (x, y, 0); ``d = hypot(x, y)`` is the horizontal span and ``h = z``
  the height of B above A.
* ``s`` is the *unstretched* arc length measured from the anchor (s = 0) to
  the top (s = L).  ``w`` is the weight per unstretched length (N/m) and EA
  the axial stiffness (N); Hooke's law, dp/ds = 1 + T/EA.
* Tension components are taken along the direction of increasing s
  (from the anchor towards the top):
      T_h(s) = H            (constant, H > 0)
      T_v(s) = V_a + w s    (V_a = V_top - w L)
      T(s)   = sqrt(H^2 + T_v(s)^2)
  ``V_top`` = T_v(L) is the vertical component of tension at the top end.
  V_top > 0 means the cable pulls the top support *downwards*: the force the
  cable exerts on the top point is  -(H e_h + V_top e_z), i.e. the support must
  supply +V_top upward.  ``V_anchor`` = V_a = T_v(0); V_a < 0 means the
  tangent at the anchor points downward (the lowest point lies inside the
  span); the force the cable exerts on the anchor is  +(H e_h + V_a e_z).
* Shape (integrating dx/ds = H/T (1 + T/EA), dz/ds = T_v/T (1 + T/EA)):
      x(s) = H s/EA + (H/w) [asinh((V_a + w s)/H) - asinh(V_a/H)]
      z(s) = (V_a s + w s^2/2)/EA
             + (H/w) [sqrt(1 + ((V_a + w s)/H)^2) - sqrt(1 + (V_a/H)^2)]
  Written with asinh / sqrt these hold for either sign of V_a.
* The two end conditions x(L) = d, z(L) = h are solved for (H, V_top) with
  scipy.optimize.root (analytic Jacobian, log-H parametrisation to keep
  H > 0), then polished with Newton iterations to ~1e-12 m.
* d ~ 0 (top directly above the anchor): the only admissible static shape
  is a straight vertical line in tension (H = 0).  It is returned when the
  cable is long enough to be taut, i.e. the required anchor tension
  V_a >= 0; otherwise (a slack cable folded on itself) a ValueError is raised.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar, root

__all__ = ["elastic_catenary", "CatenaryResult"]

_VERTICAL_TOL_M = 1e-9  # horizontal span below which the vertical model is used


class CatenaryResult(dict):
    """dict of results with ``point_at`` and ``distance_to_curve`` methods.

    The methods are also stored as dict entries (``res["point_at"]``) so the
    result can be used purely as a dict.
    """

    def __init__(self, *, H, V_a, L, w, EA, e_h, n_points):
        super().__init__()
        self._H = float(H)
        self._Va = float(V_a)
        self._L = float(L)
        self._w = float(w)
        self._EA = float(EA)
        self._e_h = np.asarray(e_h, dtype=float)

        V_top = self._Va + self._w * self._L
        s = np.linspace(0.0, self._L, int(n_points))
        pts = self.point_at(s)
        # dense samples for distance queries / z_min
        self._s_dense = np.linspace(0.0, self._L, max(4001, int(n_points)))
        self._p_dense = self.point_at(self._s_dense)
        z_min, s_zmin = self._lowest_point()

        self.update(
            H=self._H,
            V_top=V_top,
            V_anchor=self._Va,
            tension_top=math.hypot(self._H, V_top),
            tension_anchor=math.hypot(self._H, self._Va),
            s=s,
            points=pts,
            e_h=self._e_h.copy(),
            length_m=self._L,
            weight_per_length_N_per_m=self._w,
            EA_N=self._EA,
            stretched_length_m=self.stretched_length(),
            z_min=z_min,
            s_at_z_min=s_zmin,
            dips_below_ground=bool(z_min < 0.0),
            point_at=self.point_at,
            distance_to_curve=self.distance_to_curve,
            tension_at=self.tension_at,
        )

    # ------------------------------------------------------------------ shape
    def _xz(self, s):
        s = np.asarray(s, dtype=float)
        H, Va, w, EA = self._H, self._Va, self._w, self._EA
        Tv = Va + w * s
        if H == 0.0:  # vertical straight cable (Va >= 0 guaranteed)
            x = np.zeros_like(s)
            z = s + (Va * s + 0.5 * w * s**2) / EA
            return x, z
        x = H * s / EA + (H / w) * (np.arcsinh(Tv / H) - np.arcsinh(Va / H))
        z = (Va * s + 0.5 * w * s**2) / EA + (H / w) * (
            np.hypot(1.0, Tv / H) - np.hypot(1.0, Va / H)
        )
        return x, z

    def point_at(self, s_values):
        """World positions (…, 3) at unstretched arc lengths ``s_values``
        (0 = anchor, L = top)."""
        s = np.asarray(s_values, dtype=float)
        x, z = self._xz(s)
        out = x[..., None] * self._e_h + z[..., None] * np.array([0.0, 0.0, 1.0])
        return out

    def tension_at(self, s_values):
        """Tension magnitude T(s) (N) at unstretched arc lengths."""
        s = np.asarray(s_values, dtype=float)
        return np.hypot(self._H, self._Va + self._w * s)

    def stretched_length(self):
        """Total stretched length  ∫ (1 + T/EA) ds."""
        H, Va, w, EA, L = self._H, self._Va, self._w, self._EA, self._L

        def F(tv):  # antiderivative of sqrt(H^2 + tv^2) d tv
            r = math.hypot(H, tv)
            return 0.5 * (tv * r + (H * H * math.asinh(tv / H) if H > 0 else 0.0))

        return L + (F(Va + w * L) - F(Va)) / (w * EA)

    def _lowest_point(self):
        # T_v(s*) = 0 at s* = -V_a / w; z is minimal there if inside (0, L).
        s_star = -self._Va / self._w
        if 0.0 < s_star < self._L:
            return float(self._xz(s_star)[1]), float(s_star)
        # T_v keeps one sign: z is monotonic, lowest point is an end
        zL = float(self._xz(self._L)[1])
        return (0.0, 0.0) if zL >= 0.0 else (zL, self._L)

    # --------------------------------------------------------------- distance
    def distance_to_curve(self, points):
        """Minimum Euclidean distance from each 3-D point to the continuous
        curve (dense sampling followed by bounded 1-D refinement in s)."""
        P = np.atleast_2d(np.asarray(points, dtype=float))
        if P.shape[-1] != 3:
            raise ValueError("points must have shape (3,) or (n, 3)")
        sd, pd = self._s_dense, self._p_dense
        out = np.empty(len(P))
        for k, p in enumerate(P):
            d2 = np.sum((pd - p) ** 2, axis=1)
            i = int(np.argmin(d2))
            lo, hi = sd[max(i - 1, 0)], sd[min(i + 1, len(sd) - 1)]
            res = minimize_scalar(
                lambda t: float(np.sum((self.point_at(t) - p) ** 2)),
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-13 * max(self._L, 1.0)},
            )
            out[k] = math.sqrt(min(res.fun, d2[i]))
        return out if np.ndim(points) > 1 else out[0]


# ---------------------------------------------------------------- solver
def _end_residual(H, V, d, h, L, w, EA):
    """Residual of the end conditions and its Jacobian w.r.t. (H, V_top)."""
    Va = V - w * L
    a, b = Va / H, V / H
    ra, rb = math.hypot(1.0, a), math.hypot(1.0, b)
    x = H * L / EA + (H / w) * (math.asinh(b) - math.asinh(a))
    z = (V * L - 0.5 * w * L * L) / EA + (H / w) * (rb - ra)
    dx_dH = L / EA + (math.asinh(b) - math.asinh(a) - b / rb + a / ra) / w
    dx_dV = (1.0 / rb - 1.0 / ra) / w
    dz_dH = dx_dV
    dz_dV = L / EA + (b / rb - a / ra) / w
    return np.array([x - d, z - h]), np.array([[dx_dH, dx_dV], [dz_dH, dz_dV]])


def _initial_guess(d, h, L, w):
    """Classical initial guess (Peyrot & Goulois; as in FAST/MAP)."""
    chord = math.hypot(d, h)
    if L <= chord:
        lam = 0.2
    else:
        lam = math.sqrt(max(3.0 * ((L * L - h * h) / (d * d) - 1.0), 1e-12))
        lam = min(lam, 1e6)
    H0 = max(abs(w * d / (2.0 * lam)), 1e-6 * w * L)
    V0 = 0.5 * w * (h / math.tanh(lam) + L)
    return H0, V0


def _solve_HV(d, h, L, w, EA):
    H0, V0 = _initial_guess(d, h, L, w)
    scale = max(w * L, 1e-12)

    def fun(u):  # u = (ln H, V / scale)
        H, V = math.exp(u[0]), u[1] * scale
        r, J = _end_residual(H, V, d, h, L, w, EA)
        Ju = J * np.array([H, scale])  # chain rule
        return r, Ju

    sol = root(fun, np.array([math.log(H0), V0 / scale]), jac=True, method="hybr",
               options={"xtol": 1e-14})
    if not sol.success:
        sol = root(fun, np.array([math.log(H0), V0 / scale]), jac=True, method="lm",
                   options={"xtol": 1e-15, "ftol": 1e-15})
    H, V = math.exp(sol.x[0]), sol.x[1] * scale

    # Newton polish in (H, V) with step halving to keep H > 0.
    for _ in range(50):
        r, J = _end_residual(H, V, d, h, L, w, EA)
        if np.max(np.abs(r)) < 1e-13 * max(1.0, L):
            break
        step = np.linalg.solve(J, -r)
        t = 1.0
        while H + t * step[0] <= 0.0:
            t *= 0.5
        H, V = H + t * step[0], V + t * step[1]

    r, _ = _end_residual(H, V, d, h, L, w, EA)
    if not np.all(np.isfinite(r)) or np.max(np.abs(r)) > 1e-10 * max(1.0, L):
        raise RuntimeError(
            f"elastic catenary did not converge (residual {r}, H={H}, V={V})"
        )
    return H, V


def elastic_catenary(
    top: tuple[float, float, float],
    length_m: float,
    weight_per_length_N_per_m: float,
    EA_N: float,
    n_points: int = 200,
) -> dict:
    """Static elastic catenary between the origin and ``top``.

    Returns a :class:`CatenaryResult` (a dict) with keys
    ``H`` (N, horizontal tension, > 0), ``V_top`` (N, vertical tension
    component at the top; > 0 = the cable pulls the top support downward),
    ``V_anchor`` (N, = V_top - w L; < 0 = tangent at the anchor points
    downward), ``tension_top``, ``tension_anchor`` (N, magnitudes),
    ``s`` (n_points unstretched arc lengths 0..L), ``points`` (n_points, 3),
    ``e_h`` (horizontal unit vector), ``z_min``, ``s_at_z_min``,
    ``dips_below_ground``, ``stretched_length_m``, plus callables
    ``point_at(s)``, ``distance_to_curve(points)`` and ``tension_at(s)``
    (also available as methods).
    """
    top = np.asarray(top, dtype=float)
    if top.shape != (3,):
        raise ValueError("top must be a 3-vector (x, y, z)")
    L = float(length_m)
    w = float(weight_per_length_N_per_m)
    EA = float(EA_N)
    if not (L > 0 and w > 0 and EA > 0):
        raise ValueError("length_m, weight_per_length_N_per_m and EA_N must be > 0")
    if n_points < 2:
        raise ValueError("n_points must be >= 2")
    h = float(top[2])
    d = math.hypot(top[0], top[1])
    if not np.all(np.isfinite(top)):
        raise ValueError("top must be finite")

    if d < _VERTICAL_TOL_M:
        # straight vertical cable: h = L + (V_a L + w L^2/2)/EA
        Va = (EA * (h - L) - 0.5 * w * L * L) / L
        if not h > 0:
            raise ValueError("top directly above/below the anchor needs z > 0")
        if Va < 0.0:
            raise ValueError(
                "top is (nearly) directly above the anchor and the cable is slack "
                f"(required anchor tension {Va:.6g} N < 0): no hanging catenary "
                "exists without ground contact; give a horizontal offset > "
                f"{_VERTICAL_TOL_M:g} m or a shorter cable"
            )
        return CatenaryResult(H=0.0, V_a=Va, L=L, w=w, EA=EA,
                              e_h=np.array([1.0, 0.0, 0.0]), n_points=n_points)

    e_h = np.array([top[0] / d, top[1] / d, 0.0])
    H, V = _solve_HV(d, h, L, w, EA)
    return CatenaryResult(H=H, V_a=V - w * L, L=L, w=w, EA=EA, e_h=e_h,
                          n_points=n_points)
