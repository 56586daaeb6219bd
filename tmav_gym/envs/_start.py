"""Start states with the tether in a static equilibrium, ground contact included.

``sim.initial_state`` hangs the lumped chain as a free catenary (``sim.static_chain``) and then
clamps nodes below the ground to z = 0. Near the paper's target (r_d = [0, 0, 10] m with a 10 m
tether) the free catenary usually dips below the anchor, and the clamped shape is far from
equilibrium (elements stretched to 1e5 N). This module keeps ``sim.initial_state`` where its
catenary is valid and otherwise builds the equilibrium with the tether resting on the ground:

1. *touchdown*: a straight run on the ground from the anchor, carrying the horizontal tension H,
   then a catenary. Same recursion as ``sim._chain_end`` with element e carrying
   (H, max(V0 + e w, 0)): elements with V0 + e w < 0 lie flat, the touchdown node is partly
   carried by the ground; damped Newton on (H, V0).
2. *drape* (H = 0): the tether hangs straight down from the vehicle, each element stretched by the
   weight below it, down to a node less than one element above the ground; one slack element to
   the ground below it; the rest lies slack on the ground along an arc back to the anchor.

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
    """Newton on (H, V0) for the chain with a flat run on the ground; returns (ok, H, V0)."""
    w_total = w * ne
    # starting guess: a taut-ish chain (H ~ the weight), V0 from the vertical balance
    H = max(w_total * D / max(Z, 1e-3), 1e-3 * w_total)
    V0 = -0.5 * w_total
    x, z, xh, xv, zh, zv = _ground_chain_end(H, V0, L / ne, w, ea, ne)
    res = math.hypot(x - D, z - Z)
    for _ in range(300):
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
    g = n_int - m_h  # interior nodes on the ground; the touchdown node is the one below the hang
    out = np.zeros((n_int, 3))
    for k in range(m_h):  # node index counted from the anchor: vehicle side first
        i = n_int - 1 - k
        out[i] = (D * ex, D * ey, zs[k])
    if g == 0:  # the slack element runs from the lowest hanging node straight to the anchor
        if math.hypot(D, z_low) > l_u:
            return None
        return out
    # ground run: g elements from the anchor (node 0) to the touchdown node (node g, below the hang)
    S = 0.98 * g * l_u  # arc length, so that every chord is below l_u (slack)
    if D >= S:
        if D > g * l_u:
            return None
        for i in range(1, g + 1):
            f = i / g
            out[i - 1] = (f * D * ex, f * D * ey, 0.0)
        return out
    # circular arc in the ground plane through the anchor and (D, 0) with arc length S, bulging to
    # the left of e_h: chord D = 2 R sin(theta), arc S = 2 R theta -> sin(theta)/theta = D / S
    ratio = D / S
    lo, hi = 1e-12, math.pi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if math.sin(mid) / mid > ratio:
            lo = mid
        else:
            hi = mid
    theta = 0.5 * (lo + hi)
    R = S / (2.0 * theta)
    # centre at (D/2, R cos(theta)) in (along e_h, left of e_h) coordinates; counter-clockwise
    # from the anchor (angle 3 pi/2 - theta) to (D, 0) (angle 3 pi/2 + theta) through the bottom
    cx, cy = 0.5 * D, R * math.cos(theta)
    a0 = math.atan2(0.0 - cy, 0.0 - cx)
    for i in range(1, g + 1):
        a = a0 + 2.0 * theta * i / g
        u = cx + R * math.cos(a)
        v = cy + R * math.sin(a)
        out[i - 1] = (u * ex - v * ey, u * ey + v * ex, 0.0)
    out[g - 1] = (D * ex, D * ey, 0.0)  # the touchdown node exactly below the hang
    return out


def _valid_catenary(nodes: np.ndarray) -> bool:
    """sim.static_chain's result is its free catenary iff no node was clamped to the ground."""
    return bool(np.all(nodes[:, 2] > 0.0))


def start_state(position, velocity, *, params: np.ndarray, n_nodes: int) -> np.ndarray:
    """``sim.initial_state`` with the tether in a static equilibrium that may rest on the ground."""
    y = sim.initial_state(position, velocity, params=params, n_nodes=n_nodes)
    p = params
    if n_nodes <= 2 or p[P_TETHER_ON] == 0.0 or p[P_GROUND_ON] == 0.0 or p[P_TENSION_ONLY] == 0.0:
        return y
    top = np.asarray(position, dtype=np.float64)
    if math.hypot(top[0], top[1]) < 1e-6 and top[2] < 1e-6:
        return y  # the paper's take-off: the coil on the ground
    n_int = n_nodes - 2
    nodes = y[S_NODES:S_NODES + 3 * n_int].reshape(n_int, 3)
    L = p[P_TETHER_LENGTH]
    if math.sqrt(float(top @ top)) >= L or _valid_catenary(nodes):
        return y
    ne = n_nodes - 1
    l_u = L / ne
    w = p[P_LINEAR_DENSITY] * l_u * p[P_GRAVITY]
    ea = p[P_EA]
    D = math.hypot(top[0], top[1])
    ex, ey = (top[0] / D, top[1] / D) if D > 1e-9 else (1.0, 0.0)
    new = None
    if D > 1e-6:
        ok, H, V0 = touchdown_chain(D, float(top[2]), L, w, ea, ne)
        if ok:
            cand = touchdown_nodes(H, V0, ex, ey, l_u, w, ea, ne)
            if np.all(cand[:, 2] >= 0.0):
                new = cand
    if new is None:
        new = drape_nodes(top, L, w, ea, ne)
    if new is None:  # nothing fits (should not happen for |r| < L): keep the simulator's shape
        return y
    y[S_NODES:S_NODES + 3 * n_int] = new.ravel()
    return y
