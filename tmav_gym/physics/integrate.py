"""Time stepping of the coupled vehicle + tether state.

Why not the paper's RK4 at 2 ms: at Table 2's values the axial spring-dampers are stiff (fastest
eigenvalue about -8e4 1/s with 9 nodes), so explicit RK4 needs steps below about 3e-5 s.

The scheme here is ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999, SIAM J. Sci. Comput. 20(4)), a
two-stage, second-order, L-stable Rosenbrock method, made linearly implicit only in the stiff
axial forces (eqs 8-10) through their exact Jacobian; drag, gravity, thrust and the attitude
dynamics enter explicitly (for them the method is Heun's rule). For y' = F(y), gamma = 1 + 1/sqrt(2):

    (I - gamma h J) k1 = F(y0)
    (I - gamma h J) k2 = F(y0 + h k1) - 2 k1
    y1 = y0 + 3/2 h k1 + 1/2 h k2

For positions x and velocities v with J = [[0, I], [M^-1 Kx, M^-1 Kv]], each solve reduces to the
block-tridiagonal system (M - gamma h Kv - gamma^2 h^2 Kx) kv = M rv + gamma h Kx rx, kx = rx + gamma h kv,
over the interior nodes and the vehicle (3x3 blocks, block Thomas algorithm, O(nodes)).

The Jacobian covers every element that is stretched now, at an explicit prediction of the step, or
at the intermediate stage (re-factorised if that set grows): an element that snaps taut during a
step must be implicit in it, otherwise the step is unstable.

``step_fixed`` takes one ROS2 step per physics step (the fast default); ``step_substepped`` takes
several (the accurate mode; see its docstring for why sub-steps and not switch location).
"""

import math

import numpy as np
from numba import njit

from .params import (
    FASTMATH,
    P_DAMPING,
    P_EA,
    P_GRAVITY,
    P_GROUND_ON,
    P_LINEAR_DENSITY,
    P_MASS,
    P_RHO,
    P_TENSION_ONLY,
    P_TETHER_CD,
    P_TETHER_DIAM,
    P_TETHER_LENGTH,
    P_TETHER_ON,
    S_NODES,
    S_OMEGA,
    S_POS,
    S_QUAT,
    S_VEL,
)
from .tether import (
    MIN_LENGTH,
    axial_force,
    axial_jacobian,
    drag_on_element,
    element_drag,
    element_geometry,
    node_forces,
    node_mass,
    tether_tension,
)
from .vehicle import angular_acceleration, frame_drag, quaternion_rate
from .wind import wind_velocity

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


@njit(cache=True, fastmath=FASTMATH)
def tether_arrays(state, n):
    """All n node positions and velocities (anchor row 0 at rest at O, vehicle row n-1)."""
    nodes = np.zeros((n, 3))
    vel = np.zeros((n, 3))
    nf = n - 2
    for i in range(nf):
        for k in range(3):
            nodes[i + 1, k] = state[S_NODES + 3 * i + k]
            vel[i + 1, k] = state[S_NODES + 3 * nf + 3 * i + k]
    for k in range(3):
        nodes[n - 1, k] = state[S_POS + k]
        vel[n - 1, k] = state[S_VEL + k]
    return nodes, vel


@njit(cache=True, fastmath=FASTMATH)
def tether_state(state, t, p, wind, gusts, n):
    """Tether geometry and forces at a state: (nodes, vel, axis, length, rate, tension, node_force)."""
    nodes, vel = tether_arrays(state, n)
    axis, length, rate = element_geometry(nodes, vel)
    tension = tether_tension(length, rate, p)
    air = wind_velocity(t, wind, gusts)
    drag = element_drag(axis, vel, air, p)
    force = node_forces(axis, tension, drag, p)
    return nodes, vel, axis, length, rate, tension, force


@njit(cache=True, fastmath=FASTMATH)
def rates_into(state, wrench, t, p, wind, gusts, n, dy, axis, length, rate, tension):
    """F(state) into ``dy``: the time derivative of the whole state under a held wrench [f, tau_1..3].

    Eq 6 for the vehicle: m r_ddot = f v + m g + D + F_t (F_t by eq 17); eqs 1-5 for its attitude;
    eq 16 for the interior nodes, with eqs 8-13 per element. ``n`` is the node count (2 in free
    flight, where the tether is ignored). Also fills the per-element axis, stretched length,
    elongation rate and axial force, which the implicit step reuses for its Jacobian.
    """
    m = p[P_MASS]
    g = p[P_GRAVITY]
    air = wind_velocity(t, wind, gusts)
    q0, q1, q2, q3 = state[S_QUAT], state[S_QUAT + 1], state[S_QUAT + 2], state[S_QUAT + 3]
    # body Z axis in S_R (third column of the rotation matrix): the thrust direction v
    v0 = 2.0 * (q1 * q3 + q0 * q2)
    v1 = 2.0 * (q2 * q3 - q0 * q1)
    v2 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    dv = frame_drag(state[S_VEL:S_VEL + 3], air, p)
    fx = wrench[0] * v0 + dv[0]
    fy = wrench[0] * v1 + dv[1]
    fz = wrench[0] * v2 + dv[2] - m * g
    nf = n - 2
    iv = S_NODES + 3 * nf  # first interior node velocity
    for j in range(S_NODES, state.shape[0]):
        dy[j] = 0.0
    if p[P_TETHER_ON] != 0.0:
        ne = n - 1
        l_u = p[P_TETHER_LENGTH] / ne
        ea, d = p[P_EA], p[P_DAMPING]
        tension_only = p[P_TENSION_ONLY] != 0.0
        kd = 0.5 * p[P_RHO] * p[P_TETHER_CD] * p[P_TETHER_DIAM] * l_u
        half_weight = 0.5 * p[P_LINEAR_DENSITY] * l_u * g
        mi = node_mass(n, p)
        # node a (the anchor at first) and node b of each element
        ax = ay = az = 0.0
        avx = avy = avz = 0.0
        for e in range(ne):
            if e < nf:
                i = S_NODES + 3 * e
                bx, by, bz = state[i], state[i + 1], state[i + 2]
                j = iv + 3 * e
                bvx, bvy, bvz = state[j], state[j + 1], state[j + 2]
            else:
                bx, by, bz = state[S_POS], state[S_POS + 1], state[S_POS + 2]
                bvx, bvy, bvz = state[S_VEL], state[S_VEL + 1], state[S_VEL + 2]
            d0, d1, d2 = bx - ax, by - ay, bz - az
            l = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            t0 = t1 = t2 = 0.0
            lr = 0.0
            if l > MIN_LENGTH:
                t0, t1, t2 = d0 / l, d1 / l, d2 / l
                lr = t0 * (bvx - avx) + t1 * (bvy - avy) + t2 * (bvz - avz)
            axis[e, 0], axis[e, 1], axis[e, 2] = t0, t1, t2
            length[e] = l
            rate[e] = lr
            T = axial_force(l, lr, l_u, ea, d, tension_only)
            tension[e] = T
            D0, D1, D2 = drag_on_element(
                air[0] - 0.5 * (avx + bvx), air[1] - 0.5 * (avy + bvy), air[2] - 0.5 * (avz + bvz), t0, t1, t2, kd
            )
            # eq 16: +T t on node a, -T t on node b, half of drag and weight to each end
            ga0 = T * t0 + 0.5 * D0
            ga1 = T * t1 + 0.5 * D1
            ga2 = T * t2 + 0.5 * D2 - half_weight
            gb0 = -T * t0 + 0.5 * D0
            gb1 = -T * t1 + 0.5 * D1
            gb2 = -T * t2 + 0.5 * D2 - half_weight
            if e >= 1:
                j = iv + 3 * (e - 1)
                dy[j] += ga0
                dy[j + 1] += ga1
                dy[j + 2] += ga2
            if e < nf:
                j = iv + 3 * e
                dy[j] += gb0
                dy[j + 1] += gb1
                dy[j + 2] += gb2
            else:  # eq 17: the vehicle feels the last element's tension and half its drag and weight
                fx += gb0
                fy += gb1
                fz += gb2
            ax, ay, az = bx, by, bz
            avx, avy, avz = bvx, bvy, bvz
        for i in range(nf):
            for k in range(3):
                dy[S_NODES + 3 * i + k] = state[iv + 3 * i + k]
                dy[iv + 3 * i + k] /= mi
    for k in range(3):
        dy[S_POS + k] = state[S_VEL + k]
    dy[S_VEL] = fx / m
    dy[S_VEL + 1] = fy / m
    dy[S_VEL + 2] = fz / m
    dy[S_QUAT:S_QUAT + 4] = quaternion_rate(state[S_QUAT:S_QUAT + 4], state[S_OMEGA:S_OMEGA + 3])
    dy[S_OMEGA:S_OMEGA + 3] = angular_acceleration(state[S_OMEGA:S_OMEGA + 3], wrench[1:4], p)


@njit(cache=True, fastmath=FASTMATH)
def rates(state, wrench, t, p, wind, gusts, n):
    """F(state), allocating (see ``rates_into``)."""
    dy = np.empty_like(state)
    ne = n - 1
    rates_into(state, wrench, t, p, wind, gusts, n, dy, np.empty((ne, 3)), np.empty(ne), np.empty(ne), np.empty(ne))
    return dy


@njit(cache=True, fastmath=FASTMATH)
def inv3(a):
    """Inverse of a 3x3 matrix by cofactors."""
    out = np.empty((3, 3))
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    inv_det = 1.0 / det
    out[0, 0] = c00 * inv_det
    out[1, 0] = c01 * inv_det
    out[2, 0] = c02 * inv_det
    out[0, 1] = (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]) * inv_det
    out[1, 1] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) * inv_det
    out[2, 1] = (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) * inv_det
    out[0, 2] = (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]) * inv_det
    out[1, 2] = (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) * inv_det
    out[2, 2] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) * inv_det
    return out


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _mm3(a, b, out):
    """out = a b for 3x3 blocks (explicit loops: BLAS calls cost more than the product here)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _mv3_sub(a, x, out):
    """out -= a x for a 3x3 block and a 3-vector."""
    for i in range(3):
        out[i] -= a[i, 0] * x[0] + a[i, 1] * x[1] + a[i, 2] * x[2]


@njit(cache=True, fastmath=FASTMATH)
def factorise(kx, kv, masses, gh):
    """Block Thomas forward factorisation of S = M - gh Kv - gh^2 Kx over nb = len(masses) blocks.

    Block b is node b+1 (the last block is the vehicle); element e joins blocks e-1 and e (e = 0
    joins the fixed anchor to block 0). Returns the inverted pivots and the elimination multipliers.
    """
    nb = masses.shape[0]
    ne = kx.shape[0]
    diag = np.zeros((nb, 3, 3))
    off = np.zeros((nb, 3, 3))  # off[b]: coupling of blocks b-1 and b (b >= 1)
    for b in range(nb):
        for k in range(3):
            diag[b, k, k] = masses[b]
    gh2 = gh * gh
    for e in range(ne):
        for i in range(3):
            for j in range(3):
                blk = -gh * kv[e, i, j] - gh2 * kx[e, i, j]
                diag[e, i, j] += blk
                if e >= 1:
                    diag[e - 1, i, j] += blk
                    off[e, i, j] = -blk
    pivots_inv = np.empty((nb, 3, 3))
    mult = np.zeros((nb, 3, 3))
    tmp = np.empty((3, 3))
    pivots_inv[0] = inv3(diag[0])
    for b in range(1, nb):
        _mm3(off[b], pivots_inv[b - 1], mult[b])
        _mm3(mult[b], off[b], tmp)
        for i in range(3):
            for j in range(3):
                tmp[i, j] = diag[b, i, j] - tmp[i, j]
        pivots_inv[b] = inv3(tmp)
    return pivots_inv, mult, off


@njit(cache=True, fastmath=FASTMATH)
def solve_stage(pivots_inv, mult, off, kx, masses, gh, rx, rv):
    """Solve (I - gh J) [kx; kv] = [rx; rv] for the (nb, 3) translational blocks."""
    nb = masses.shape[0]
    ne = kx.shape[0]
    rhs = np.empty((nb, 3))
    for b in range(nb):
        for k in range(3):
            rhs[b, k] = masses[b] * rv[b, k]
    # + gh Kx rx, element by element (the anchor's rx is zero)
    diff = np.empty(3)
    for e in range(ne):
        for k in range(3):
            diff[k] = -gh * (rx[e, k] - (rx[e - 1, k] if e >= 1 else 0.0))
        _mv3_sub(kx[e], diff, rhs[e])  # rhs[e] += gh Kx (rx_e - rx_{e-1})
        if e >= 1:
            for k in range(3):
                diff[k] = -diff[k]
            _mv3_sub(kx[e], diff, rhs[e - 1])
    for b in range(1, nb):
        _mv3_sub(mult[b], rhs[b - 1], rhs[b])
    kvel = np.empty((nb, 3))
    acc = np.empty(3)
    for b in range(nb - 1, -1, -1):
        for k in range(3):
            acc[k] = rhs[b, k]
        if b < nb - 1:
            _mv3_sub(off[b + 1], kvel[b + 1], acc)
        for i in range(3):
            kvel[b, i] = pivots_inv[b, i, 0] * acc[0] + pivots_inv[b, i, 1] * acc[1] + pivots_inv[b, i, 2] * acc[2]
    kpos = rx + gh * kvel
    return kpos, kvel


@njit(cache=True, fastmath=FASTMATH)
def _split(dy, n):
    """Translational blocks (nb, 3) of a state derivative: interior nodes then the vehicle."""
    nb = n - 1
    nf = n - 2
    rx = np.empty((nb, 3))
    rv = np.empty((nb, 3))
    for i in range(nf):
        for k in range(3):
            rx[i, k] = dy[S_NODES + 3 * i + k]
            rv[i, k] = dy[S_NODES + 3 * nf + 3 * i + k]
    for k in range(3):
        rx[nb - 1, k] = dy[S_POS + k]
        rv[nb - 1, k] = dy[S_VEL + k]
    return rx, rv


@njit(cache=True, fastmath=FASTMATH)
def _merge(out, kpos, kvel, n):
    nb = n - 1
    nf = n - 2
    for i in range(nf):
        for k in range(3):
            out[S_NODES + 3 * i + k] = kpos[i, k]
            out[S_NODES + 3 * nf + 3 * i + k] = kvel[i, k]
    for k in range(3):
        out[S_POS + k] = kpos[nb - 1, k]
        out[S_VEL + k] = kvel[nb - 1, k]


@njit(cache=True, fastmath=FASTMATH)
def _stretched(state, n, p):
    """Which elements are stretched (their axial law active) at a state."""
    ne = n - 1
    out = np.empty(ne, dtype=np.bool_)
    if p[P_TENSION_ONLY] == 0.0:
        out[:] = True
        return out
    l_u2 = (p[P_TETHER_LENGTH] / ne) ** 2
    nf = n - 2
    x0 = y0 = z0 = 0.0
    for e in range(ne):
        if e < nf:
            i = S_NODES + 3 * e
            x1, y1, z1 = state[i], state[i + 1], state[i + 2]
        else:
            x1, y1, z1 = state[S_POS], state[S_POS + 1], state[S_POS + 2]
        out[e] = (x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2 > l_u2
        x0, y0, z0 = x1, y1, z1
    return out


@njit(cache=True, fastmath=FASTMATH)
def _stretched_ahead(state, dy, h, n, p):
    """Which elements are stretched at the explicit prediction state + h dy (positions only)."""
    ne = n - 1
    out = np.empty(ne, dtype=np.bool_)
    if p[P_TENSION_ONLY] == 0.0:
        out[:] = True
        return out
    l_u2 = (p[P_TETHER_LENGTH] / ne) ** 2
    nf = n - 2
    x0 = y0 = z0 = 0.0
    for e in range(ne):
        i = S_NODES + 3 * e if e < nf else S_POS
        x1 = state[i] + h * dy[i]
        y1 = state[i + 1] + h * dy[i + 1]
        z1 = state[i + 2] + h * dy[i + 2]
        out[e] = (x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2 > l_u2
        x0, y0, z0 = x1, y1, z1
    return out


@njit(cache=True, fastmath=FASTMATH)
def ros2_step(state, wrench, t, h, p, wind, gusts, n):
    """One ROS2 step of length h (s) under a held wrench; returns the new state (not yet projected)."""
    m = state.shape[0]
    ne = n - 1
    axis = np.empty((ne, 3))
    length = np.empty(ne)
    rate = np.empty(ne)
    tension = np.empty(ne)
    f0 = np.empty(m)
    rates_into(state, wrench, t, p, wind, gusts, n, f0, axis, length, rate, tension)
    y1 = np.empty(m)
    out = np.empty(m)
    if p[P_TETHER_ON] == 0.0:
        # Nothing stiff: ROS2 with J = 0 is Heun's rule.
        for j in range(m):
            y1[j] = state[j] + h * f0[j]
        f1 = rates(y1, wrench, t + h, p, wind, gusts, n)
        for j in range(m):
            out[j] = state[j] + 0.5 * h * (f0[j] + f1[j])
        return out
    nb = n - 1
    masses = np.full(nb, node_mass(n, p))
    masses[nb - 1] = p[P_MASS]
    gh = GAMMA * h
    _, vel = tether_arrays(state, n)
    # Elements made implicit while slack get no negative tension in the geometric stiffness term.
    geo_tension = np.maximum(tension, 0.0)
    active = _stretched(state, n, p) | _stretched_ahead(state, f0, h, n, p)
    kx, kv = axial_jacobian(axis, length, rate, vel, geo_tension, active, p)
    pivots_inv, mult, off = factorise(kx, kv, masses, gh)
    rx, rv = _split(f0, n)
    k1 = f0.copy()
    for _ in range(3):
        kpos, kvel = solve_stage(pivots_inv, mult, off, kx, masses, gh, rx, rv)
        _merge(k1, kpos, kvel, n)
        for j in range(m):
            y1[j] = state[j] + h * k1[j]
        grown = _stretched(y1, n, p) & ~active
        if not grown.any():
            break
        active |= grown
        kx, kv = axial_jacobian(axis, length, rate, vel, geo_tension, active, p)
        pivots_inv, mult, off = factorise(kx, kv, masses, gh)
    k2 = np.empty(m)
    rates_into(y1, wrench, t + h, p, wind, gusts, n, k2, axis, length, rate, tension)
    for j in range(m):
        k2[j] -= 2.0 * k1[j]
    rx2, rv2 = _split(k2, n)
    kpos, kvel = solve_stage(pivots_inv, mult, off, kx, masses, gh, rx2, rv2)
    _merge(k2, kpos, kvel, n)
    for j in range(m):
        out[j] = state[j] + h * (1.5 * k1[j] + 0.5 * k2[j])
    return out


@njit(cache=True, fastmath=FASTMATH)
def project(state, n, p):
    """After a step: unit quaternion, and (with the ground on) nothing below z = 0.

    Ground contact is a frictionless, perfectly inelastic floor: a node or the vehicle that crossed
    z = 0 is put back on it and loses its downward velocity.
    """
    qn = math.sqrt(state[S_QUAT] ** 2 + state[S_QUAT + 1] ** 2 + state[S_QUAT + 2] ** 2 + state[S_QUAT + 3] ** 2)
    for k in range(4):
        state[S_QUAT + k] /= qn
    if p[P_GROUND_ON] != 0.0:
        if state[S_POS + 2] < 0.0:
            state[S_POS + 2] = 0.0
            state[S_VEL + 2] = max(state[S_VEL + 2], 0.0)
        nf = n - 2
        for i in range(nf):
            iz = S_NODES + 3 * i + 2
            if state[iz] < 0.0:
                state[iz] = 0.0
                state[S_NODES + 3 * nf + 3 * i + 2] = max(state[S_NODES + 3 * nf + 3 * i + 2], 0.0)
    return state


@njit(cache=True, fastmath=FASTMATH)
def step_fixed(state, wrench, t, h, p, wind, gusts, n):
    """Advance by h with one ROS2 step (the fast default)."""
    return project(ros2_step(state, wrench, t, h, p, wind, gusts, n), n, p)


@njit(cache=True, fastmath=FASTMATH)
def step_substepped(state, wrench, t, h, p, wind, gusts, n, substeps):
    """Advance by h with ``substeps`` equal ROS2 steps (the accurate mode).

    Why not one 2 ms step: a stretched chain relaxes its strain through the dampers with rates up
    to about 4 EA / (l_u d) ~ 800 1/s (9 nodes), which a 2 ms ROS2 step keeps stable but not
    accurate (h lambda ~ 1.6); slack/taut snaps excite those modes. At 1/16 of 2 ms (h lambda ~ 0.1)
    the Radau comparison in ``benchmarks/accuracy.py`` meets its bars; locating the switches inside
    a 2 ms step does not, since the kinks are not where the error comes from.
    """
    y = state
    hs = h / substeps
    for k in range(substeps):
        y = step_fixed(y, wrench, t + k * hs, hs, p, wind, gusts, n)
    return y
