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

Slack/taut switches are impacts of about 50 us (d / node mass ~ 2e4 1/s). ``step_accurate`` locates
each one inside the 2 ms step by halving sub-steps around it; ``step_fixed`` takes one ROS2 step.
"""

import math

import numpy as np
from numba import njit

from .params import (
    P_GRAVITY,
    P_GROUND_ON,
    P_MASS,
    P_TETHER_ON,
    S_NODES,
    S_OMEGA,
    S_POS,
    S_QUAT,
    S_VEL,
)
from .tether import (
    axial_jacobian,
    element_drag,
    element_geometry,
    is_taut,
    node_forces,
    node_mass,
    tether_tension,
)
from .vehicle import angular_acceleration, frame_drag, quaternion_rate, rotation_matrix
from .wind import wind_velocity

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


@njit(cache=True)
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


@njit(cache=True)
def tether_state(state, t, p, wind, gusts, n):
    """Tether geometry and forces at a state: (nodes, vel, axis, length, rate, tension, node_force)."""
    nodes, vel = tether_arrays(state, n)
    axis, length, rate = element_geometry(nodes, vel)
    tension = tether_tension(length, rate, p)
    air = wind_velocity(t, wind, gusts)
    drag = element_drag(axis, vel, air, p)
    force = node_forces(axis, tension, drag, p)
    return nodes, vel, axis, length, rate, tension, force


@njit(cache=True)
def rates(state, wrench, t, p, wind, gusts, n):
    """F(state): the time derivative of the whole state under a held wrench [f, tau_1..3].

    Eq 6 for the vehicle: m r_ddot = f v + m g + D + F_t; eqs 1-5 for its attitude; eq 16 for the
    interior nodes. ``n`` is the node count (2 for free flight, where the tether is ignored).
    """
    dy = np.empty_like(state)
    q = state[S_QUAT:S_QUAT + 4]
    omega = state[S_OMEGA:S_OMEGA + 3]
    R = rotation_matrix(q)
    air = wind_velocity(t, wind, gusts)
    vel_vehicle = state[S_VEL:S_VEL + 3]
    drag = frame_drag(vel_vehicle, air, p)
    m = p[P_MASS]
    force = np.empty(3)
    for k in range(3):
        force[k] = wrench[0] * R[k, 2] + drag[k]
    force[2] -= m * p[P_GRAVITY]
    nf = n - 2
    if p[P_TETHER_ON] != 0.0:
        _, _, _, _, _, _, nforce = tether_state(state, t, p, wind, gusts, n)
        for k in range(3):
            force[k] += nforce[n - 1, k]
        mi = node_mass(n, p)
        for i in range(nf):
            for k in range(3):
                dy[S_NODES + 3 * i + k] = state[S_NODES + 3 * nf + 3 * i + k]
                dy[S_NODES + 3 * nf + 3 * i + k] = nforce[i + 1, k] / mi
    else:
        for j in range(S_NODES, state.shape[0]):
            dy[j] = 0.0
    for k in range(3):
        dy[S_POS + k] = vel_vehicle[k]
        dy[S_VEL + k] = force[k] / m
    dy[S_QUAT:S_QUAT + 4] = quaternion_rate(q, omega)
    dy[S_OMEGA:S_OMEGA + 3] = angular_acceleration(omega, wrench[1:4], p)
    return dy


@njit(cache=True)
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


@njit(cache=True)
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
    for e in range(ne):
        blk = -gh * kv[e] - gh * gh * kx[e]
        diag[e] += blk
        if e >= 1:
            diag[e - 1] += blk
            off[e] -= blk
    pivots_inv = np.empty((nb, 3, 3))
    mult = np.zeros((nb, 3, 3))
    pivots_inv[0] = inv3(diag[0])
    for b in range(1, nb):
        w = off[b] @ pivots_inv[b - 1]
        mult[b] = w
        pivots_inv[b] = inv3(diag[b] - w @ off[b])
    return pivots_inv, mult, off


@njit(cache=True)
def solve_stage(pivots_inv, mult, off, kx, masses, gh, rx, rv):
    """Solve (I - gh J) [kx; kv] = [rx; rv] for the (nb, 3) translational blocks."""
    nb = masses.shape[0]
    ne = kx.shape[0]
    rhs = np.empty((nb, 3))
    for b in range(nb):
        for k in range(3):
            rhs[b, k] = masses[b] * rv[b, k]
    # + gh Kx rx, element by element (the anchor's rx is zero)
    for e in range(ne):
        diff = rx[e].copy()
        if e >= 1:
            diff -= rx[e - 1]
        contrib = gh * (kx[e] @ diff)
        rhs[e] += contrib
        if e >= 1:
            rhs[e - 1] -= contrib
    for b in range(1, nb):
        rhs[b] -= mult[b] @ rhs[b - 1]
    kvel = np.empty((nb, 3))
    kvel[nb - 1] = pivots_inv[nb - 1] @ rhs[nb - 1]
    for b in range(nb - 2, -1, -1):
        kvel[b] = pivots_inv[b] @ (rhs[b] - off[b + 1] @ kvel[b + 1])
    kpos = rx + gh * kvel
    return kpos, kvel


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def _stretched(state, n, p):
    nodes, vel = tether_arrays(state, n)
    _, length, _ = element_geometry(nodes, vel)
    return is_taut(length, p)


@njit(cache=True)
def _jacobian_for(state, active, n, p):
    nodes, vel = tether_arrays(state, n)
    axis, length, rate = element_geometry(nodes, vel)
    tension = tether_tension(length, rate, p)
    # Elements made implicit while slack: no negative tension in the geometric stiffness term.
    for e in range(tension.shape[0]):
        tension[e] = max(tension[e], 0.0) if p[P_TETHER_ON] != 0.0 else 0.0
    return axial_jacobian(axis, length, rate, vel, tension, active, p)


@njit(cache=True)
def ros2_step(state, wrench, t, h, p, wind, gusts, n):
    """One ROS2 step of length h (s) under a held wrench; returns the new state (not yet projected)."""
    f0 = rates(state, wrench, t, p, wind, gusts, n)
    if p[P_TETHER_ON] == 0.0:
        # Nothing stiff: ROS2 with J = 0 is Heun's rule.
        y1 = state + h * f0
        f1 = rates(y1, wrench, t + h, p, wind, gusts, n)
        return state + 0.5 * h * (f0 + f1)
    nb = n - 1
    masses = np.full(nb, node_mass(n, p))
    masses[nb - 1] = p[P_MASS]
    gh = GAMMA * h
    active = _stretched(state, n, p) | _stretched(state + h * f0, n, p)
    kx, kv = _jacobian_for(state, active, n, p)
    pivots_inv, mult, off = factorise(kx, kv, masses, gh)
    rx, rv = _split(f0, n)
    k1 = f0.copy()
    y1 = state.copy()
    for _ in range(3):
        kpos, kvel = solve_stage(pivots_inv, mult, off, kx, masses, gh, rx, rv)
        _merge(k1, kpos, kvel, n)
        y1 = state + h * k1
        grown = _stretched(y1, n, p) & ~active
        if not grown.any():
            break
        active |= grown
        kx, kv = _jacobian_for(state, active, n, p)
        pivots_inv, mult, off = factorise(kx, kv, masses, gh)
    f1 = rates(y1, wrench, t + h, p, wind, gusts, n)
    r2 = f1 - 2.0 * k1
    rx2, rv2 = _split(r2, n)
    kpos, kvel = solve_stage(pivots_inv, mult, off, kx, masses, gh, rx2, rv2)
    k2 = r2.copy()
    _merge(k2, kpos, kvel, n)
    return state + h * (1.5 * k1 + 0.5 * k2)


@njit(cache=True)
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


@njit(cache=True)
def step_fixed(state, wrench, t, h, p, wind, gusts, n):
    """Advance by h with one ROS2 step (the fast default)."""
    return project(ros2_step(state, wrench, t, h, p, wind, gusts, n), n, p)


@njit(cache=True)
def step_accurate(state, wrench, t, h, p, wind, gusts, n, min_substep):
    """Advance by h with ROS2 sub-steps that locate every slack/taut switch.

    A sub-step across which any element changes between slack and stretched is halved until it is
    no longer than ``min_substep`` (s); the sub-step after a switch grows back by doubling.
    Returns (new state, number of ROS2 sub-steps taken).
    """
    y = state.copy()
    if p[P_TETHER_ON] == 0.0:
        return step_fixed(y, wrench, t, h, p, wind, gusts, n), 1
    done = 0.0
    trial = h
    count = 0
    before = _stretched(y, n, p)
    while done < h * (1.0 - 1e-12):
        hs = min(trial, h - done)
        y_new = project(ros2_step(y, wrench, t + done, hs, p, wind, gusts, n), n, p)
        count += 1
        after = _stretched(y_new, n, p)
        switched = False
        for e in range(after.shape[0]):
            if after[e] != before[e]:
                switched = True
                break
        if switched and hs > min_substep:
            trial = max(0.5 * hs, min_substep)
            continue
        y = y_new
        done += hs
        before = after
        trial = min(2.0 * hs, h) if not switched else hs
    return y, count
