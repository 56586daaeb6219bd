"""The tether at rest in still air: the static shapes that start states are built from.

Three kinds of equilibrium of the lumped model (eqs 8, 16: tension-only elements, node weights,
no wind), tried in this order by :func:`static_tether`:

1. *catenary* (:func:`catenary_chain`): every element stretched, anchor force (H, V0); element e
   carries (H, V0 + e w) and stretches by its tension; Newton on (H, V0) matches the chain's
   end to the top (right above the anchor: H = 0, a straight vertical chain). Valid wherever it
   converges with every element stretched.
2. *drape* (H = 0, :func:`drape_nodes`): strands hang straight down, each element stretched by
   the weight below it, joined by one slack element. With the ground on: from the vehicle down to
   a node less than one element above the ground, then slack along the ground back to the anchor
   (an arc or a straight run); with the ground off: a strand below the anchor and one below the
   vehicle. Fits tops close above the anchor with slack to spare (most starts near the target).
3. *touchdown* (ground on, :func:`touchdown_chain`): a straight run on the ground from the anchor
   carrying the horizontal tension H, then a catenary (elements with V0 + e w < 0 lie flat).

Each candidate is checked by :func:`static_residual` (the largest unbalanced node force).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import (
    P_EA,
    P_GRAVITY,
    P_GROUND_ON,
    P_LINEAR_DENSITY,
    P_TENSION_ONLY,
    P_TETHER_LENGTH,
)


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
def static_residual(interior, top, L, w, ea, ground=True):
    """Largest unbalanced force (N) on an interior node of the chain at rest in still air
    (tension-only elements, each node's weight w; with the ground on, a node on it may press on it,
    and none may be below it)."""
    n_int = interior.shape[0]
    n = n_int + 2
    ne = n - 1
    l_u = L / ne
    pts = np.zeros((n, 3))
    for k in range(3):  # element by element: slice assignments compile numba's shape-error paths
        for i in range(n_int):
            pts[i + 1, k] = interior[i, k]
        pts[n - 1, k] = top[k]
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
        if ground and pts[i, 2] <= 1e-12:
            r = max(abs(f[i, 0]), abs(f[i, 1]), max(fz, 0.0))
        else:
            r = max(abs(f[i, 0]), abs(f[i, 1]), abs(fz))
        if (ground and pts[i, 2] < -1e-12) or not math.isfinite(r):
            r = math.inf
        worst = max(worst, r)
    return worst


RESIDUAL_TOL = 1e-4  # N, vs a node weight of 0.34 N (9 nodes, Table 2)


@njit(cache=True, error_model="numpy")
def _chain_end(H, V0, l_u, w, ea, ne, on_ground):
    """End (horizontal x, vertical z) of the chain with anchor force (H, V0), and d(x, z)/d(H, V0).

    Element e carries (H, V0 + e w) and stretches by its tension (eq 8). With ``on_ground``,
    elements whose vertical tension would be negative lie flat on the ground: (H, 0).
    """
    x = z = xh = xv = zh = zv = 0.0
    for e in range(ne):
        tv = V0 + e * w
        flat = on_ground and tv <= 0.0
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
def _chain_newton(D, Z, L, w, ea, ne, H, V0, on_ground):
    """Damped Newton on (H, V0) matching the chain's end to (D, Z); returns (end residual, H, V0)."""
    l_u = L / ne
    x, z, xh, xv, zh, zv = _chain_end(H, V0, l_u, w, ea, ne, on_ground)
    res = math.hypot(x - D, z - Z)
    for _ in range(200):
        if res < 1e-12 * L:
            break
        det = xh * zv - xv * zh
        if det == 0.0 or not math.isfinite(det):
            break
        dH = -(zv * (x - D) - xv * (z - Z)) / det
        dV = -(-zh * (x - D) + xh * (z - Z)) / det
        step = 1.0
        while H + step * dH <= 0.0 and step > 1e-30:
            step *= 0.5
        x1 = z1 = xh1 = xv1 = zh1 = zv1 = 0.0
        r1 = res
        for _ls in range(60):
            x1, z1, xh1, xv1, zh1, zv1 = _chain_end(H + step * dH, V0 + step * dV, l_u, w, ea, ne, on_ground)
            r1 = math.hypot(x1 - D, z1 - Z)
            if r1 < res or step < 1e-14:
                break
            step *= 0.5
        if not r1 < res:  # stalled
            break
        H += step * dH
        V0 += step * dV
        x, z, xh, xv, zh, zv, res = x1, z1, xh1, xv1, zh1, zv1, r1
    return res, H, V0


@njit(cache=True, error_model="numpy")
def _solve_chain(D, Z, L, w, ea, ne, H, V0, on_ground, restarts=True):
    """``_chain_newton`` from (H, V0), then, if that stalls and ``restarts``, from the lowest point
    at each node in turn (V0 = -(j + 1/2) w) with a few horizontal tensions; the best (residual, H, V0)."""
    res, H, V0 = _chain_newton(D, Z, L, w, ea, ne, H, V0, on_ground)
    w_total = w * ne
    if restarts and res > 1e-9 * L:
        for j in range(ne):
            for hf in (0.3, 0.03, 3.0, 0.003):
                r1, H1, V1 = _chain_newton(D, Z, L, w, ea, ne, hf * w_total, -(j + 0.5) * w, on_ground)
                if r1 < res:
                    res, H, V0 = r1, H1, V1
            if res <= 1e-9 * L:
                break
    return res, H, V0


@njit(cache=True, error_model="numpy")
def chain_nodes(H, V0, ex, ey, l_u, w, ea, ne, on_ground):
    """Interior nodes (ne-1, 3) of the chain with anchor force (H, V0) in the vertical plane of (ex, ey)."""
    out = np.empty((max(ne - 1, 0), 3))
    x = z = 0.0
    for e in range(ne - 1):
        tv = V0 + e * w
        if on_ground and tv < 0.0:
            tv = 0.0
        tn = math.sqrt(H * H + tv * tv)
        ls = l_u * (1.0 + tn / ea)
        x += ls * H / tn
        z += ls * tv / tn
        out[e, 0] = x * ex
        out[e, 1] = x * ey
        out[e, 2] = z
    return out


@njit(cache=True, error_model="numpy")
def catenary_chain(top, L, w, ea, ne, restarts=True):
    """Interior nodes (ne-1, 3) of the fully stretched chain from O to ``top`` (kind 1), from the
    continuous catenary's starting guess (as in MAP / FAST); with ``restarts``, from more starts
    if that one stalls (``_solve_chain``). A top right above the anchor (D = 0) has H = 0, where
    Newton on H cannot move: there the chain is the straight vertical one. Returns (converged: the
    chain's end meets ``top`` to within 1e-7 N of pull on an element, misfit EA / l_u, nodes); the
    result may not be an equilibrium: check ``static_residual``."""
    w_total = w * ne
    l_u = L / ne
    D = math.sqrt(top[0] * top[0] + top[1] * top[1])
    Z = top[2]
    if D == 0.0:
        # element e carries V0 + e w (N) and is l_u (1 + (V0 + e w) / EA) long: their sum is Z; every
        # element stretched iff V0 > 0, else (a hanging chain) the nodes are only a fallback
        V0 = (ea * (Z / l_u - ne) - 0.5 * w * ne * (ne - 1)) / ne
        out = np.zeros((max(ne - 1, 0), 3))
        z = 0.0
        for e in range(ne - 1):
            z += l_u * (1.0 + max(V0 + e * w, 0.0) / ea)
            out[e, 2] = z
        return V0 > 0.0, out
    ex, ey = top[0] / D, top[1] / D
    chord = math.sqrt(D * D + Z * Z)
    if chord >= L:
        T = ea * (chord / L - 1.0) + 0.5 * w_total
        H = T * D / chord
        V0 = T * Z / chord - 0.5 * w_total
    else:
        # continuous-catenary guess: L^2 - Z^2 = D^2 sinh^2(lam) / lam^2
        ratio = (L * L - Z * Z) / (D * D)
        lam = math.sqrt(3.0 * (ratio - 1.0)) if ratio > 1.0 + 1e-9 else 0.2
        lam = min(max(lam, 1e-3), 50.0)
        wl = w_total / L
        H = wl * D / (2.0 * lam)
        V0 = 0.5 * wl * (Z / math.tanh(lam) + L) - w_total
    res, H, V0 = _solve_chain(D, Z, L, w, ea, ne, H, V0, False, restarts)
    # a looser match is not an equilibrium: just below the height where a near-vertical chain's
    # lowest element goes taut, Newton stalls with the end short by that height difference
    return res * ea <= 1e-7 * l_u, chain_nodes(H, V0, ex, ey, l_u, w, ea, ne, False)


@njit(cache=True, error_model="numpy")
def touchdown_chain(top, L, w, ea, ne):
    """Interior nodes of the chain with a flat run on the ground from the anchor, then a catenary
    (kind 3); returns (converged, nodes)."""
    D = math.sqrt(top[0] * top[0] + top[1] * top[1])
    w_total = w * ne
    res, H, V0 = _solve_chain(D, top[2], L, w, ea, ne, 0.3 * w_total, -0.5 * w, True)
    ok = res < 1e-9 * L and H > 1e-9 * w_total
    return ok, chain_nodes(H, V0, top[0] / D, top[1] / D, L / ne, w, ea, ne, True)


def hanging_strands(top: np.ndarray, L: float, w: float, ea: float, ne: int) -> np.ndarray | None:
    """The H = 0 equilibrium without a ground (kind 2): k nodes hang below the anchor, the other
    ne-1-k below the vehicle, each element stretched by the weight below it, and the two lowest
    nodes are joined by one slack element. ``None`` if no k fits."""
    l_u = L / ne
    n_int = ne - 1
    D = math.hypot(top[0], top[1])
    ex, ey = (top[0] / D, top[1] / D) if D > 1e-9 else (1.0, 0.0)
    best, best_gap = None, math.inf
    for k in range(n_int + 1):
        m = n_int - k
        za = [-sum(l_u * (1.0 + (k - j) * w / ea) for j in range(i + 1)) for i in range(k)]
        zt = [top[2] - sum(l_u * (1.0 + (m - j) * w / ea) for j in range(i + 1)) for i in range(m)]
        za_low = za[-1] if za else 0.0
        zt_low = zt[-1] if zt else top[2]
        gap = math.hypot(D, zt_low - za_low)
        # the joining element must be slack, and a lone vehicle-side strand must hang, not stand
        if gap <= l_u and gap < best_gap:
            out = np.empty((n_int, 3))
            for i in range(k):
                out[i] = (0.0, 0.0, za[i])
            for i in range(m):
                out[n_int - 1 - i] = (D * ex, D * ey, zt[i])
            best, best_gap = out, gap
    return best


def static_tether(top, params: np.ndarray, n_nodes: int) -> np.ndarray:
    """Interior nodes (n-2, 3) of the tether at rest in still air from O to ``top`` (m).

    The first of catenary, drape (or hanging strands without a ground), touchdown that is an
    equilibrium (unbalanced force below ``RESIDUAL_TOL``); failing all, the candidate with the
    smallest unbalanced force. With the ground on, no node is below z = 0. When the catenary's first
    Newton start stalls, a hanging equilibrium with no node on the ground is taken before its
    restarts are tried: it is then the only equilibrium (a test checks the restarts find none).
    """
    p = params
    top = np.asarray(top, dtype=np.float64)
    ne = n_nodes - 1
    L = p[P_TETHER_LENGTH]
    l_u = L / ne
    w = p[P_LINEAR_DENSITY] * l_u * p[P_GRAVITY]
    ea = p[P_EA]
    ground = p[P_GROUND_ON] != 0.0
    tension_only = p[P_TENSION_ONLY] != 0.0

    def catenary(restarts):
        converged, nodes = catenary_chain(top, L, w, ea, ne, restarts)
        if ground:
            nodes[:, 2] = np.maximum(nodes[:, 2], 0.0)
        return converged, nodes, static_residual(nodes, top, L, w, ea, ground)

    def hanging():
        nodes = drape_nodes(top, L, w, ea, ne) if ground else hanging_strands(top, L, w, ea, ne)
        return nodes, (math.inf if nodes is None else static_residual(nodes, top, L, w, ea, ground))

    converged, best, best_res = catenary(False)
    if not converged:
        drape, drape_res = hanging()
        if drape_res < RESIDUAL_TOL and tension_only and (not ground or drape[:, 2].min() > 0.0):
            # an equilibrium with no node on the ground is the only one (the chain's energy is
            # convex, so every equilibrium is a minimum of it, and the stretched elements fix every
            # node), so the catenary's restarts, most of a reset's cost, can be skipped; nodes
            # lying on the ground could be rearranged, so there the catenary keeps precedence
            return drape
        _, best, best_res = catenary(True)
        if tension_only and drape_res < best_res:
            # near vertical, an unconverged chain pressed onto the ground can balance within
            # RESIDUAL_TOL while the drape balances exactly
            best, best_res = drape, drape_res
    if best_res < RESIDUAL_TOL or not tension_only:
        return best
    if converged:
        drape, drape_res = hanging()
    if drape_res < best_res:
        best, best_res = drape, drape_res
    if ground and best_res >= RESIDUAL_TOL and math.hypot(top[0], top[1]) > 1e-6:
        ok, cand = touchdown_chain(top, L, w, ea, ne)
        if ok:
            r = static_residual(cand, top, L, w, ea, ground)
            if r < best_res:
                best, best_res = cand, r
    return best


def following_velocities(interior: np.ndarray, top: np.ndarray, top_velocity: np.ndarray, l_u: float,
                         node_mass: float, damping: float, follow_time: float, ground: bool = True) -> np.ndarray:
    """Velocities (n-2, 3) of the interior nodes of a tether at rest in its static shape after its
    dampers (eq 10) have pulled it along for ``follow_time`` (s) behind a vehicle end moving at
    ``top_velocity`` (m/s), the anchor fixed and nodes lying on the ground held still.

    A start with every node at rest while the vehicle moves stretches the last element at the
    vehicle's speed, and its damper (d = 650 kg/s) pulls with hundreds of newtons at t = 0. One
    implicit step of the damped nodes from rest gives the velocities instead: the minimiser of
    ``sum_j (m_j / follow_time) |u_j|^2 + d sum_e rate_e(u)^2`` over the taut elements' stretching
    rates ``rate_e = (u_{e+1} - u_e) . t_e``. Where the tether can follow without stretching (a
    hanging or draped shape) its elements start at their static tension; a nearly straight taut
    tether could only follow by whipping sideways, and there it starts stretching, as it would.
    """
    nodes = np.vstack([np.zeros(3), np.asarray(interior, dtype=np.float64).reshape(-1, 3), top])
    d = np.diff(nodes, axis=0)
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    A, col, t_top = _following_system(nodes, d, length, l_u, node_mass, damping, follow_time, ground)
    u = np.zeros((nodes.shape[0] - 2, 3))
    if A.shape[1] == 0:  # every interior node on the ground
        return u
    b = np.zeros(A.shape[0])
    if length[-1] > l_u:  # a taut top element is stretched by the vehicle's velocity
        b[nodes.shape[0] - 2] = -t_top @ top_velocity
    u[col >= 0] = np.linalg.lstsq(A, b, rcond=None)[0].reshape(-1, 3)
    return u


@njit(cache=True, error_model="numpy")
def _following_system(nodes, d, length, l_u, node_mass, damping, follow_time, ground):
    """The least-squares rows of ``following_velocities`` (compiled: as Python loops they were most
    of an env reset): A (ne + 3 n_free, 3 n_free) over the free interior nodes' velocities, the
    column block ``col`` of each interior node (-1 on the ground), and the top element's weighted
    direction sqrt(d) t_e. ``d``, ``length``: the element vectors and lengths, computed by numpy so
    that the start states keep their bits."""
    ne = nodes.shape[0] - 1
    nf = ne - 1
    col = np.full(nf, -1, dtype=np.int64)
    n_free = 0
    for j in range(nf):
        if not ground or nodes[j + 1, 2] > 0.0:
            col[j] = n_free
            n_free += 1
    # rows: sqrt(d) rate_e (taut elements), then sqrt(m / follow_time) u (every free coordinate)
    A = np.zeros((ne + 3 * n_free, 3 * n_free))
    t_top = np.zeros(3)
    w_rate = math.sqrt(damping)
    for e in range(ne):  # element e joins nodes e and e+1 (interior j = e-1, e)
        if n_free == 0 or length[e] <= l_u:
            continue
        t = (w_rate * d[e, 0] / length[e], w_rate * d[e, 1] / length[e], w_rate * d[e, 2] / length[e])
        for k in range(3):
            if e >= 1 and col[e - 1] >= 0:
                A[e, 3 * col[e - 1] + k] -= t[k]
            if e < nf and col[e] >= 0:
                A[e, 3 * col[e] + k] += t[k]
            if e == ne - 1:
                t_top[k] = t[k]
    w_mass = math.sqrt(node_mass / follow_time)
    for i in range(3 * n_free):
        A[ne + i, i] = w_mass
    return A, col, t_top


@njit(cache=True, error_model="numpy")
def ground_coil(L, ne):
    """Interior nodes of a tether lying slack on the ground in a circle through O (the vehicle at
    O): chords of a circle of circumference 0.98 L are all shorter than l_u, so every element is slack."""
    radius = 0.98 * L / (2.0 * math.pi)
    out = np.zeros((max(ne - 1, 0), 3))
    for i in range(ne - 1):
        a = 2.0 * math.pi * (i + 1) / ne
        out[i, 0] = radius * math.sin(a)
        out[i, 1] = radius * (1.0 - math.cos(a))
    return out
