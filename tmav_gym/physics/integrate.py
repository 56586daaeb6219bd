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

The kernels of one step are compiled with ``error_model="numpy"``: a division by zero gives inf or
nan (which the envs flag as a non-finite state) instead of raising. Without the raise paths numba
can prune the reference counts (atomic adds) of their array arguments, ~7 % of a step.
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
    _element_jacobian_into,
    element_axial,
    element_drag,
    element_end_forces,
    element_geometry,
    node_forces,
    node_mass,
    tether_tension,
)
from .vehicle import _angular_acceleration3, _frame_drag3, _quaternion_rate4
from .wind import _wind_velocity3, wind_velocity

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


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _rates_core(state, f_thrust, tau0, tau1, tau2, t, p, wind, gusts, n, dy, axis, length, rate, tension):
    """``rates_into`` with the wrench as scalars (the hot path; no allocation)."""
    m = p[P_MASS]
    g = p[P_GRAVITY]
    air0, air1, air2 = _wind_velocity3(t, wind, gusts)
    q0, q1, q2, q3 = state[S_QUAT], state[S_QUAT + 1], state[S_QUAT + 2], state[S_QUAT + 3]
    # body Z axis in S_R (third column of the rotation matrix): the thrust direction v
    v0 = 2.0 * (q1 * q3 + q0 * q2)
    v1 = 2.0 * (q2 * q3 - q0 * q1)
    v2 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    dv0, dv1, dv2 = _frame_drag3(state[S_VEL], state[S_VEL + 1], state[S_VEL + 2], air0, air1, air2, p)
    fx = f_thrust * v0 + dv0
    fy = f_thrust * v1 + dv1
    fz = f_thrust * v2 + dv2 - m * g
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
            t0, t1, t2, l, lr, T = element_axial(bx - ax, by - ay, bz - az, bvx - avx, bvy - avy, bvz - avz,
                                                 l_u, ea, d, tension_only)
            ga0, ga1, ga2, gb0, gb1, gb2 = element_end_forces(
                t0, t1, t2, T, air0 - 0.5 * (avx + bvx), air1 - 0.5 * (avy + bvy), air2 - 0.5 * (avz + bvz), kd,
                half_weight)
            axis[e, 0], axis[e, 1], axis[e, 2] = t0, t1, t2
            length[e] = l
            rate[e] = lr
            tension[e] = T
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
    w0, w1, w2 = state[S_OMEGA], state[S_OMEGA + 1], state[S_OMEGA + 2]
    dq0, dq1, dq2, dq3 = _quaternion_rate4(q0, q1, q2, q3, w0, w1, w2)
    dy[S_QUAT], dy[S_QUAT + 1], dy[S_QUAT + 2], dy[S_QUAT + 3] = dq0, dq1, dq2, dq3
    dw0, dw1, dw2 = _angular_acceleration3(w0, w1, w2, tau0, tau1, tau2, p)
    dy[S_OMEGA], dy[S_OMEGA + 1], dy[S_OMEGA + 2] = dw0, dw1, dw2


@njit(cache=True, fastmath=FASTMATH)
def rates_into(state, wrench, t, p, wind, gusts, n, dy, axis, length, rate, tension):
    """F(state) into ``dy``: the time derivative of the whole state under a held wrench [f, tau_1..3].

    Eq 6 for the vehicle: m r_ddot = f v + m g + D + F_t (F_t by eq 17); eqs 1-5 for its attitude;
    eq 16 for the interior nodes, with eqs 8-13 per element. ``n`` is the node count (2 in free
    flight, where the tether is ignored). Also fills the per-element axis, stretched length,
    elongation rate and axial force, which the implicit step reuses for its Jacobian.
    """
    _rates_core(state, wrench[0], wrench[1], wrench[2], wrench[3], t, p, wind, gusts, n, dy, axis, length, rate,
                tension)


@njit(cache=True, fastmath=FASTMATH)
def rates(state, wrench, t, p, wind, gusts, n):
    """F(state), allocating (see ``rates_into``)."""
    dy = np.empty_like(state)
    ne = n - 1
    rates_into(state, wrench, t, p, wind, gusts, n, dy, np.empty((ne, 3)), np.empty(ne), np.empty(ne), np.empty(ne))
    return dy


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _inv9(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    """Inverse of the 3x3 matrix a (row-major scalars) by cofactors, as a row-major 9-tuple."""
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    inv_det = 1.0 / det
    return (
        c00 * inv_det,
        (a02 * a21 - a01 * a22) * inv_det,
        (a01 * a12 - a02 * a11) * inv_det,
        c01 * inv_det,
        (a00 * a22 - a02 * a20) * inv_det,
        (a02 * a10 - a00 * a12) * inv_det,
        c02 * inv_det,
        (a01 * a20 - a00 * a21) * inv_det,
        (a00 * a11 - a01 * a10) * inv_det,
    )


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _mm9(a, b):
    """a b for 3x3 blocks held as row-major 9-tuples."""
    return (
        a[0] * b[0] + a[1] * b[3] + a[2] * b[6],
        a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
        a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
        a[3] * b[0] + a[4] * b[3] + a[5] * b[6],
        a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
        a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
        a[6] * b[0] + a[7] * b[3] + a[8] * b[6],
        a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
        a[6] * b[2] + a[7] * b[5] + a[8] * b[8],
    )


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _store9(out, b, v):
    """out[b] = the row-major 9-tuple v, for a stack of 3x3 blocks."""
    out[b, 0, 0], out[b, 0, 1], out[b, 0, 2] = v[0], v[1], v[2]
    out[b, 1, 0], out[b, 1, 1], out[b, 1, 2] = v[3], v[4], v[5]
    out[b, 2, 0], out[b, 2, 1], out[b, 2, 2] = v[6], v[7], v[8]


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _stiffness_block(kx, kv, e, gh, gh2):
    """Element e's block -gh Kv - gh^2 Kx of S = M - gh Kv - gh^2 Kx, as a row-major 9-tuple."""
    return (
        -gh * kv[e, 0, 0] - gh2 * kx[e, 0, 0], -gh * kv[e, 0, 1] - gh2 * kx[e, 0, 1], -gh * kv[e, 0, 2] - gh2 * kx[e, 0, 2],
        -gh * kv[e, 1, 0] - gh2 * kx[e, 1, 0], -gh * kv[e, 1, 1] - gh2 * kx[e, 1, 1], -gh * kv[e, 1, 2] - gh2 * kx[e, 1, 2],
        -gh * kv[e, 2, 0] - gh2 * kx[e, 2, 0], -gh * kv[e, 2, 1] - gh2 * kx[e, 2, 1], -gh * kv[e, 2, 2] - gh2 * kx[e, 2, 2],
    )


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _factorise_into(kx, kv, masses, gh, off, pivots_inv, mult):
    """``factorise`` into preallocated (nb, 3, 3) blocks ``off``, ``pivots_inv``, ``mult``; the 3x3 blocks
    of one step are kept in registers."""
    nb = masses.shape[0]
    ne = kx.shape[0]
    gh2 = gh * gh
    zero9 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    _store9(off, 0, zero9)
    _store9(mult, 0, zero9)
    # block b's diagonal is M_b + (element b's block) + (element b+1's block); element b >= 1 also
    # couples blocks b-1 and b through off[b] = -(its block)
    blk = _stiffness_block(kx, kv, 0, gh, gh2) if ne > 0 else zero9
    piv = zero9
    for b in range(nb):
        mb = masses[b]
        d = (mb + blk[0], 0.0 + blk[1], 0.0 + blk[2],
             0.0 + blk[3], mb + blk[4], 0.0 + blk[5],
             0.0 + blk[6], 0.0 + blk[7], mb + blk[8])
        if b + 1 < ne:
            nxt = _stiffness_block(kx, kv, b + 1, gh, gh2)
            d = (d[0] + nxt[0], d[1] + nxt[1], d[2] + nxt[2], d[3] + nxt[3], d[4] + nxt[4], d[5] + nxt[5],
                 d[6] + nxt[6], d[7] + nxt[7], d[8] + nxt[8])
        else:
            nxt = zero9
        if b == 0:
            piv = _inv9(d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8])
        else:
            o = (-blk[0], -blk[1], -blk[2], -blk[3], -blk[4], -blk[5], -blk[6], -blk[7], -blk[8])
            _store9(off, b, o)
            mu = _mm9(o, piv)
            _store9(mult, b, mu)
            t = _mm9(mu, o)
            piv = _inv9(d[0] - t[0], d[1] - t[1], d[2] - t[2], d[3] - t[3], d[4] - t[4], d[5] - t[5],
                        d[6] - t[6], d[7] - t[7], d[8] - t[8])
        _store9(pivots_inv, b, piv)
        blk = nxt


@njit(cache=True, fastmath=FASTMATH)
def factorise(kx, kv, masses, gh):
    """Block Thomas forward factorisation of S = M - gh Kv - gh^2 Kx over nb = len(masses) blocks.

    Block b is node b+1 (the last block is the vehicle); element e joins blocks e-1 and e (e = 0
    joins the fixed anchor to block 0). Returns the inverted pivots and the elimination multipliers.
    """
    nb = masses.shape[0]
    off = np.empty((nb, 3, 3))  # off[b]: coupling of blocks b-1 and b (b >= 1)
    pivots_inv = np.empty((nb, 3, 3))
    mult = np.empty((nb, 3, 3))
    _factorise_into(kx, kv, masses, gh, off, pivots_inv, mult)
    return pivots_inv, mult, off


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _block_pos(b, nf):
    """Index in the state vector of translational block b's position (interior nodes, then the vehicle)."""
    return S_NODES + 3 * b if b < nf else S_POS


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _block_vel(b, nf):
    """Index in the state vector of translational block b's velocity."""
    return S_NODES + 3 * nf + 3 * b if b < nf else S_VEL


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _kx_coupling(kx, e, gh, r, nf):
    """gh Kx_e (rx_e - rx_{e-1}) for element e (the anchor's rx is zero), r a state-layout derivative."""
    ip = _block_pos(e, nf)
    iq = _block_pos(e - 1, nf) if e >= 1 else 0
    d0 = r[ip] - (r[iq] if e >= 1 else 0.0)
    d1 = r[ip + 1] - (r[iq + 1] if e >= 1 else 0.0)
    d2 = r[ip + 2] - (r[iq + 2] if e >= 1 else 0.0)
    return (
        gh * (kx[e, 0, 0] * d0 + kx[e, 0, 1] * d1 + kx[e, 0, 2] * d2),
        gh * (kx[e, 1, 0] * d0 + kx[e, 1, 1] * d1 + kx[e, 1, 2] * d2),
        gh * (kx[e, 2, 0] * d0 + kx[e, 2, 1] * d1 + kx[e, 2, 2] * d2),
    )


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _solve_stage_flat(pivots_inv, mult, off, kx, masses, gh, r, k, n):
    """``solve_stage`` on state-layout vectors: the translational blocks of ``r`` (a state derivative)
    in, those of ``k`` out; the other entries of ``k`` are left alone. ``k`` may be ``r``."""
    nb = masses.shape[0]
    ne = kx.shape[0]
    nf = n - 2
    # right-hand side M rv + gh Kx rx (element e adds to block e and takes from block e-1), forward
    # eliminated at once; kept in k's velocity slots
    c = _kx_coupling(kx, 0, gh, r, nf) if ne > 0 else (0.0, 0.0, 0.0)
    p0 = p1 = p2 = 0.0
    for b in range(nb):
        iv = _block_vel(b, nf)
        mb = masses[b]
        v0 = mb * r[iv] + c[0]
        v1 = mb * r[iv + 1] + c[1]
        v2 = mb * r[iv + 2] + c[2]
        if b + 1 < ne:
            c = _kx_coupling(kx, b + 1, gh, r, nf)
            v0 -= c[0]
            v1 -= c[1]
            v2 -= c[2]
        if b >= 1:
            v0 -= mult[b, 0, 0] * p0 + mult[b, 0, 1] * p1 + mult[b, 0, 2] * p2
            v1 -= mult[b, 1, 0] * p0 + mult[b, 1, 1] * p1 + mult[b, 1, 2] * p2
            v2 -= mult[b, 2, 0] * p0 + mult[b, 2, 1] * p1 + mult[b, 2, 2] * p2
        k[iv], k[iv + 1], k[iv + 2] = v0, v1, v2
        p0, p1, p2 = v0, v1, v2
    # back substitution, then kpos = rx + gh kvel
    x0 = x1 = x2 = 0.0
    for b in range(nb - 1, -1, -1):
        iv = _block_vel(b, nf)
        a0, a1, a2 = k[iv], k[iv + 1], k[iv + 2]
        if b < nb - 1:
            a0 -= off[b + 1, 0, 0] * x0 + off[b + 1, 0, 1] * x1 + off[b + 1, 0, 2] * x2
            a1 -= off[b + 1, 1, 0] * x0 + off[b + 1, 1, 1] * x1 + off[b + 1, 1, 2] * x2
            a2 -= off[b + 1, 2, 0] * x0 + off[b + 1, 2, 1] * x1 + off[b + 1, 2, 2] * x2
        x0 = pivots_inv[b, 0, 0] * a0 + pivots_inv[b, 0, 1] * a1 + pivots_inv[b, 0, 2] * a2
        x1 = pivots_inv[b, 1, 0] * a0 + pivots_inv[b, 1, 1] * a1 + pivots_inv[b, 1, 2] * a2
        x2 = pivots_inv[b, 2, 0] * a0 + pivots_inv[b, 2, 1] * a1 + pivots_inv[b, 2, 2] * a2
        k[iv], k[iv + 1], k[iv + 2] = x0, x1, x2
        ip = _block_pos(b, nf)
        k[ip] = r[ip] + gh * x0
        k[ip + 1] = r[ip + 1] + gh * x1
        k[ip + 2] = r[ip + 2] + gh * x2


@njit(cache=True, fastmath=FASTMATH)
def solve_stage(pivots_inv, mult, off, kx, masses, gh, rx, rv, kpos, kvel):
    """Solve (I - gh J) [kpos; kvel] = [rx; rv] for the (nb, 3) translational blocks (in place)."""
    n = masses.shape[0] + 1
    size = S_NODES + 6 * (n - 2)
    r = np.zeros(size)
    _merge(r, rx, rv, n)
    k = np.zeros(size)
    _solve_stage_flat(pivots_inv, mult, off, kx, masses, gh, r, k, n)
    _split_into(k, n, kpos, kvel)


@njit(cache=True, fastmath=FASTMATH)
def _split_into(dy, n, rx, rv):
    """Translational blocks (nb, 3) of a state derivative into rx, rv: interior nodes then the vehicle."""
    nb = n - 1
    nf = n - 2
    for b in range(nb):
        ip = _block_pos(b, nf)
        iv = _block_vel(b, nf)
        for k in range(3):
            rx[b, k] = dy[ip + k]
            rv[b, k] = dy[iv + k]


@njit(cache=True, fastmath=FASTMATH)
def _merge(out, kpos, kvel, n):
    nb = n - 1
    nf = n - 2
    for b in range(nb):
        ip = _block_pos(b, nf)
        iv = _block_vel(b, nf)
        for k in range(3):
            out[ip + k] = kpos[b, k]
            out[iv + k] = kvel[b, k]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _mark_stretched(state, dy, h, ahead, n, p, active):
    """Set ``active[e]`` for every element stretched (its axial law active) at the state and, with
    ``ahead``, at the explicit prediction state + h dy (positions only); returns how many it newly set."""
    ne = n - 1
    grown = 0
    tension_only = p[P_TENSION_ONLY] != 0.0
    l_u2 = (p[P_TETHER_LENGTH] / ne) ** 2
    nf = n - 2
    x0 = y0 = z0 = 0.0  # element e's near node, now and (a) at the prediction
    ax0 = ay0 = az0 = 0.0
    for e in range(ne):
        i = S_NODES + 3 * e if e < nf else S_POS
        x1, y1, z1 = state[i], state[i + 1], state[i + 2]
        stretched = (x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2 > l_u2
        if ahead:
            ax1 = x1 + h * dy[i]
            ay1 = y1 + h * dy[i + 1]
            az1 = z1 + h * dy[i + 2]
            stretched = stretched or (ax1 - ax0) ** 2 + (ay1 - ay0) ** 2 + (az1 - az0) ** 2 > l_u2
            ax0, ay0, az0 = ax1, ay1, az1
        if (stretched or not tension_only) and not active[e]:  # eq 8 literally: every element is active
            active[e] = True
            grown += 1
        x0, y0, z0 = x1, y1, z1
    return grown


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _axial_jacobian_state(axis, length, rate, state, tension, active, p, n, kx, kv):
    """``axial_jacobian`` into kx, kv, with the node velocities read from the state vector."""
    ne = n - 1
    nf = n - 2
    l_u = p[P_TETHER_LENGTH] / ne
    ea, d = p[P_EA], p[P_DAMPING]
    ax = ay = az = 0.0  # velocity of element e's near node (the anchor at first)
    for e in range(ne):
        j = _block_vel(e, nf)
        bx, by, bz = state[j], state[j + 1], state[j + 2]
        _element_jacobian_into(
            e, active[e], length[e], axis[e, 0], axis[e, 1], axis[e, 2], bx - ax, by - ay, bz - az,
            rate[e], tension[e], l_u, ea, d, kx, kv,
        )
        ax, ay, az = bx, by, bz


@njit(cache=True, fastmath=FASTMATH)
def _workspace(n, m):
    """Scratch arrays of one ROS2 step for n nodes and a state of length m, reused across steps."""
    ne = n - 1
    nb = n - 1
    return (
        np.empty(m),  # f0
        np.empty(m),  # y1
        np.empty(m),  # k1
        np.empty(m),  # k2
        np.empty((ne, 3)),  # axis
        np.empty(ne),  # length
        np.empty(ne),  # rate
        np.empty(ne),  # tension
        np.empty(ne),  # geo_tension
        np.empty(ne, dtype=np.bool_),  # active
        np.empty(nb),  # masses
        np.empty((ne, 3, 3)),  # kx
        np.empty((ne, 3, 3)),  # kv
        np.empty((nb, 3, 3)),  # off
        np.empty((nb, 3, 3)),  # pivots_inv
        np.empty((nb, 3, 3)),  # mult
    )


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _ros2_into(state, f_thrust, tau0, tau1, tau2, t, h, p, wind, gusts, n, ws, out):
    """``ros2_step`` into ``out`` with a ``_workspace``; ``out`` may be ``state`` (stepped in place)."""
    f0, y1, k1, k2, axis, length, rate, tension, geo_tension, active, masses, kx, kv, off, pivots_inv, mult = ws
    m = state.shape[0]
    _rates_core(state, f_thrust, tau0, tau1, tau2, t, p, wind, gusts, n, f0, axis, length, rate, tension)
    if p[P_TETHER_ON] == 0.0:
        # Nothing stiff: ROS2 with J = 0 is Heun's rule.
        for j in range(m):
            y1[j] = state[j] + h * f0[j]
        _rates_core(y1, f_thrust, tau0, tau1, tau2, t + h, p, wind, gusts, n, k2, axis, length, rate, tension)
        for j in range(m):
            out[j] = state[j] + 0.5 * h * (f0[j] + k2[j])
        return
    nb = n - 1
    ne = n - 1
    mi = node_mass(n, p)
    for b in range(nb - 1):
        masses[b] = mi
    masses[nb - 1] = p[P_MASS]
    gh = GAMMA * h
    # Elements made implicit while slack get no negative tension in the geometric stiffness term.
    for e in range(ne):
        active[e] = False
        geo_tension[e] = 0.0 if tension[e] < 0.0 else tension[e]
    _mark_stretched(state, f0, h, True, n, p, active)
    _axial_jacobian_state(axis, length, rate, state, geo_tension, active, p, n, kx, kv)
    _factorise_into(kx, kv, masses, gh, off, pivots_inv, mult)
    for j in range(m):
        k1[j] = f0[j]
    for _ in range(3):
        _solve_stage_flat(pivots_inv, mult, off, kx, masses, gh, f0, k1, n)
        for j in range(m):
            y1[j] = state[j] + h * k1[j]
        if _mark_stretched(y1, y1, 0.0, False, n, p, active) == 0:
            break
        _axial_jacobian_state(axis, length, rate, state, geo_tension, active, p, n, kx, kv)
        _factorise_into(kx, kv, masses, gh, off, pivots_inv, mult)
    _rates_core(y1, f_thrust, tau0, tau1, tau2, t + h, p, wind, gusts, n, k2, axis, length, rate, tension)
    for j in range(m):
        k2[j] -= 2.0 * k1[j]
    _solve_stage_flat(pivots_inv, mult, off, kx, masses, gh, k2, k2, n)
    for j in range(m):
        out[j] = state[j] + h * (1.5 * k1[j] + 0.5 * k2[j])


@njit(cache=True, fastmath=FASTMATH)
def ros2_step(state, wrench, t, h, p, wind, gusts, n):
    """One ROS2 step of length h (s) under a held wrench; returns the new state (not yet projected)."""
    out = np.empty(state.shape[0])
    _ros2_into(state, wrench[0], wrench[1], wrench[2], wrench[3], t, h, p, wind, gusts, n,
               _workspace(n, state.shape[0]), out)
    return out


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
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


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _step_fixed_inplace(y, f_thrust, tau0, tau1, tau2, t, h, p, wind, gusts, n, ws):
    """``step_fixed`` on y in place, with a ``_workspace``."""
    _ros2_into(y, f_thrust, tau0, tau1, tau2, t, h, p, wind, gusts, n, ws, y)
    project(y, n, p)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _step_substepped_inplace(y, f_thrust, tau0, tau1, tau2, t, h, p, wind, gusts, n, substeps, ws):
    """``step_substepped`` on y in place, with a ``_workspace``."""
    hs = h / substeps
    for k in range(substeps):
        _step_fixed_inplace(y, f_thrust, tau0, tau1, tau2, t + k * hs, hs, p, wind, gusts, n, ws)


@njit(cache=True, fastmath=FASTMATH)
def step_fixed(state, wrench, t, h, p, wind, gusts, n):
    """Advance by h with one ROS2 step (the fast default)."""
    return project(ros2_step(state, wrench, t, h, p, wind, gusts, n), n, p)


@njit(cache=True, fastmath=FASTMATH)
def step_substepped(state, wrench, t, h, p, wind, gusts, n, substeps):
    """Advance by h with ``substeps`` equal ROS2 steps (the accurate mode).

    Why not one 2 ms step: a stretched chain relaxes its strain through the dampers with rates up
    to about 4 EA / (l_u d) ~ 800 1/s (9 nodes), which a 2 ms ROS2 step keeps stable but not
    accurate (h lambda ~ 1.6); slack/taut snaps excite those modes. The default 64 sub-steps
    (31 us) meet the bars of the Radau comparison in ``benchmarks/accuracy.py`` in all three cases;
    16 were enough for the taut and slack cases but not for the paper's hover started from a
    vertical tether (8.8 % force error). Locating the switches inside a 2 ms step does not help:
    the kinks are not where the error comes from.
    """
    y = state.copy()
    _step_substepped_inplace(y, wrench[0], wrench[1], wrench[2], wrench[3], t, h, p, wind, gusts, n, substeps,
                             _workspace(n, state.shape[0]))
    return y
