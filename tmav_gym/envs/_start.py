"""Start states with the tether in a static equilibrium, ground contact included.

``sim.initial_state`` hangs the lumped chain as a free catenary (``sim.static_chain``) and then
clamps nodes below the ground to z = 0. Near the paper's target (r_d = [0, 0, 10] m with a 10 m
tether) the free catenary usually dips below the anchor, and the clamped shape is far from
equilibrium (elements stretched to 1e5 N). This module keeps ``sim.initial_state`` where its
catenary is valid (unbalanced node force below ``RESIDUAL_TOL``) and otherwise builds the
equilibrium with the tether resting on the ground, trying in this order:

1. *drape* (H = 0): the tether hangs straight down from the vehicle, each element stretched by the
   weight below it, down to a node less than one element above the ground; one slack element to
   a node on the ground; the rest lies slack on the ground (an arc, or a straight run) back to the
   anchor. Fits most starts near the paper's target.
2. *touchdown*: a straight run on the ground from the anchor, carrying the horizontal tension H,
   then a catenary. Same recursion as ``sim._chain_end`` with element e carrying
   (H, max(V0 + e w, 0)): elements with V0 + e w < 0 lie flat, the touchdown node is partly
   carried by the ground; damped Newton on (H, V0).

Both are exact static equilibria of the lumped model in still air with tension-only elements and
the frictionless ground (``tether.tension_only`` and ``tether.ground`` on, the defaults); with
either off, ``sim.initial_state`` is used as is. Interior nodes start at rest.

(This belongs in ``sim.initial_state``; it lives here until the physics layer takes it over.)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import sim
from ..physics.params import (
    P_EA,
    P_GRAVITY,
    P_GROUND_ON,
    P_LINEAR_DENSITY,
    P_TENSION_ONLY,
    P_TETHER_LENGTH,
    P_TETHER_ON,
    S_NODES,
)


@njit(cache=True, error_model="numpy")
def _ground_chain_end(H, V0, l_u, w, ea, ne):
    """(x, z) of the chain's end and d(x, z)/d(H, V0); element e carries (H, max(V0 + e w, 0))."""
    x = z = xh = xv = zh = zv = 0.0
    for e in range(ne):
        tv = V0 + e * w
        flat = tv <= 0.0
        if flat:
            tv = 0.0
        tn = math.sqrt(H * H + tv * tv)
        t3 = tn * tn * tn
        x += l_u * H / tn + l_u * H / ea
        z += l_u * tv / tn + l_u * tv / ea
        xh += l_u * tv * tv / t3 + l_u / ea
        zh += -l_u * H * tv / t3
        if not flat:
            xv += -l_u * H * tv / t3
            zv += l_u * H * H / t3 + l_u / ea
    return x, z, xh, xv, zh, zv


@njit(cache=True, error_model="numpy")
def touchdown_chain(D, Z, L, w, ea, ne):
    """Newton on (H, V0) for the chain with a flat run on the ground; returns (ok, H, V0).
    Several starting points: j flat elements (V0 = -(j + 1/2) w) and a few horizontal tensions."""
    w_total = w * ne
    for j in range(ne):
        for hf in (0.3, 0.03, 3.0):
            ok, H, V0 = _touchdown_newton(D, Z, L, w, ea, ne, hf * w_total, -(j + 0.5) * w)
            if ok:
                return ok, H, V0
    return False, 0.0, 0.0


@njit(cache=True, error_model="numpy")
def _touchdown_newton(D, Z, L, w, ea, ne, H, V0):
    w_total = w * ne
    x, z, xh, xv, zh, zv = _ground_chain_end(H, V0, L / ne, w, ea, ne)
    res = math.hypot(x - D, z - Z)
    for _ in range(80):
        if res < 1e-11 * L:
            break
        det = xh * zv - xv * zh
        if det == 0.0 or not math.isfinite(det):
            break
        dH = -(zv * (x - D) - xv * (z - Z)) / det
        dV = -(-zh * (x - D) + xh * (z - Z)) / det
        step = 1.0
        while H + step * dH <= 1e-12 * w_total and step > 1e-30:
            step *= 0.5
        x1 = z1 = xh1 = xv1 = zh1 = zv1 = 0.0
        r1 = res
        for _ls in range(60):
            x1, z1, xh1, xv1, zh1, zv1 = _ground_chain_end(H + step * dH, V0 + step * dV, L / ne, w, ea, ne)
            r1 = math.hypot(x1 - D, z1 - Z)
            if r1 < res or step < 1e-14:
                break
            step *= 0.5
        if not r1 < res:  # stalled
            break
        H += step * dH
        V0 += step * dV
        x, z, xh, xv, zh, zv, res = x1, z1, xh1, xv1, zh1, zv1, r1
    ok = res < 1e-9 * L and H > 1e-9 * w_total
    return ok, H, V0


@njit(cache=True, error_model="numpy")
def touchdown_nodes(H, V0, ex, ey, l_u, w, ea, ne):
    out = np.empty((ne - 1, 3))
    x = z = 0.0
    for e in range(ne - 1):
        tv = V0 + e * w
        if tv < 0.0:
            tv = 0.0
        tn = math.sqrt(H * H + tv * tv)
        ls = l_u * (1.0 + tn / ea)
        x += ls * H / tn
        z += ls * tv / tn
        out[e, 0] = x * ex
        out[e, 1] = x * ey
        out[e, 2] = z
    return out


def drape_nodes(top: np.ndarray, L: float, w: float, ea: float, ne: int) -> np.ndarray | None:
    """The H = 0 equilibrium (see module docstring); ``None`` if it does not fit."""
    l_u = L / ne
    n_int = ne - 1
    D = math.hypot(top[0], top[1])
    Z = float(top[2])
    if D > 1e-9:
        ex, ey = top[0] / D, top[1] / D
    else:
        ex, ey = 1.0, 0.0
    # hanging interior nodes below the vehicle: the most that stay above the ground, each element
    # stretched by the weight of the hanging nodes below it
    best = None
    for m_h in range(n_int, -1, -1):
        zs = []
        zc = Z
        for k in range(m_h):
            zc -= l_u * (1.0 + (m_h - k) * w / ea)
            zs.append(zc)
        z_low = zs[-1] if zs else Z
        if m_h > 0 and z_low <= 0.0:
            continue
        best = (m_h, zs, z_low)
        break
    if best is None:
        return None
    m_h, zs, z_low = best
    if z_low > l_u:  # the element below the lowest hanging node would be taut: not this regime
        return None
    g = n_int - m_h  # interior nodes on the ground, node g (from the anchor) is the touchdown node
    out = np.zeros((n_int, 3))
    for k in range(m_h):  # node index counted from the anchor: vehicle side first
        i = n_int - 1 - k
        out[i] = (D * ex, D * ey, zs[k])
    if g == 0:  # the slack element runs from the lowest hanging node straight to the anchor
        if math.hypot(D, z_low) > l_u:
            return None
        return out
    # touchdown node G on the ground within one (slack) element of the lowest hanging node; the
    # g ground elements from the anchor to G are slack too
    r_t = math.sqrt(max(l_u * l_u - z_low * z_low, 0.0))  # horizontal reach of the touchdown element
    S = 0.98 * g * l_u
    if D <= g * l_u * (1.0 - 1e-6):
        dG = D  # G right below the hang
    elif D <= (1.0 - 1e-6) * (g * l_u + r_t):
        dG = (1.0 - 1e-6) * g * l_u  # the ground run straight out, G short of the hang
    else:
        return None
    if dG >= S:  # straight ground run, every chord dG / g < l_u
        for i in range(1, g + 1):
            f = i / g
            out[i - 1] = (f * dG * ex, f * dG * ey, 0.0)
        return out
    # circular arc in the ground plane through the anchor and G with arc length S:
    # chord dG = 2 R sin(theta), arc S = 2 R theta -> sin(theta) / theta = dG / S
    ratio = dG / S
    lo, hi = 1e-12, math.pi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if math.sin(mid) / mid > ratio:
            lo = mid
        else:
            hi = mid
    theta = 0.5 * (lo + hi)
    R = S / (2.0 * theta)
    # centre at (dG/2, R cos(theta)) in (along e_h, left of e_h) coordinates; counter-clockwise
    # from the anchor (angle 3 pi/2 - theta) to G (angle 3 pi/2 + theta) through the bottom
    cx, cy = 0.5 * dG, R * math.cos(theta)
    a0 = math.atan2(0.0 - cy, 0.0 - cx)
    for i in range(1, g + 1):
        a = a0 + 2.0 * theta * i / g
        u = cx + R * math.cos(a)
        v = cy + R * math.sin(a)
        out[i - 1] = (u * ex - v * ey, u * ey + v * ex, 0.0)
    out[g - 1] = (dG * ex, dG * ey, 0.0)
    return out


@njit(cache=True, error_model="numpy")
def static_residual(interior, top, L, w, ea):
    """Largest unbalanced force (N) on an interior node of the chain at rest in still air
    (tension-only elements, each node's weight w, a node on the ground may only press on it)."""
    n_int = interior.shape[0]
    n = n_int + 2
    ne = n - 1
    l_u = L / ne
    pts = np.zeros((n, 3))
    pts[1:n - 1] = interior
    pts[n - 1] = top
    f = np.zeros((n, 3))
    for e in range(ne):
        d0 = pts[e + 1, 0] - pts[e, 0]
        d1 = pts[e + 1, 1] - pts[e, 1]
        d2 = pts[e + 1, 2] - pts[e, 2]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if length > l_u:
            t = ea * (length - l_u) / l_u / length
            f[e, 0] += t * d0
            f[e, 1] += t * d1
            f[e, 2] += t * d2
            f[e + 1, 0] -= t * d0
            f[e + 1, 1] -= t * d1
            f[e + 1, 2] -= t * d2
    worst = 0.0
    for i in range(1, n - 1):
        fz = f[i, 2] - w
        if pts[i, 2] <= 1e-12:
            r = max(abs(f[i, 0]), abs(f[i, 1]), max(fz, 0.0))
        else:
            r = max(abs(f[i, 0]), abs(f[i, 1]), abs(fz))
        if pts[i, 2] < -1e-12 or not math.isfinite(r):
            r = math.inf
        worst = max(worst, r)
    return worst


RESIDUAL_TOL = 1e-4  # N, vs a node weight of 0.34 N (9 nodes, Table 2)


def start_state(position, velocity, *, params: np.ndarray, n_nodes: int) -> np.ndarray:
    """``sim.initial_state`` with the tether in a static equilibrium that may rest on the ground.

    ``sim.initial_state``'s shape is kept when it is an equilibrium (unbalanced force below
    ``RESIDUAL_TOL``); otherwise the drape, then the touchdown shape; failing all, the candidate
    with the smallest unbalanced force.
    """
    y = sim.initial_state(position, velocity, params=params, n_nodes=n_nodes)
    p = params
    if n_nodes <= 2 or p[P_TETHER_ON] == 0.0 or p[P_GROUND_ON] == 0.0 or p[P_TENSION_ONLY] == 0.0:
        return y
    top = np.asarray(position, dtype=np.float64)
    if math.hypot(top[0], top[1]) < 1e-6 and top[2] < 1e-6:
        return y  # the paper's take-off: the coil on the ground
    n_int = n_nodes - 2
    L = p[P_TETHER_LENGTH]
    ne = n_nodes - 1
    l_u = L / ne
    w = p[P_LINEAR_DENSITY] * l_u * p[P_GRAVITY]
    ea = p[P_EA]
    nodes = y[S_NODES:S_NODES + 3 * n_int].reshape(n_int, 3)
    best_res = static_residual(nodes, top, L, w, ea)
    if best_res < RESIDUAL_TOL:
        return y
    best = None
    D = math.hypot(top[0], top[1])
    ex, ey = (top[0] / D, top[1] / D) if D > 1e-9 else (1.0, 0.0)
    # the drape is cheap and fits most starts near the target; the touchdown Newton covers the rest
    drape = drape_nodes(top, L, w, ea, ne)
    if drape is not None:
        r = static_residual(drape, top, L, w, ea)
        if r < best_res:
            best, best_res = drape, r
    if best_res >= RESIDUAL_TOL and D > 1e-6:
        ok, H, V0 = touchdown_chain(D, float(top[2]), L, w, ea, ne)
        if ok:
            cand = touchdown_nodes(H, V0, ex, ey, l_u, w, ea, ne)
            r = static_residual(cand, top, L, w, ea)
            if r < best_res:
                best, best_res = cand, r
    if best is not None:
        y[S_NODES:S_NODES + 3 * n_int] = best.ravel()
    return y
