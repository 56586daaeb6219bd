"""The ROS2 step: one implementation for one simulation and for blocks of simulations stored as lanes.

Why not the paper's RK4 at 2 ms: at Table 2's values the axial spring-dampers are stiff (fastest
eigenvalue about -8e4 1/s with 9 nodes), so explicit RK4 needs steps below about 3e-5 s.

The scheme is ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999, SIAM J. Sci. Comput. 20(4)), a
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
step must be implicit in it, otherwise the step is unstable. A block repeats the stage solve only in
the lanes that grew their set (the lane list ``todo``), as each lane would alone.

Lanes: a block holds W simulations side by side; the state ``Y`` is (m, W), ``Y[j, l]`` is entry j
of the state vector of simulation l (the layout of ``params``). Every loop runs over the lanes
innermost and calls the per-element and per-block arithmetic of the inline helpers of ``tether``,
``vehicle`` and ``wind``. Consecutive lanes are independent, so the core overlaps their chains of
divisions and square roots (one simulation alone is one such chain, which leaves most of the core
idle); LLVM vectorises only a few of these loops (docs/speed.md). Lanes never interact: simulation l
of a block gets the same result whatever the other lanes hold. One simulation is a block of one lane
(``rates``, ``step_held``, and ``sim.advance``, ``sim.run_baseline``, the single env).

The block factorisation and the stage solves of a full block (``BLOCK_LANES``) and of a block of
one lane (the single env) are compiled with the lane count fixed (``_factorise_fixed``,
``_solve_fixed``): LLVM then vectorises them over a full block's lanes, and drops the lane loops of
a single lane; the force evaluation (``rates_lanes``) is compiled for one lane too. Every other
width runs them with a run-time lane count. These are the same expressions in the same order, so
every width gives the same bits (a test checks it).

The small helpers here and in ``tether``, ``vehicle``, ``wind`` and ``control`` are
``forceinline=True``: numba types each once, LLVM inlines it at every call. numba's own
``inline="always"`` re-types the helper's code at every call site, which made a new user's first
compile of the step much longer for the same machine code. Compiled on their own, they need
``error_model="numpy"`` too: with numba's default a division carries a ZeroDivisionError branch,
which keeps LLVM from vectorising the lane loops they are inlined into (a third slower batch).

The kernels are compiled with ``error_model="numpy"``: a division by zero gives inf or nan (which
the envs flag as a non-finite state) instead of raising. Without the raise paths numba can prune
the reference counts (atomic adds) of their array arguments.
"""

import math
from collections import namedtuple

import numpy as np
from numba import njit, types
from numba.extending import overload

from .params import (
    FASTMATH,
    P_GRAVITY,
    P_GROUND_ON,
    P_MASS,
    P_TETHER_ON,
    S_NODES,
    S_OMEGA,
    S_POS,
    S_QUAT,
    S_VEL,
    drum_row,
)
from .tether import element_axial, element_end_forces, element_jacobian9, tether_constants
from .vehicle import _angular_acceleration3, _frame_drag3, _quaternion_rate4
from .views import flat_view, rows_view
from .wind import _wind_velocity3
from .winch import (
    TL_DRAG_K,
    TL_HALF_WEIGHT,
    TL_LU,
    TL_NODE_MASS,
    block_mass,
    convect_into,
    drum_material_velocity_into,
    drum_rates_into,
    marking_length,
    fill_tether_lanes,
    keep_matrix_mass,
    lane_value,
    project_drum,
)

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)  # ROS2's gamma (L-stable choice)

# The lanes of a full block of a batch (``sim.n_blocks``). The factorisation and the solves of a full
# block are also compiled for this width as a compile-time constant: numba types a tuple with its
# length, so passing this tuple selects that compilation. With the width known, the addresses of a
# lane loop differ by constants and LLVM vectorises it without run-time alias checks.
BLOCK_LANES = 32
_WIDTH_BLOCK = (0,) * BLOCK_LANES
_WIDTH_ONE = (0,)  # a block of one lane (the single env): its lane loops vanish


def lane_count(width):
    """The lane count of ``width``: a run-time int, or the length of a tuple (a compile-time constant)."""
    raise NotImplementedError  # compiled only (numba overload)


@overload(lane_count, jit_options=dict(cache=True, fastmath=FASTMATH, error_model="numpy"))
def _lane_count(width):
    if isinstance(width, types.BaseTuple):
        return lambda width: len(width)
    return lambda width: width


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _block_pos(b, nf):
    """Index in the state vector of translational block b's position (interior nodes, then the vehicle)."""
    return S_NODES + 3 * b if b < nf else S_POS


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _block_vel(b, nf):
    """Index in the state vector of translational block b's velocity."""
    return S_NODES + 3 * nf + 3 * b if b < nf else S_VEL


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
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


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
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


# rows of a block of the factor stack (ne + 1, N_FACTOR_ROWS, W)
F_OFF = 0  # 9, the block's off-diagonal -gh Kv - gh^2 Kx of its element, negated
F_MULT = 9  # 9, the elimination multiplier
F_PIV = 18  # 9, the inverse of the pivot block
N_FACTOR_ROWS = 27
_ZERO9 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

# rows of the per-lane scratch ``tmp``

_T_AIR = 0  # 3, air velocity (m/s)
_T_FORCE = 3  # 3, thrust + frame drag + weight on the vehicle (N)
N_TMP = 6


# The scratch arrays of one block step, by name (a namedtuple: numba reads a field as a constant
# offset, as it did a tuple's index).
LaneWorkspace = namedtuple("LaneWorkspace", (
    "f0", "y1", "k1", "k2",  # (m, W): F(y0), the stage state, the two stages
    "axis", "length", "rate", "tension", "geo_tension", "active", "newly",  # per element (see lane_workspace)
    "kx", "kv", "factors",  # Jacobian blocks and their block Thomas factors
    "tmp", "wrench", "end_force", "todo", "first", "node_pos", "node_vel", "air", "sb", "t_sub",
))


@njit(cache=True, fastmath=FASTMATH)
def lane_workspace(n, m, w):
    """Scratch arrays of one block step: n nodes, state length m, w lanes.

    The per-element stacks have one extra element, always zero, after the last: the loops then
    read "element e + 1" and "block b - 1" without a branch on the load."""
    ne = max(n - 1, 1)
    return LaneWorkspace(
        np.empty((m, w)),  # f0
        np.empty((m, w)),  # y1
        np.empty((m, w)),  # k1
        np.empty((m, w)),  # k2
        np.empty((3, ne, w)),  # axis (component first: see rates_lanes)
        np.empty((ne, w)),  # length
        np.empty((ne, w)),  # rate
        np.empty((ne, w)),  # tension
        np.empty((ne, w)),  # geo_tension: the tension in the geometric stiffness, never negative
        np.empty((ne, w), dtype=np.bool_),  # active: the elements in the implicit set
        np.zeros((ne, w), dtype=np.bool_),  # newly: those the last ``_mark_stretched_lanes`` added
        np.zeros((ne + 1, 9, w)),  # kx
        np.zeros((ne + 1, 9, w)),  # kv
        np.zeros((ne + 1, N_FACTOR_ROWS, w)),  # factors: off-diagonal, multiplier and pivot inverse per block
        np.empty((N_TMP, w)),  # tmp
        np.empty((4, w)),  # wrench: the held (f, tau_1..3) per lane
        np.zeros((6, ne + 1, w)),  # element end forces: on its near node (3), on its far node (3)
        np.empty(w, dtype=np.int64),  # todo: the lanes a stage solve is (re)done for, a list of indices
        np.zeros(w, dtype=np.int64),  # first: per lane, the first element a re-solve changes (``_mark_stretched_lanes``)
        np.zeros((3, n, w)),  # node positions: the anchor (zero), interior nodes, the vehicle
        np.zeros((3, n, w)),  # node velocities, the same
        np.empty((3, ne, w)),  # air velocity at each element
        np.empty((6 * ne + 12, w)),  # the solve buffer of ``_solve_fixed``
        np.empty(w),  # t_sub: each lane's time at a sub-step (``ros2_substeps``)
    )


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def rates_lanes(Y, wrench, T, dt, p, winds, gusts, lo, n, DY, ws, width, tl):
    """F(Y) into DY for every lane: the time derivative of each state under its held wrench (4, W)
    [f, tau_1..3], lane l at time T[l] + dt in the wind ``winds[lo + l]``, ``gusts[lo + l]``.

    Eq 6 for the vehicle: m r_ddot = f v + m g + D + F_t (F_t by eq 17); eqs 1-5 for its attitude;
    eq 16 for the interior nodes, with eqs 8-13 per element. ``n`` is the node count (2 in free
    flight, where the tether is ignored). Scratch and the per-element results (axis, length,
    elongation rate, axial force, which the implicit step reuses for its Jacobian) in the workspace
    ``ws`` (``lane_workspace``); ``width``: the lane count. ``tl``: a winch block's per-lane tether
    quantities (``physics.winch``; filled here from Y's drum rows), None without a winch."""
    axis, length, rate, tension, tmp = ws.axis, ws.length, ws.rate, ws.tension, ws.tmp
    end_force, node_pos, node_vel, air_e = ws.end_force, ws.node_pos, ws.node_vel, ws.air
    nl = lane_count(width)
    m_v = p[P_MASS]
    g = p[P_GRAVITY]
    for l in range(nl):  # libm sin: a scalar loop of its own
        a0, a1, a2 = _wind_velocity3(T[l] + dt, winds[lo + l], gusts[lo + l])
        tmp[_T_AIR, l], tmp[_T_AIR + 1, l], tmp[_T_AIR + 2, l] = a0, a1, a2
    for l in range(nl):
        q0, q1, q2, q3 = Y[S_QUAT, l], Y[S_QUAT + 1, l], Y[S_QUAT + 2, l], Y[S_QUAT + 3, l]
        # body Z axis in S_R: the thrust direction
        v0 = 2.0 * (q1 * q3 + q0 * q2)
        v1 = 2.0 * (q2 * q3 - q0 * q1)
        v2 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
        dv0, dv1, dv2 = _frame_drag3(Y[S_VEL, l], Y[S_VEL + 1, l], Y[S_VEL + 2, l], tmp[_T_AIR, l],
                                     tmp[_T_AIR + 1, l], tmp[_T_AIR + 2, l], p)
        f = wrench[0, l]
        tmp[_T_FORCE, l] = f * v0 + dv0
        tmp[_T_FORCE + 1, l] = f * v1 + dv1
        tmp[_T_FORCE + 2, l] = f * v2 + dv2 - m_v * g
        DY[S_VEL, l] = 0.0  # the tether's force on the vehicle, set below when tethered
        DY[S_VEL + 1, l] = 0.0
        DY[S_VEL + 2, l] = 0.0
    nf = n - 2
    iv = S_NODES + 3 * nf
    if p[P_TETHER_ON] == 0.0:
        for j in range(S_NODES, Y.shape[0]):  # nodes (if any) stay where they are
            for l in range(nl):
                DY[j, l] = 0.0
    else:
        ne = n - 1
        tc = tether_constants(n, p)
        l_u, ea, d, tension_only, kd, half_weight = tc.l_u, tc.ea, tc.damping, tc.tension_only, tc.drag_k, tc.half_weight
        fill_tether_lanes(tl, Y, p, n, nl)
        # per element e and lane l, the flat index i = e W + l (its far node: i + W): each loop below
        # then runs over all elements at once, and LLVM vectorises the drag's (one loop per element
        # would rerun the vectorised loop's run-time checks for only W lanes)
        for k in range(3):
            for l in range(nl):
                node_pos[k, n - 1, l] = Y[S_POS + k, l]
                node_vel[k, n - 1, l] = Y[S_VEL + k, l]
            for b in range(nf):
                for l in range(nl):
                    node_pos[k, b + 1, l] = Y[S_NODES + 3 * b + k, l]
                    node_vel[k, b + 1, l] = Y[iv + 3 * b + k, l]
            for e in range(ne):
                for l in range(nl):
                    air_e[k, e, l] = tmp[_T_AIR + k, l]
        drum_material_velocity_into(tl, node_pos, node_vel, nl)
        x = rows_view(node_pos)  # (3, n W)
        v = rows_view(node_vel)
        u = rows_view(air_e)  # (3, ne W)
        t = rows_view(axis)
        ls = flat_view(length)  # (ne W,)
        lr = flat_view(rate)
        te = flat_view(tension)
        ef = rows_view(end_force)  # (6, (ne + 1) W)
        for i in range(ne * nl):
            j = i + nl
            lu = lane_value(tl, TL_LU, l_u, i)
            t[0, i], t[1, i], t[2, i], ls[i], lr[i], te[i] = element_axial(
                x[0, j] - x[0, i], x[1, j] - x[1, i], x[2, j] - x[2, i], v[0, j] - v[0, i], v[1, j] - v[1, i],
                v[2, j] - v[2, i], lu, ea, d, tension_only)
        for i in range(ne * nl):
            j = i + nl
            ef[0, i], ef[1, i], ef[2, i], ef[3, i], ef[4, i], ef[5, i] = element_end_forces(
                t[0, i], t[1, i], t[2, i], te[i], u[0, i] - 0.5 * (v[0, i] + v[0, j]),
                u[1, i] - 0.5 * (v[1, i] + v[1, j]), u[2, i] - 0.5 * (v[2, i] + v[2, j]),
                lane_value(tl, TL_DRAG_K, kd, i), lane_value(tl, TL_HALF_WEIGHT, half_weight, i))
        # block b (node b + 1; the last is the vehicle, eq 17) is element b's far end and element
        # b + 1's near end (the zero element after the last for the vehicle)
        for b in range(ne):
            jb = _block_vel(b, nf)
            for k in range(3):
                for l in range(nl):
                    DY[jb + k, l] = end_force[3 + k, b, l] + end_force[k, b + 1, l]
        mi = tc.node_mass
        Yf = flat_view(Y)
        DYf = flat_view(DY)
        for i in range(3 * nf * nl):  # rows S_NODES.. and iv.. as one run each
            DYf[S_NODES * nl + i] = Yf[iv * nl + i]
            DYf[iv * nl + i] /= lane_value(tl, TL_NODE_MASS, mi, i)
        convect_into(tl, node_pos, node_vel, DY, n, nl)
        drum_rates_into(tl, Y, DY, n, nl)
    for l in range(nl):
        for k in range(3):
            DY[S_POS + k, l] = Y[S_VEL + k, l]
            DY[S_VEL + k, l] = (tmp[_T_FORCE + k, l] + DY[S_VEL + k, l]) / m_v
        w0, w1, w2 = Y[S_OMEGA, l], Y[S_OMEGA + 1, l], Y[S_OMEGA + 2, l]
        dq0, dq1, dq2, dq3 = _quaternion_rate4(Y[S_QUAT, l], Y[S_QUAT + 1, l], Y[S_QUAT + 2, l], Y[S_QUAT + 3, l],
                                               w0, w1, w2)
        DY[S_QUAT, l], DY[S_QUAT + 1, l], DY[S_QUAT + 2, l], DY[S_QUAT + 3, l] = dq0, dq1, dq2, dq3
        dw0, dw1, dw2 = _angular_acceleration3(w0, w1, w2, wrench[1, l], wrench[2, l], wrench[3, l], p)
        DY[S_OMEGA, l], DY[S_OMEGA + 1, l], DY[S_OMEGA + 2, l] = dw0, dw1, dw2


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _mark_stretched_lanes(Y, D, h, t_now, h_step, n, p, active, newly_set, todo, nt, first, tl):
    """For the lanes ``todo[:nt]``: set ``active[e, l]`` for every element stretched (its axial
    law active) at Y or at the explicit prediction Y + h D (positions only; h = 0: at Y alone), and
    ``newly_set[e, l]`` for those it was not set for before; then ``todo`` lists, in order, the lanes
    that newly set any element, and their count is returned; ``first[l]``: lane l's first element
    newly set (n - 1 if none). Y is at ``t_now`` after the start of the step of ``h_step`` (0 or
    h_step; with a winch the unstretched length then and at the prediction is the paid-out length at
    those times, less one step's change: ``winch.marking_length``)."""
    ne = n - 1
    nf = n - 2
    tc = tether_constants(n, p)
    tension_only = tc.tension_only
    l_u = tc.l_u
    for i in range(nt):
        first[todo[i]] = ne  # none yet
    for e in range(ne):
        ib = _block_pos(e, nf)
        near = e >= 1
        ia = _block_pos(e - 1, nf) if near else ib
        for i in range(nt):  # a list, not a mask: few lanes re-solve, and a mask's branches mispredict
            l = todo[i]
            x0, y0, z0 = Y[ia, l], Y[ia + 1, l], Y[ia + 2, l]
            px0, py0, pz0 = x0 + h * D[ia, l], y0 + h * D[ia + 1, l], z0 + h * D[ia + 2, l]
            if not near:
                x0 = y0 = z0 = px0 = py0 = pz0 = 0.0
            x1, y1, z1 = Y[ib, l], Y[ib + 1, l], Y[ib + 2, l]
            stretched = (x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2 > marking_length(tl, l_u, l, t_now, h_step) ** 2
            px1, py1, pz1 = x1 + h * D[ib, l], y1 + h * D[ib + 1, l], z1 + h * D[ib + 2, l]
            stretched_ahead = ((px1 - px0) ** 2 + (py1 - py0) ** 2 + (pz1 - pz0) ** 2
                               > marking_length(tl, l_u, l, t_now + h, h_step) ** 2)
            was = active[e, l]
            newly = (stretched | stretched_ahead | (not tension_only)) & (not was)
            active[e, l] = was | newly
            newly_set[e, l] = newly
            if newly and first[l] == ne:
                first[l] = e
    grown = 0
    for i in range(nt):  # in place: grown <= i
        l = todo[i]
        if first[l] < ne:
            todo[grown] = l
            grown += 1
    return grown


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _axial_jacobian_lanes(axis, length, rate, Y, tension, active, p, n, kx, kv, todo, nt, tl, only=None):
    """The exact Jacobian blocks of the axial forces (eqs 8-10, ``tether.element_jacobian9``) of every
    element, for the lanes l in ``todo[:nt]``, into (ne + 1, 9, W) blocks kx, kv; node velocities read
    from Y. ``only`` (ne, W): only the elements it flags (a re-solve's newly implicit ones: the
    others' blocks, from the same Y, are the ones already there)."""
    ne = n - 1
    nf = n - 2
    tc = tether_constants(n, p)
    l_u, ea, d = tc.l_u, tc.ea, tc.damping
    for e in range(ne):
        jb = _block_vel(e, nf)
        near = e >= 1
        ja = _block_vel(e - 1, nf) if near else jb
        for i in range(nt):
            l = todo[i]
            if only is not None:  # nested, not `and`: numba drops the branch when only is None
                if not only[e, l]:
                    continue
            ax, ay, az = Y[ja, l], Y[ja + 1, l], Y[ja + 2, l]
            if not near:
                ax = ay = az = 0.0
            bx, bv = element_jacobian9(active[e, l], length[e, l], axis[0, e, l], axis[1, e, l], axis[2, e, l],
                                       Y[jb, l] - ax, Y[jb + 1, l] - ay, Y[jb + 2, l] - az, rate[e, l],
                                       tension[e, l], lane_value(tl, TL_LU, l_u, l), ea, d)
            _store9_lane(kx, e, 0, l, bx)
            _store9_lane(kv, e, 0, l, bv)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _load9(a, b, r, l):
    """Rows r..r+8 of block b, lane l, of a (nb, rows, W) stack as a row-major 9-tuple."""
    return (a[b, r, l], a[b, r + 1, l], a[b, r + 2, l], a[b, r + 3, l], a[b, r + 4, l], a[b, r + 5, l],
            a[b, r + 6, l], a[b, r + 7, l], a[b, r + 8, l])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _store9_lane(out, b, r, l, v):
    """out[b, r:r+9, l] = the 9-tuple v (written out: a tuple indexed by a loop variable is slow in numba)."""
    out[b, r, l], out[b, r + 1, l], out[b, r + 2, l] = v[0], v[1], v[2]
    out[b, r + 3, l], out[b, r + 4, l], out[b, r + 5, l] = v[3], v[4], v[5]
    out[b, r + 6, l], out[b, r + 7, l], out[b, r + 8, l] = v[6], v[7], v[8]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _at(row, l, width):
    """Flat index of (row, lane l) in a C-ordered (rows, W) array of compile-time width ``len(width)``.
    Unsigned, so numba adds no negative-index wrap-around: that select would hide the affine address
    from LLVM, which then wants run-time alias checks (too many of them) instead of vectorising."""
    return np.uint64(row * len(width) + l)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _load9_flat(a, row, l, width):
    """Rows row..row+8, lane l, of a flat (rows, W) array as a 9-tuple (``_load9`` at a fixed width)."""
    return (a[_at(row, l, width)], a[_at(row + 1, l, width)], a[_at(row + 2, l, width)], a[_at(row + 3, l, width)],
            a[_at(row + 4, l, width)], a[_at(row + 5, l, width)], a[_at(row + 6, l, width)],
            a[_at(row + 7, l, width)], a[_at(row + 8, l, width)])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _store9_flat(a, row, l, v, width):
    """``_store9_lane`` at a fixed width, into a flat (rows, W) array."""
    a[_at(row, l, width)], a[_at(row + 1, l, width)], a[_at(row + 2, l, width)] = v[0], v[1], v[2]
    a[_at(row + 3, l, width)], a[_at(row + 4, l, width)], a[_at(row + 5, l, width)] = v[3], v[4], v[5]
    a[_at(row + 6, l, width)], a[_at(row + 7, l, width)], a[_at(row + 8, l, width)] = v[6], v[7], v[8]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _pivot_block(blk, nxt, mb, piv_above, first):
    """Block Thomas elimination of one block: element b's stiffness ``blk`` and element b + 1's
    ``nxt`` (blocks -gh Kv - gh^2 Kx), the node mass mb and the pivot inverse of the block above.
    Returns (off-diagonal, multiplier, pivot inverse)."""
    d = (mb + blk[0] + nxt[0], blk[1] + nxt[1], blk[2] + nxt[2],
         blk[3] + nxt[3], mb + blk[4] + nxt[4], blk[5] + nxt[5],
         blk[6] + nxt[6], blk[7] + nxt[7], mb + blk[8] + nxt[8])
    o = (-blk[0], -blk[1], -blk[2], -blk[3], -blk[4], -blk[5], -blk[6], -blk[7], -blk[8])
    if first:  # no block above: no elimination
        mu = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        t = mu
    else:
        mu = _mm9(o, piv_above)
        t = _mm9(mu, o)
    piv = _inv9(d[0] - t[0], d[1] - t[1], d[2] - t[2], d[3] - t[3], d[4] - t[4], d[5] - t[5],
                d[6] - t[6], d[7] - t[7], d[8] - t[8])
    return o, mu, piv


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _stiffness9(x, v, gh, gh2):
    """An element's block -gh Kv - gh^2 Kx of S = M - gh Kv - gh^2 Kx, from its 9-tuples Kx, Kv."""
    return (-gh * v[0] - gh2 * x[0], -gh * v[1] - gh2 * x[1], -gh * v[2] - gh2 * x[2],
            -gh * v[3] - gh2 * x[3], -gh * v[4] - gh2 * x[4], -gh * v[5] - gh2 * x[5],
            -gh * v[6] - gh2 * x[6], -gh * v[7] - gh2 * x[7], -gh * v[8] - gh2 * x[8])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _factorise_lanes(kx, kv, m_node, m_vehicle, gh, nb, factors, todo, nt, first_element, tl):
    """Block Thomas forward factorisation of S = M - gh Kv - gh^2 Kx for the lanes ``todo[:nt]``, into the
    stack ``factors`` (inverted pivots, multipliers, off-diagonals). Block b is node b + 1 (b = 0..nb-1,
    the last the vehicle of mass m_vehicle, the others of mass m_node); element e joins blocks e - 1
    and e (e = 0 joins the fixed anchor to block 0). Lane l's blocks before ``first_element[l] - 1``
    are kept: they read no element from ``first_element[l]`` on, the only ones changed since they
    were factorised."""
    gh2 = gh * gh
    for b in range(nb):
        vehicle = b == nb - 1
        mb = m_vehicle if vehicle else m_node
        first = b == 0
        bp = b - 1 if b >= 1 else 0
        for i in range(nt):
            l = todo[i]
            if b < first_element[l] - 1:
                continue
            o, mu, piv = _pivot_block(_stiffness9(_load9(kx, b, 0, l), _load9(kv, b, 0, l), gh, gh2),
                                      _stiffness9(_load9(kx, b + 1, 0, l), _load9(kv, b + 1, 0, l), gh, gh2),
                                      block_mass(tl, mb, vehicle, l), _load9(factors, bp, F_PIV, l), first)
            _store9_lane(factors, b, F_OFF, l, o)
            _store9_lane(factors, b, F_MULT, l, mu)
            _store9_lane(factors, b, F_PIV, l, piv)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _factor_row_fixed(kx, kv, factors, b, mb, vehicle, gh, gh2, first, width, tl):
    for l in range(len(width)):
        o, mu, piv = _pivot_block(
            _stiffness9(_load9_flat(kx, 9 * b, l, width), _load9_flat(kv, 9 * b, l, width), gh, gh2),
            _stiffness9(_load9_flat(kx, 9 * b + 9, l, width), _load9_flat(kv, 9 * b + 9, l, width), gh, gh2),
            block_mass(tl, mb, vehicle, l), _ZERO9 if first else _load9_flat(factors, N_FACTOR_ROWS * (b - 1) + F_PIV, l, width), first)
        _store9_flat(factors, N_FACTOR_ROWS * b + F_OFF, l, o, width)
        _store9_flat(factors, N_FACTOR_ROWS * b + F_MULT, l, mu, width)
        _store9_flat(factors, N_FACTOR_ROWS * b + F_PIV, l, piv, width)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _factorise_fixed(kx, kv, m_node, m_vehicle, gh, nb, factors, width, tl):
    """``_factorise_lanes`` for every lane at the compile-time width ``len(width)``, on flat views of
    the stacks (the first block apart: no block above it)."""
    gh2 = gh * gh
    _factor_row_fixed(kx, kv, factors, 0, m_vehicle if nb == 1 else m_node, nb == 1, gh, gh2, True, width, tl)
    for b in range(1, nb):
        _factor_row_fixed(kx, kv, factors, b, m_vehicle if b == nb - 1 else m_node, b == nb - 1, gh, gh2, False,
                          width, tl)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _factorise_all(kx, kv, m_node, m_vehicle, gh, nb, factors, todo, width, first, tl):
    """``_factorise_lanes`` for every lane and block (``todo`` must list every lane, ``first`` be
    zero); a full block (``BLOCK_LANES``) and a block of one lane at their fixed widths (the same
    arithmetic, so the same bits)."""
    if width == BLOCK_LANES:
        _factorise_fixed(flat_view(kx), flat_view(kv), m_node, m_vehicle, gh, nb, flat_view(factors), _WIDTH_BLOCK, tl)
    elif width == 1:
        _factorise_fixed(flat_view(kx), flat_view(kv), m_node, m_vehicle, gh, nb, flat_view(factors), _WIDTH_ONE, tl)
    else:
        _factorise_lanes(kx, kv, m_node, m_vehicle, gh, nb, factors, todo, width, first, tl)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _kx_coupling_lane(kx, e, gh, R, nf, l):
    """gh Kx_e (rx_e - rx_{e-1}) for element e of lane l (the anchor's rx is zero; e may be the zero
    element), R a state-layout derivative."""
    ip = _block_pos(e, nf)
    near = e >= 1
    iq = _block_pos(e - 1, nf) if near else ip
    q0, q1, q2 = R[iq, l], R[iq + 1, l], R[iq + 2, l]
    if not near:  # the anchor
        q0 = q1 = q2 = 0.0
    d0 = R[ip, l] - q0
    d1 = R[ip + 1, l] - q1
    d2 = R[ip + 2, l] - q2
    return (gh * (kx[e, 0, l] * d0 + kx[e, 1, l] * d1 + kx[e, 2, l] * d2),
            gh * (kx[e, 3, l] * d0 + kx[e, 4, l] * d1 + kx[e, 5, l] * d2),
            gh * (kx[e, 6, l] * d0 + kx[e, 7, l] * d1 + kx[e, 8, l] * d2))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _forward_rows(mb, Rv, c, c2, p, mult):
    """Forward sweep of one block: mb R_v + couplings, minus the multiplier times block b - 1's result."""
    v0 = mb * Rv[0] + c[0] - c2[0]
    v1 = mb * Rv[1] + c[1] - c2[1]
    v2 = mb * Rv[2] + c[2] - c2[2]
    v0 -= mult[0] * p[0] + mult[1] * p[1] + mult[2] * p[2]
    v1 -= mult[3] * p[0] + mult[4] * p[1] + mult[5] * p[2]
    v2 -= mult[6] * p[0] + mult[7] * p[1] + mult[8] * p[2]
    return v0, v1, v2


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _backward_rows(k, x, off, piv):
    """Back substitution of one block: pivot inverse times (k - off-diagonal of block b + 1 times x)."""
    a0 = k[0] - (off[0] * x[0] + off[1] * x[1] + off[2] * x[2])
    a1 = k[1] - (off[3] * x[0] + off[4] * x[1] + off[5] * x[2])
    a2 = k[2] - (off[6] * x[0] + off[7] * x[1] + off[8] * x[2])
    return (piv[0] * a0 + piv[1] * a1 + piv[2] * a2,
            piv[3] * a0 + piv[4] * a1 + piv[5] * a2,
            piv[6] * a0 + piv[7] * a1 + piv[8] * a2)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _solve_lanes(kx, factors, m_node, m_vehicle, gh, R, K, n, todo, nt, tl):
    """Solve (I - gh J) K = R for the lanes ``todo[:nt]``: the right-hand side M rv + gh Kx rx forward
    eliminated, back substitution, then kpos = rx + gh kvel; translational blocks of R in, of K out
    (K may be R; K's other rows are left alone)."""
    nb = n - 1
    nf = n - 2
    for b in range(nb):
        iv = _block_vel(b, nf)
        first = b == 0
        ivp = iv if first else _block_vel(b - 1, nf)
        vehicle = b == nb - 1
        mb = m_vehicle if vehicle else m_node
        for i in range(nt):
            l = todo[i]
            p = (K[ivp, l], K[ivp + 1, l], K[ivp + 2, l])  # block b - 1, eliminated already
            if first:
                p = (0.0, 0.0, 0.0)
            K[iv, l], K[iv + 1, l], K[iv + 2, l] = _forward_rows(
                block_mass(tl, mb, vehicle, l), (R[iv, l], R[iv + 1, l], R[iv + 2, l]), _kx_coupling_lane(kx, b, gh, R, nf, l),
                _kx_coupling_lane(kx, b + 1, gh, R, nf, l), p, _load9(factors, b, F_MULT, l))
    for b in range(nb - 1, -1, -1):
        iv = _block_vel(b, nf)
        ip = _block_pos(b, nf)
        last = b == nb - 1
        ivn = iv if last else _block_vel(b + 1, nf)
        for i in range(nt):
            l = todo[i]
            x = (K[ivn, l], K[ivn + 1, l], K[ivn + 2, l])  # block b + 1, solved already
            if last:
                x = (0.0, 0.0, 0.0)
            y0, y1, y2 = _backward_rows((K[iv, l], K[iv + 1, l], K[iv + 2, l]), x, _load9(factors, b + 1, F_OFF, l),
                                        _load9(factors, b, F_PIV, l))
            K[iv, l], K[iv + 1, l], K[iv + 2, l] = y0, y1, y2
            K[ip, l] = R[ip, l] + gh * y0
            K[ip + 1, l] = R[ip + 1, l] + gh * y1
            K[ip + 2, l] = R[ip + 2, l] + gh * y2


# The solve at a fixed width works on a gathered copy of the translational rows, ``sb`` (rows, W):
# six rows per node j = 0..n, position then velocity; node 0 is the anchor (zero), node b + 1 is
# translational block b, and node n holds the vehicle again (the zero element's span is then exactly
# zero, as in ``_kx_coupling_lane``). Every address of a block's loop is then the block's row plus a
# constant, so LLVM sees the distances between them.


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _sb_pos(j):
    """Row of node j's position in the solve buffer (its velocity: 3 rows on)."""
    return 6 * j


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _coupling_fixed(kx, e, gh, sb, l, width):
    """``_kx_coupling_lane`` in the solve buffer: gh Kx_e (r_{e+1} - r_e), node 0 the anchor."""
    x = _load9_flat(kx, 9 * e, l, width)
    r = _sb_pos(e)
    d0 = sb[_at(r + 6, l, width)] - sb[_at(r, l, width)]
    d1 = sb[_at(r + 7, l, width)] - sb[_at(r + 1, l, width)]
    d2 = sb[_at(r + 8, l, width)] - sb[_at(r + 2, l, width)]
    return (gh * (x[0] * d0 + x[1] * d1 + x[2] * d2),
            gh * (x[3] * d0 + x[4] * d1 + x[5] * d2),
            gh * (x[6] * d0 + x[7] * d1 + x[8] * d2))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _forward_fixed(kx, factors, mb, vehicle, gh, sb, b, first, width, tl):
    iv = _sb_pos(b + 1) + 3
    for l in range(len(width)):
        p = (0.0, 0.0, 0.0)
        if not first:
            p = (sb[_at(iv - 6, l, width)], sb[_at(iv - 5, l, width)], sb[_at(iv - 4, l, width)])
        v = _forward_rows(block_mass(tl, mb, vehicle, l), (sb[_at(iv, l, width)], sb[_at(iv + 1, l, width)], sb[_at(iv + 2, l, width)]),
                          _coupling_fixed(kx, b, gh, sb, l, width), _coupling_fixed(kx, b + 1, gh, sb, l, width), p,
                          _load9_flat(factors, N_FACTOR_ROWS * b + F_MULT, l, width))
        sb[_at(iv, l, width)], sb[_at(iv + 1, l, width)], sb[_at(iv + 2, l, width)] = v


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _backward_fixed(factors, gh, sb, b, last, width):
    ip = _sb_pos(b + 1)
    iv = ip + 3
    for l in range(len(width)):
        x = (0.0, 0.0, 0.0)
        if not last:
            x = (sb[_at(iv + 6, l, width)], sb[_at(iv + 7, l, width)], sb[_at(iv + 8, l, width)])
        y0, y1, y2 = _backward_rows((sb[_at(iv, l, width)], sb[_at(iv + 1, l, width)], sb[_at(iv + 2, l, width)]), x,
                                    _load9_flat(factors, N_FACTOR_ROWS * (b + 1) + F_OFF, l, width),
                                    _load9_flat(factors, N_FACTOR_ROWS * b + F_PIV, l, width))
        sb[_at(iv, l, width)], sb[_at(iv + 1, l, width)], sb[_at(iv + 2, l, width)] = y0, y1, y2
        sb[_at(ip, l, width)] = sb[_at(ip, l, width)] + gh * y0
        sb[_at(ip + 1, l, width)] = sb[_at(ip + 1, l, width)] + gh * y1
        sb[_at(ip + 2, l, width)] = sb[_at(ip + 2, l, width)] + gh * y2


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _solve_fixed(kx, factors, m_node, m_vehicle, gh, K, sb, n, width, tl):
    """``_solve_lanes`` for every lane, K in place (rows (m, W)), at the compile-time width
    ``len(width)``: the translational rows gathered into the solve buffer ``sb``, solved there
    (first and last blocks apart), and scattered back."""
    nl = len(width)
    nb = n - 1
    nf = n - 2
    for k in range(3):
        for l in range(nl):
            sb[_at(_sb_pos(0) + k, l, width)] = 0.0  # the anchor
            sb[_at(_sb_pos(nb) + k, l, width)] = K[S_POS + k, l]
            sb[_at(_sb_pos(nb) + 3 + k, l, width)] = K[S_VEL + k, l]
            sb[_at(_sb_pos(nb + 1) + k, l, width)] = K[S_POS + k, l]  # the vehicle again (zero element)
    for b in range(nf):
        for k in range(3):
            for l in range(nl):
                sb[_at(_sb_pos(b + 1) + k, l, width)] = K[S_NODES + 3 * b + k, l]
                sb[_at(_sb_pos(b + 1) + 3 + k, l, width)] = K[S_NODES + 3 * nf + 3 * b + k, l]
    _forward_fixed(kx, factors, m_vehicle if nb == 1 else m_node, nb == 1, gh, sb, 0, True, width, tl)
    for b in range(1, nb):
        _forward_fixed(kx, factors, m_vehicle if b == nb - 1 else m_node, b == nb - 1, gh, sb, b, False, width, tl)
    _backward_fixed(factors, gh, sb, nb - 1, True, width)
    for b in range(nb - 2, -1, -1):
        _backward_fixed(factors, gh, sb, b, False, width)
    for k in range(3):
        for l in range(nl):
            K[S_POS + k, l] = sb[_at(_sb_pos(nb) + k, l, width)]
            K[S_VEL + k, l] = sb[_at(_sb_pos(nb) + 3 + k, l, width)]
    for b in range(nf):
        for k in range(3):
            for l in range(nl):
                K[S_NODES + 3 * b + k, l] = sb[_at(_sb_pos(b + 1) + k, l, width)]
                K[S_NODES + 3 * nf + 3 * b + k, l] = sb[_at(_sb_pos(b + 1) + 3 + k, l, width)]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _solve_all(kx, factors, m_node, m_vehicle, gh, K, sb, n, todo, width, tl):
    """``_solve_lanes`` for every lane, K in place (``todo`` must list them all); a full block and a block of
    one lane at their fixed widths, as ``_factorise_all``."""
    if width == BLOCK_LANES:
        _solve_fixed(flat_view(kx), flat_view(factors), m_node, m_vehicle, gh, K, flat_view(sb), n, _WIDTH_BLOCK, tl)
    elif width == 1:
        _solve_fixed(flat_view(kx), flat_view(factors), m_node, m_vehicle, gh, K, flat_view(sb), n, _WIDTH_ONE, tl)
    else:
        _solve_lanes(kx, factors, m_node, m_vehicle, gh, K, K, n, todo, width, tl)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _rates_any(Y, wrench, T, dt, p, winds, gusts, lo, n, DY, ws, width, tl):
    """``rates_lanes``, a block of one lane compiled at that fixed width (its lane loops vanish)."""
    if width == 1:
        rates_lanes(Y, wrench, T, dt, p, winds, gusts, lo, n, DY, ws, _WIDTH_ONE, tl)
    else:
        rates_lanes(Y, wrench, T, dt, p, winds, gusts, lo, n, DY, ws, width, tl)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def ros2_lanes(Y, wrench, T, h, p, winds, gusts, lo, n, ws, tl):
    """One ROS2 step of every lane, in place (not yet projected): lane l steps from time T[l] by h
    under its held wrench. Every width runs this one compilation (a block of one lane, the single env,
    too: this whole step compiled at the fixed width one cost a new user's first run a third more
    compiling); of what it calls, the force evaluation, the factorisation and the solves are compiled
    for one lane too, which cost no measurable compile time and made the single env a fifth faster."""
    width = Y.shape[1]
    f0, y1, k1, k2, active, newly, kx, kv, factors = ws.f0, ws.y1, ws.k1, ws.k2, ws.active, ws.newly, ws.kx, ws.kv, ws.factors
    axis, length, rate, tension, geo_tension = ws.axis, ws.length, ws.rate, ws.tension, ws.geo_tension
    todo, first, sb = ws.todo, ws.first, ws.sb
    m = Y.shape[0]
    nl = width
    _rates_any(Y, wrench, T, 0.0, p, winds, gusts, lo, n, f0, ws, width, tl)
    if p[P_TETHER_ON] == 0.0:  # nothing stiff: ROS2 with J = 0 is Heun's rule
        for j in range(m):
            for l in range(nl):
                y1[j, l] = Y[j, l] + h * f0[j, l]
        _rates_any(y1, wrench, T, h, p, winds, gusts, lo, n, k2, ws, width, tl)
        for j in range(m):
            for l in range(nl):
                Y[j, l] = Y[j, l] + 0.5 * h * (f0[j, l] + k2[j, l])
        return
    ne = n - 1
    m_node = tether_constants(n, p).node_mass
    m_vehicle = p[P_MASS]
    gh = GAMMA * h
    # elements made implicit while slack get no negative tension in the geometric stiffness term
    for e in range(ne):
        for l in range(nl):
            active[e, l] = False
            geo_tension[e, l] = max(tension[e, l], 0.0)
    for l in range(nl):
        todo[l] = l
    keep_matrix_mass(tl, nl)
    _mark_stretched_lanes(Y, f0, h, 0.0, h, n, p, active, newly, todo, nl, first, tl)
    for l in range(nl):
        todo[l] = l
        first[l] = 0
    _axial_jacobian_lanes(axis, length, rate, Y, geo_tension, active, p, n, kx, kv, todo, nl, tl)
    _factorise_all(kx, kv, m_node, m_vehicle, gh, ne, factors, todo, width, first, tl)
    # whole-state updates as one loop over m W entries (one loop per state row costs a loop set-up
    # per row, which is most of the time of a block of one lane)
    size = m * nl
    Yf, f0f, y1f, k1f, k2f = flat_view(Y), flat_view(f0), flat_view(y1), flat_view(k1), flat_view(k2)
    for i in range(size):
        k1f[i] = f0f[i]
    # the stage solve again in the lanes whose implicit set grew at the stage (three solves at most);
    # a re-solve computes the Jacobian blocks of the newly implicit elements alone and re-factorises
    # from the lane's first of them on
    nt = nl
    for it in range(3):
        if it == 0:  # every lane: k1 (a copy of f0) in place
            _solve_all(kx, factors, m_node, m_vehicle, gh, k1, sb, n, todo, width, tl)
            for i in range(size):
                y1f[i] = Yf[i] + h * k1f[i]
        else:  # the lanes re-solved: only their k1's translational rows changed
            _solve_lanes(kx, factors, m_node, m_vehicle, gh, f0, k1, n, todo, nt, tl)
            for j in range(drum_row(n)):  # the vehicle's and the nodes' rows; not the drum's
                if S_QUAT <= j < S_NODES:  # attitude rows: k1 there is still f0
                    continue
                for i in range(nt):
                    l = todo[i]
                    y1[j, l] = Y[j, l] + h * k1[j, l]
        nt = _mark_stretched_lanes(y1, y1, 0.0, h, h, n, p, active, newly, todo, nt, first, tl)
        if nt == 0:
            break
        _axial_jacobian_lanes(axis, length, rate, Y, geo_tension, active, p, n, kx, kv, todo, nt, tl, newly)
        _factorise_lanes(kx, kv, m_node, m_vehicle, gh, ne, factors, todo, nt, first, tl)
    for l in range(nl):
        todo[l] = l
    _rates_any(y1, wrench, T, h, p, winds, gusts, lo, n, k2, ws, width, tl)
    for i in range(size):
        k2f[i] -= 2.0 * k1f[i]
    _solve_all(kx, factors, m_node, m_vehicle, gh, k2, sb, n, todo, width, tl)
    for i in range(size):
        Yf[i] = Yf[i] + h * (1.5 * k1f[i] + 0.5 * k2f[i])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def project_lanes(Y, n, p, tl):
    """After a step, for every lane: unit quaternions and (with the ground on) nothing below z = 0.

    Ground contact is a frictionless, perfectly inelastic floor: a node or the vehicle that crossed
    z = 0 is put back on it and loses its downward velocity."""
    nl = Y.shape[1]
    for l in range(nl):
        qn = math.sqrt(Y[S_QUAT, l] ** 2 + Y[S_QUAT + 1, l] ** 2 + Y[S_QUAT + 2, l] ** 2 + Y[S_QUAT + 3, l] ** 2)
        for k in range(4):
            Y[S_QUAT + k, l] /= qn
    if p[P_GROUND_ON] != 0.0:
        nf = n - 2
        for b in range(nf + 1):
            iz = _block_pos(b, nf) + 2
            ivz = _block_vel(b, nf) + 2
            for l in range(nl):
                if Y[iz, l] < 0.0:
                    Y[iz, l] = 0.0
                    Y[ivz, l] = max(Y[ivz, l], 0.0)
    project_drum(tl, Y, p, n, nl)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", inline="always")
def ros2_substeps(Y, wrench, T, h, substeps, p, winds, gusts, lo, n, ws, tl):
    """Advance every lane by h with ``substeps`` equal ROS2 steps, each followed by ``project_lanes``.

    One step per physics step is the fast default; the accurate mode takes several. Why: a stretched
    chain relaxes its strain through the dampers with rates up to about 4 EA / (l_u d) ~ 800 1/s (9
    nodes), which a 2 ms ROS2 step keeps stable but not accurate (h lambda ~ 1.6); slack/taut snaps
    excite those modes. The default 64 sub-steps (31 us) meet the bars of the Radau comparison
    (``benchmarks/accuracy.py``) in all three cases; 16 were enough for the taut and slack cases but
    not for the paper's hover started from a vertical tether (8.8 % force error). Locating the switches
    inside a 2 ms step does not help: the kinks are not where the error comes from."""
    hs = h / substeps
    t_sub = ws.t_sub
    for j in range(substeps):
        for l in range(Y.shape[1]):
            t_sub[l] = T[l] + j * hs
        ros2_lanes(Y, wrench, t_sub, hs, p, winds, gusts, lo, n, ws, tl)
        project_lanes(Y, n, p, tl)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _one_lane(state, wrench, t, wind, gusts):
    """One simulation's arrays as a block of one lane: Y (m, 1), wrench (4, 1), T (1,), winds (1, k),
    gusts (1, k, 3); copies, so any memory layout in gives the layouts the block kernels are compiled for."""
    return (state.copy().reshape(state.shape[0], 1), wrench.copy().reshape(4, 1), np.full(1, t),
            wind.copy().reshape(1, wind.shape[0]), gusts.copy().reshape(1, gusts.shape[0], 3))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def rates(state, wrench, t, p, wind, gusts, n):
    """F(state) of one simulation under a held wrench [f, tau_1..3] (``rates_lanes`` for a block of one
    lane): the right-hand side the Radau reference integrates (``tmav_gym.reference.radau``)."""
    Y, W, T, winds, gusts1 = _one_lane(state, wrench, t, wind, gusts)
    ws = lane_workspace(n, state.shape[0], 1)
    dy = np.empty_like(Y)
    rates_lanes(Y, W, T, 0.0, p, winds, gusts1, 0, n, dy, ws, np.int64(1), None)
    return dy.reshape(state.shape[0])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def step_held(state, wrench, t, h, substeps, p, wind, gusts, n):
    """``ros2_substeps`` for one simulation under a wrench held over h (a block of one lane); returns
    the new state. The env and ``sim`` hold a thrust command instead (``sim.advance``)."""
    Y, W, T, winds, gusts1 = _one_lane(state, wrench, t, wind, gusts)
    ros2_substeps(Y, W, T, h, substeps, p, winds, gusts1, 0, n, lane_workspace(n, state.shape[0], 1), None)
    return Y.reshape(state.shape[0])
