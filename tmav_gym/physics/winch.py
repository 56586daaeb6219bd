"""A ground winch: a drum at the anchor pays the tether out and reels it in (the paper's future work).

## Discretisation: uniformly scaled elements
The node count n stays fixed and the n - 1 elements share the paid-out unstretched length L(t):
l_u = L / (n - 1), every interior node carries lambda L / (n - 1), the vehicle end half an element's
weight as before (``tether.tether_constants_at``). So the airborne cable's mass is lambda L at all
times, and nothing is ever inserted or removed: the tension is continuous in time by construction
(no jerk from a node appearing at the drum). Why this and not a variable first element with nodes
inserted at the drum: every simulation of a block keeps the same state rows, so a batch of winch
envs runs as lanes of one compiled step like today's (``physics.lanes``), at the cost of today's
step plus a few per-lane loads; inserted nodes would change the row count per lane. The price: the
new cable appears along the whole line rather than at the drum (below: the drum's energy term).

The element length stays within [length_min, length_max] / (n - 1). The fixed integrator's limit is
the ratio of step to element length (``sim.MAX_NODES_FIXED``: stable up to 33 nodes on 10 m, i.e.
l_u >= 0.31 m at 2 ms), so the default length_min is 3 m with 9 nodes (l_u = 0.375 m);
``tmav_gym.config.WinchParams`` checks it.

## Moving nodes, material velocities (arbitrary Lagrangian-Eulerian)
Node i stays at the fixed fraction sigma_i = i / (n - 1) of the paid-out cable from the drum, so it
slides along the material: at material coordinate s_i = (1 - sigma_i) L (unstretched, from the
vehicle), at the rate s_i_dot = (1 - sigma_i) L_dot. The state holds the node positions and the
*material* velocities v_i of the cable there. Then, with the first-order upwind difference along the
cable (the neighbour the material comes from: i - 1 while paying out, i + 1 while reeling in),

    dx_i/dt = v_i + |kappa_i| (x_up - x_i),     m_i dv_i/dt = F_i + m_i |kappa_i| (v_up - v_i),
    kappa_i = (1 - sigma_i) L_dot / l_u,

F_i the forces of eqs 11-17 as before. The cable leaves the drum with the drum's speed along it:
the anchor node's material velocity is v_0 = L_dot (x_1 - x_0) / l_u (L_dot (1 + eps_0) along the
first element), which the first element's damper and drag and node 1's transport see. (Setting
v_0 = 0 while the first element is slack was tried: the damper force then jumps by d L_dot each
time that element crosses taut, and a tension law holding the drum just taut chattered into
snaps.) Paid out under a still vehicle, the slack collects at the drum as on a real winch. The
vehicle end (sigma = 1) moves with its material. A node resting on the ground slides along it
(its transport has no vertical part). A straight cable lifted at L_dot while paid out at L_dot is then an exact
steady state (x_i_dot = sigma_i L_dot, no strain change), where the scaled elements alone (nodes as
material points) would go slack at every element at once and snap: a hanging cable paid out at
0.5 m/s did, 0 to 95 N at the vehicle every few steps.

With L_dot = 0 every term above vanishes and the equations are eqs 8-17 as before.

## Energy
Over the airborne line (KE = sum 1/2 m_i |v_i|^2, PE = sum m_i g z_i, E_el = sum 1/2 EA l_u eps^2):

    d/dt (KE + PE + E_el) = P_thrust + P_drag - P_damper + P_drum,
    P_drum = -T_0 L_dot (1 + eps_0) + L_dot (1/2 lambda |v_0|^2 + 1/2 EA eps_0^2),

the drum's work on the cable at its end and the energy the paid-out cable carries in. The upwind
differences add a numerical diffusion of the order |s_dot| l_u / 2 along the cable, so the discrete
line balances this to the discretisation error, which falls as the node count grows
(``tests/physics/test_winch.py`` measures it).

## The drum
A speed-controlled drum of inertia J and radius r (effective mass M = J / r^2 on the cable): the
speed command (m/s, positive pays out) is clipped to +-speed_max, and near a length limit to the
speed it can still stop from (sqrt(2 a_max distance)); the speed loop asks for
a = clip(gain (v_cmd - L_dot), +-accel_max); the motor pulls the cable toward the drum with
F_m = clip(T_0 - M a, +-torque_max / r), and the drum accelerates as M L_ddot = T_0 - F_m (T_0: the
tension at the drum, the winch's load cell). So a tension above the motor's limit pays cable out
whatever the command. The acceleration is held over each physics step (like the rotor thrusts),
L and L_dot are integrated with the state; lengths outside [length_min, length_max] are clamped
after each step (the drum stops there).

State rows: ``params.drum_row``; per-lane quantities of a block: the rows ``TL_*`` of ``tl``
(``tether_lanes``), None without a winch. The helpers below dispatch on that type at compile time
(numba ``overload``), so a simulation without a winch compiles to exactly the code it had before.
"""

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

from .params import (
    FASTMATH,
    P_DRUM_INERTIA,
    P_DRUM_RADIUS,
    P_LENGTH_MAX,
    P_LENGTH_MIN,
    P_WINCH_ACCEL_MAX,
    P_WINCH_GAIN,
    P_WINCH_SPEED_MAX,
    P_WINCH_TORQUE_MAX,
    S_NODES,
    drum_row,
)
from .tether import element_axial, tether_constants_at
from .views import flat_view

# rows of the per-lane array ``tl`` of a winch block (``tether_lanes``)
TL_LU = 0  # m, unstretched element length L / (n - 1)
TL_KAPPA = 1  # 1/s, L_dot / l_u: the drum end's transport rate (``convect_into``)
TL_NODE_MASS = 2  # kg, lambda L / (n - 1)
TL_HALF_WEIGHT = 3  # N, half an element's weight
TL_DRAG_K = 4  # kg/m, an element's drag constant (eqs 11-13)
TL_MATRIX_MASS = 5  # kg, the node mass in the step's implicit matrix (the step start's)
TL_ACCEL = 6  # m/s^2, the drum acceleration held over the physics step
TL_LU_RATE = 7  # m/s, dl_u/dt = L_dot / (n - 1)
N_TL = 8

_OPTS = {"fastmath": FASTMATH, "error_model": "numpy"}


def _is_winch(tl):
    return isinstance(tl, types.Array)


@njit(cache=True, error_model="numpy", forceinline=True)
def _at(tl, row, i):
    """Index of row ``row``, entry i of the flat per-lane array ``tl`` (``tether_lanes``). Unsigned: no
    negative-index wrap-around for LLVM to see through (it would not vectorise the lane loops)."""
    return np.uint64(row * (tl.size // N_TL) + i)


def tether_lanes(drum_cmds, n, width):
    """The per-lane array of a winch block of ``width`` lanes and ``n`` nodes, or None without a winch
    (``drum_cmds`` None): N_TL rows of 3 (n - 1) W entries, flat (``_at``). Row r holds lane l's value at
    every index e W + l (e < 3 (n - 1)): the
    per-element and per-row loops of ``physics.lanes`` run over such flat indices, and read it there
    without an integer division (which stopped LLVM vectorising them: the winch batch ran at half
    the fixed tether's speed)."""
    raise NotImplementedError  # compiled only (numba overload)


@overload(tether_lanes, jit_options=_OPTS)
def _tether_lanes(drum_cmds, n, width):
    if _is_winch(drum_cmds):
        return lambda drum_cmds, n, width: np.zeros(N_TL * 3 * max(n - 1, 1) * width)
    return lambda drum_cmds, n, width: None


def lane_value(tl, row, default, l):
    """Lane l's value of row ``row`` of a winch block's ``tl``, or ``default`` without a winch; l may
    also be the flat index e W + l of a per-element or per-row loop (``tether_lanes``)."""
    raise NotImplementedError


@overload(lane_value, jit_options=_OPTS)
def _lane_value(tl, row, default, l):
    if _is_winch(tl):
        return lambda tl, row, default, l: tl[_at(tl, row, l)]
    return lambda tl, row, default, l: default


def block_mass(tl, mb, vehicle, l):
    """A translational block's mass in the implicit matrix: the vehicle's, or lane l's node mass."""
    raise NotImplementedError


@overload(block_mass, jit_options=_OPTS)
def _block_mass(tl, mb, vehicle, l):
    if _is_winch(tl):
        return lambda tl, mb, vehicle, l: mb if vehicle else tl[_at(tl, TL_MATRIX_MASS, l)]
    return lambda tl, mb, vehicle, l: mb


def drum_material_velocity_into(tl, node_pos, node_vel, nl):
    """The anchor row of a winch block's node velocities: the material velocity at the drum,
    v_0 = L_dot (x_1 - x_0) / l_u (x_0 = 0). Without a winch the anchor row stays at rest."""
    raise NotImplementedError


@overload(drum_material_velocity_into, jit_options=_OPTS)
def _drum_material_velocity_into(tl, node_pos, node_vel, nl):
    if _is_winch(tl):
        def impl(tl, node_pos, node_vel, nl):
            for k in range(3):
                for l in range(nl):
                    node_vel[k, 0, l] = tl[_at(tl, TL_KAPPA, l)] * node_pos[k, 1, l]
        return impl
    return lambda tl, node_pos, node_vel, nl: None


def convect_into(tl, node_pos, node_vel, DY, n, nl):
    """The winch block's transport terms of the interior nodes (module docstring), added to DY:
    |kappa_i| (x_up - x_i) to the position rows, |kappa_i| (v_up - v_i) to the velocity rows."""
    raise NotImplementedError


@overload(convect_into, jit_options=_OPTS)
def _convect_into(tl, node_pos, node_vel, DY, n, nl):
    if _is_winch(tl):
        def impl(tl, node_pos, node_vel, DY, n, nl):
            nf = n - 2
            iv = S_NODES + 3 * nf
            # flat views and unsigned indices: no view per row (each costs reference counting) and no
            # negative-index wrap-around, so the lane loops vectorise
            X = flat_view(node_pos)
            V = flat_view(node_vel)
            D = flat_view(DY)
            for b in range(nf):
                i = b + 1  # node index from the drum
                frac = 1.0 - i / (n - 1)
                for k in range(3):
                    row = (k * n + i) * nl
                    jx = (S_NODES + 3 * b + k) * nl
                    jv = (iv + 3 * b + k) * nl
                    z = (2 * n + i) * nl
                    vertical = k == 2
                    for l in range(nl):
                        kl = frac * tl[_at(tl, TL_KAPPA, l)]
                        fwd = kl >= 0.0  # paying out: the material comes from node i - 1
                        ak = abs(kl)
                        # a node resting on the ground slides along it: transporting it up the chord to
                        # an airborne neighbour would lift it off kinematically and drop it again (a snap)
                        ak = 0.0 if (vertical and X[np.uint64(z + l)] <= 0.0) else ak
                        here = np.uint64(row + l)
                        # both neighbours read, one kept: fixed addresses and a select, which vectorise
                        # (a neighbour index chosen per lane would be a gather)
                        below, above = np.uint64(row - nl + l), np.uint64(row + nl + l)
                        dx = (X[below] - X[here]) if fwd else (X[above] - X[here])
                        dv = (V[below] - V[here]) if fwd else (V[above] - V[here])
                        D[np.uint64(jx + l)] += ak * dx
                        D[np.uint64(jv + l)] += ak * dv
        return impl
    return lambda tl, node_pos, node_vel, DY, n, nl: None


def fill_tether_lanes(tl, Y, p, n, nl):
    """Per lane of a winch block, the tether's constants at its paid-out length (Y's drum rows)."""
    raise NotImplementedError


@overload(fill_tether_lanes, jit_options=_OPTS)
def _fill_tether_lanes(tl, Y, p, n, nl):
    if _is_winch(tl):
        def impl(tl, Y, p, n, nl):
            r = drum_row(n)
            for l in range(nl):
                length = Y[r, l]
                tc = tether_constants_at(n, p, length)
                tl[_at(tl, TL_LU, l)] = tc.l_u
                tl[_at(tl, TL_KAPPA, l)] = Y[r + 1, l] / tc.l_u
                tl[_at(tl, TL_NODE_MASS, l)] = tc.node_mass
                tl[_at(tl, TL_HALF_WEIGHT, l)] = tc.half_weight
                tl[_at(tl, TL_DRAG_K, l)] = tc.drag_k
                tl[_at(tl, TL_LU_RATE, l)] = Y[r + 1, l] / (n - 1)
            # the rows the flat loops read, over their index ranges: elements (n - 1) W, node rows 3 (n - 2) W;
            # each copy reads the first W entries (no dependence between iterations: the loops vectorise)
            for e in range(1, n - 1):
                for l in range(nl):
                    i = e * nl + l
                    tl[_at(tl, TL_LU, i)] = tl[_at(tl, TL_LU, l)]
                    tl[_at(tl, TL_HALF_WEIGHT, i)] = tl[_at(tl, TL_HALF_WEIGHT, l)]
                    tl[_at(tl, TL_DRAG_K, i)] = tl[_at(tl, TL_DRAG_K, l)]
            for j in range(1, 3 * (n - 2)):
                for l in range(nl):
                    tl[_at(tl, TL_NODE_MASS, j * nl + l)] = tl[_at(tl, TL_NODE_MASS, l)]
        return impl
    return lambda tl, Y, p, n, nl: None


def marking_length(tl, l_u, l, dt, h):
    """The length beyond which an element counts as stretched for the implicit set of a step of h
    (``lanes._mark_stretched_lanes``), dt after the state lane l's ``tl`` was filled at: the
    unstretched element length then, less what it changes by in one step. With the length moving, an
    element at the threshold flips between slack and taut from one evaluation to the next, and each
    flip inside a step costs a stage solve again (a line paid out under a still vehicle: half the
    fixed tether's speed); an element within a step's change of taut is taken implicitly at once.
    ``l_u`` without a winch (or with a still drum: the fixed tether's set)."""
    raise NotImplementedError


@overload(marking_length, jit_options=_OPTS)
def _marking_length(tl, l_u, l, dt, h):
    if _is_winch(tl):
        def impl(tl, l_u, l, dt, h):
            rate = tl[_at(tl, TL_LU_RATE, l)]
            return tl[_at(tl, TL_LU, l)] + dt * rate - h * abs(rate)
        return impl
    return lambda tl, l_u, l, dt, h: l_u


def keep_matrix_mass(tl, nl):
    """The node masses now become the implicit matrix's (at a step's start)."""
    raise NotImplementedError


@overload(keep_matrix_mass, jit_options=_OPTS)
def _keep_matrix_mass(tl, nl):
    if _is_winch(tl):
        def impl(tl, nl):
            for l in range(nl):
                tl[_at(tl, TL_MATRIX_MASS, l)] = tl[_at(tl, TL_NODE_MASS, l)]
        return impl
    return lambda tl, nl: None


def drum_rates_into(tl, Y, DY, n, nl):
    """The drum rows of F(Y): dL/dt = L_dot, dL_dot/dt = the held drum acceleration."""
    raise NotImplementedError


@overload(drum_rates_into, jit_options=_OPTS)
def _drum_rates_into(tl, Y, DY, n, nl):
    if _is_winch(tl):
        def impl(tl, Y, DY, n, nl):
            r = drum_row(n)
            for l in range(nl):
                DY[r, l] = Y[r + 1, l]
                DY[r + 1, l] = tl[_at(tl, TL_ACCEL, l)]
        return impl
    return lambda tl, Y, DY, n, nl: None


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def drum_acceleration(cmd, length, rate, tension, p):
    """The drum's L_ddot (m/s^2) for a speed command (m/s, + pays out) at paid-out length ``length``,
    pay-out rate ``rate`` and tension at the drum ``tension`` (N): the module docstring's law."""
    v_max = p[P_WINCH_SPEED_MAX]
    a_max = p[P_WINCH_ACCEL_MAX]
    v = min(max(cmd, -v_max), v_max)
    # near a limit, no faster than the drum can still stop from (compared squared: the square root
    # only when it binds, a lane's serial chain is the step's cost)
    room_in = 2.0 * a_max * max(length - p[P_LENGTH_MIN], 0.0)
    if v < 0.0 and v * v > room_in:
        v = -math.sqrt(room_in)
    room_out = 2.0 * a_max * max(p[P_LENGTH_MAX] - length, 0.0)
    if v > 0.0 and v * v > room_out:
        v = math.sqrt(room_out)
    a = min(max(p[P_WINCH_GAIN] * (v - rate), -a_max), a_max)
    r = p[P_DRUM_RADIUS]
    mass = p[P_DRUM_INERTIA] / (r * r)
    f_max = p[P_WINCH_TORQUE_MAX] / r
    motor = min(max(tension - mass * a, -f_max), f_max)  # the motor's pull toward the drum, N
    return (tension - motor) / mass


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def drum_tension(x0, x1, x2, v0, v1, v2, length, rate, n, p):
    """T_0 (N, >= 0): the axial force of the drum's element, from the anchor to node 1 at x with
    material velocity v, at paid-out length ``length`` paid out at ``rate`` (the cable at the drum
    moves at v_0 = rate x / l_u)."""
    tc = tether_constants_at(n, p, length)
    kappa = rate / tc.l_u
    _, _, _, _, _, t0 = element_axial(x0, x1, x2, v0 - kappa * x0, v1 - kappa * x1, v2 - kappa * x2, tc.l_u,
                                      tc.ea, tc.damping, tc.tension_only)
    return max(t0, 0.0)


def drum_step_into(tl, drum_cmds, Y, p, n, lo, nl):
    """At a physics step's start, per lane of a winch block: the drum acceleration the speed command
    ``drum_cmds[lo + l]`` gives at the tension at the drum then, held over the step."""
    raise NotImplementedError


@overload(drum_step_into, jit_options=_OPTS)
def _drum_step_into(tl, drum_cmds, Y, p, n, lo, nl):
    if _is_winch(tl):
        def impl(tl, drum_cmds, Y, p, n, lo, nl):
            r = drum_row(n)
            nf = n - 2
            ix = S_NODES if nf > 0 else 0  # the drum element's far node: node 1 (the vehicle if n = 2)
            iv = S_NODES + 3 * nf if nf > 0 else 3
            for l in range(nl):
                t0 = drum_tension(Y[ix, l], Y[ix + 1, l], Y[ix + 2, l], Y[iv, l], Y[iv + 1, l], Y[iv + 2, l],
                                  Y[r, l], Y[r + 1, l], n, p)
                tl[_at(tl, TL_ACCEL, l)] = drum_acceleration(drum_cmds[lo + l], Y[r, l], Y[r + 1, l], t0, p)
        return impl
    return lambda tl, drum_cmds, Y, p, n, lo, nl: None


def project_drum(tl, Y, p, n, nl):
    """After a step: a paid-out length outside [length_min, length_max] is put back on the limit and
    the drum stops there (its rate toward the limit removed)."""
    raise NotImplementedError


@overload(project_drum, jit_options=_OPTS)
def _project_drum(tl, Y, p, n, nl):
    if _is_winch(tl):
        def impl(tl, Y, p, n, nl):
            r = drum_row(n)
            lo, hi = p[P_LENGTH_MIN], p[P_LENGTH_MAX]
            for l in range(nl):
                if Y[r, l] < lo:
                    Y[r, l] = lo
                    Y[r + 1, l] = max(Y[r + 1, l], 0.0)
                elif Y[r, l] > hi:
                    Y[r, l] = hi
                    Y[r + 1, l] = min(Y[r + 1, l], 0.0)
        return impl
    return lambda tl, Y, p, n, nl: None
