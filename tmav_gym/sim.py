"""The simulator: physics + attitude loop + (optionally) the paper's position controller, as plain
compiled functions of (state, command). The env, the scenarios and the benchmarks all step through here.

A *thrust-vector command* (N, world frame; what the paper's controller outputs, eq 18) is held over
a control step; inside it, every physics step the attitude loop turns it into rotor thrusts, held
over that physics step, and the integrator advances the state.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .control.attitude import _desired_attitude9, geometric_wrench4, ideal_attitude_into
from .control.saturated import _saturate3, _saturated_thrust_vector3
from .physics.lanes import BLOCK_LANES, lane_workspace, ros2_substeps
from .physics.params import (
    FASTMATH,
    P_ATT_IDEAL,
    P_GROUND_ON,
    P_LINEAR_DENSITY,
    P_TETHER_LENGTH,
    P_TETHER_ON,
    P_WINCH_ON,
    P_YAW_CMD,
    D_LENGTH,
    S_NODES,
    S_OMEGA,
    S_POS,
    S_QUAT,
    S_VEL,
    drum_row,
    has_drum_rows,
    state_size,
)
from .physics.views import borrowed, keep_alive
from .physics.statics import following_velocities, ground_coil, static_tether
from .physics.tether import element_axial, element_end_forces, tether_constants, tether_constants_at
from .physics.winch import drum_step_into, drum_tension, tether_lanes
from .physics.vehicle import _rotation9
from .physics.wind import _wind_velocity3

INTEGRATOR_FIXED = 0
INTEGRATOR_ACCURATE = 1
# The most tether nodes the "fixed" integrator (one ROS2 step per 2 ms) is stable at, with margin.
# Not an eigenvalue limit: at rest, in still air or a 10 m/s wind, the step map's spectral radius is
# 1 at any n, and the explicit terms stay deep inside Heun's region (drag h|lambda| < 0.01 at any n;
# gravity and the vehicle do not depend on n). The step is stiff only along each element's axis at
# its start; an element that turns or snaps taut within the step (the chain whipping near the anchor
# after a take-off or a gust: up to ~1 rad per 2 ms) puts its stiff axial force off that axis, where
# the step takes it explicitly. That error grows with h / l_u = h (n - 1) / L: at 2 ms blow-ups begin
# near 52 nodes (41 with 15 m/s wind and random commands; 0.1 %) and are the rule at 129; at 1 ms they
# begin near 81. None at 33 in ~12,000 runs (take-off and hover, wind up to 10 and to 15 m/s, the
# paper's controller and random commands). Beyond it the "accurate" integrator (64 sub-steps) holds
# (tested at 129 and 257). tests/physics/test_many_nodes.py.
MAX_NODES_FIXED = 33
# BLOCK_LANES (from physics.lanes): at most this many simulations per block (one parallel iteration) of a batch


@njit(cache=True, fastmath=FASTMATH)
def advance(state, thrust_cmd, t, h, n_substeps, p, c, wind, gusts, n, integrator, accurate_substeps,
            drum_cmd=None):
    """A control step of one simulation: saturate the command (f_min, f_max, phi_max), then
    ``n_substeps`` physics steps; returns the new state. A block of one lane (``advance_block``): the
    same compiled code, and so the same bits, as the single env and as env i of a batch.
    ``drum_cmd``: with a winch (a state with the drum rows), the drum speed command (m/s, (1,))."""
    m = state.shape[0]
    out = np.empty((1, m))
    advance_block(state.copy().reshape(1, m), thrust_cmd.copy().reshape(1, 3), np.full(1, t), 0, 1, h, n_substeps,
                  p, c, wind.copy().reshape(1, wind.shape[0]), gusts.copy().reshape(1, gusts.shape[0], 3), n,
                  integrator, accurate_substeps, drum_cmd, out)
    return out[0]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _body_z_vertical(state):
    return _rotation9(state[S_QUAT], state[S_QUAT + 1], state[S_QUAT + 2], state[S_QUAT + 3])[8]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _baseline_command3(state, target, c):
    """``baseline_command`` as a 3-tuple."""
    return _saturated_thrust_vector3(state[S_POS], state[S_POS + 1], state[S_POS + 2], state[S_VEL],
                                     state[S_VEL + 1], state[S_VEL + 2], _body_z_vertical(state), target, c)


@njit(cache=True, fastmath=FASTMATH)
def baseline_command(state, target, c):
    """The paper's controller (eqs 18-25) on the simulator state."""
    out = np.empty(3)
    out[0], out[1], out[2] = _baseline_command3(state, target, c)
    return out


@njit(cache=True, fastmath=FASTMATH)
def tether_readout_into(state, t, p, wind, gusts, n, nodes_out):
    """What sensors on the tether read, without allocating: the node positions (m) into
    ``nodes_out`` (n, 3); returns the force on the vehicle (three scalars, N, world), the tension at
    the vehicle and at the anchor (N). Only the two end elements are evaluated, with the dynamics'
    own per-element helpers (eqs 8-13, 16-17)."""
    nf = n - 2
    iv = S_NODES + 3 * nf
    for k in range(3):
        nodes_out[0, k] = 0.0
        nodes_out[n - 1, k] = state[S_POS + k]
        for b in range(nf):
            nodes_out[b + 1, k] = state[S_NODES + 3 * b + k]
    if p[P_TETHER_ON] == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    winch = has_drum_rows(state, n)  # ``physics.winch``
    r = drum_row(n)
    length = state[r] if winch else p[P_TETHER_LENGTH]
    tc = tether_constants_at(n, p, length)
    l_u, ea, d, tension_only = tc.l_u, tc.ea, tc.damping, tc.tension_only
    # the anchor's element: from O (at rest) to node 1 (the vehicle when n = 2)
    j1 = iv if nf > 0 else S_VEL
    if winch:
        t_anchor = drum_tension(nodes_out[1, 0], nodes_out[1, 1], nodes_out[1, 2], state[j1], state[j1 + 1],
                                state[j1 + 2], length, state[r + 1], n, p)
    else:
        _, _, _, _, _, t_anchor = element_axial(nodes_out[1, 0], nodes_out[1, 1], nodes_out[1, 2], state[j1],
                                                state[j1 + 1], state[j1 + 2], l_u, ea, d, tension_only)
    # the vehicle's element: from node n - 2 (the anchor when n = 2) to the vehicle
    va0 = va1 = va2 = 0.0
    if nf > 0:
        ja = iv + 3 * (nf - 1)
        va0, va1, va2 = state[ja], state[ja + 1], state[ja + 2]
    vb0, vb1, vb2 = state[S_VEL], state[S_VEL + 1], state[S_VEL + 2]
    if winch and nf == 0:  # the vehicle's element is the drum's: the cable leaves the drum at its speed
        kappa = state[r + 1] / l_u
        va0, va1, va2 = kappa * nodes_out[1, 0], kappa * nodes_out[1, 1], kappa * nodes_out[1, 2]
    t0, t1, t2, _, _, t_vehicle = element_axial(
        nodes_out[n - 1, 0] - nodes_out[n - 2, 0], nodes_out[n - 1, 1] - nodes_out[n - 2, 1],
        nodes_out[n - 1, 2] - nodes_out[n - 2, 2], vb0 - va0, vb1 - va1, vb2 - va2, l_u, ea, d, tension_only)
    air0, air1, air2 = _wind_velocity3(t, wind, gusts)
    _, _, _, f0, f1, f2 = element_end_forces(t0, t1, t2, t_vehicle, air0 - 0.5 * (va0 + vb0),
                                             air1 - 0.5 * (va1 + vb1), air2 - 0.5 * (va2 + vb2), tc.drag_k,
                                             tc.half_weight)
    return f0, f1, f2, max(t_vehicle, 0.0), max(t_anchor, 0.0)


@njit(cache=True, fastmath=FASTMATH)
def tether_readout(state, t, p, wind, gusts, n):
    """``tether_readout_into`` as (force on the vehicle (3,) N, tension at the vehicle N, tension at
    the anchor N, nodes (n, 3) m)."""
    nodes = np.empty((n, 3))
    f0, f1, f2, tension, anchor = tether_readout_into(state, t, p, wind, gusts, n, nodes)
    force = np.empty(3)
    force[0], force[1], force[2] = f0, f1, f2
    return force, tension, anchor, nodes


@njit(cache=True, fastmath=FASTMATH)
def run_baseline(state0, target, t0, h, n_steps, ctrl_every, p, c, wind, gusts, n, integrator, accurate_substeps,
                 record_every=1):
    """Closed loop with the paper's controller, updated every ``ctrl_every`` physics steps.

    Returns samples every ``record_every`` physics steps (time t0 + k h, k = 0, r, 2r, ...):
    states (K, len(state)) and the tether force on the vehicle (K, 3).
    """
    m = state0.shape[0]
    n_rec = n_steps // record_every + 1
    states = np.empty((n_rec, m))
    forces = np.empty((n_rec, 3))
    states[0] = state0
    f, _, _, _ = tether_readout(state0, t0, p, wind, gusts, n)
    forces[0] = f
    # one simulation as a block of one lane (``_advance_lanes``, the single env's compiled step)
    Y = state0.copy().reshape(m, 1)
    y = Y.reshape(m)  # the same memory as a state vector
    winds, gusts1 = wind.copy().reshape(1, wind.shape[0]), gusts.copy().reshape(1, gusts.shape[0], 3)
    ws = lane_workspace(n, m, 1)
    CMD = np.empty((3, 1))
    T = np.empty(1)
    for k in range(n_steps):
        t = t0 + k * h
        if k % ctrl_every == 0:
            b0, b1, b2 = _baseline_command3(y, target, c)
            CMD[0, 0], CMD[1, 0], CMD[2, 0] = _saturate3(b0, b1, b2, c)
        T[0] = t
        _advance_lanes(Y, CMD, T, 0, h, 1, p, winds, gusts1, n, integrator, accurate_substeps, ws, None)
        if (k + 1) % record_every == 0:
            r = (k + 1) // record_every
            states[r] = y
            f, _, _, _ = tether_readout(y, t + h, p, wind, gusts, n)
            forces[r] = f
    return states, forces


# ---- initial states ---------------------------------------------------------------------------


def initial_state(
    position,
    velocity=(0.0, 0.0, 0.0),
    *,
    params: np.ndarray,
    n_nodes: int,
    quaternion=(1.0, 0.0, 0.0, 0.0),
    omega=(0.0, 0.0, 0.0),
    follow_time: float = 1.0,
    length: float | None = None,
) -> np.ndarray:
    """A state with the vehicle at ``position`` (m) and the tether in its static shape
    (``physics.statics.static_tether``: hanging, draped or partly on the ground).

    A vehicle on the ground at the anchor gets the tether coiled on the ground (the paper's start).
    When the vehicle moves, the interior nodes move as the dampers would have pulled them along
    for ``follow_time`` (s; ``physics.statics.following_velocities``): a hanging tether then starts
    at its static tension instead of a damper force of hundreds of newtons.

    With a winch (``params[P_WINCH_ON]``) the state ends with the drum rows: the paid-out length
    ``length`` (m; default the tether's length in ``params``) at rest.
    """
    winch = params[P_WINCH_ON] != 0.0
    if length is not None:
        if not winch:
            raise ValueError("initial_state: a length is a winch's paid-out length; these params have no winch")
        params = params.copy()
        params[P_TETHER_LENGTH] = length
    y = np.zeros(state_size(n_nodes, winch))
    if winch:
        y[drum_row(n_nodes) + D_LENGTH] = params[P_TETHER_LENGTH]
    y[S_POS:S_POS + 3] = position
    y[S_VEL:S_VEL + 3] = velocity
    y[S_QUAT:S_QUAT + 4] = quaternion
    y[S_OMEGA:S_OMEGA + 3] = omega
    if n_nodes > 2 and params[P_TETHER_ON] != 0.0:
        top = np.asarray(position, dtype=np.float64)
        if np.hypot(top[0], top[1]) < 1e-6 and top[2] < 1e-6:
            nodes = ground_coil(params[P_TETHER_LENGTH], n_nodes - 1)
        else:
            nodes = static_tether(top, params, n_nodes)
        nf = n_nodes - 2
        y[S_NODES:S_NODES + 3 * nf] = nodes.ravel()
        if np.any(y[S_VEL:S_VEL + 3] != 0.0):
            tc = tether_constants(n_nodes, params)
            # the mass one element drags along, lambda l_u
            y[S_NODES + 3 * nf:S_NODES + 6 * nf] = following_velocities(
                nodes, top, y[S_VEL:S_VEL + 3], tc.l_u, params[P_LINEAR_DENSITY] * tc.l_u, tc.damping,
                follow_time, params[P_GROUND_ON] != 0.0).ravel()
    return y


# ---- batched: blocks of simulations as lanes (``physics.lanes``) ------------------------------


@njit(cache=True)
def n_blocks(n_env, n_threads):
    """How many blocks a batch of n_env simulations is cut into: blocks of at most BLOCK_LANES, and at
    least one per thread (``numba.get_num_threads()``) while that leaves each a few lanes. The split
    changes no result (lanes are independent; a test checks it), only the speed."""
    by_size = (n_env + BLOCK_LANES - 1) // BLOCK_LANES
    by_threads = min(n_threads, max(n_env // 4, 1))
    return max(by_size, by_threads)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _command_attitude_lanes(CMD, p, ATT):
    """Per lane, what the attitude loop needs of a held command, once per control step: its thrust
    (N, row 0) and desired attitude R_d (rows 1-9, row-major)."""
    for l in range(CMD.shape[1]):
        t0, t1, t2 = CMD[0, l], CMD[1, l], CMD[2, l]
        ATT[0, l] = math.sqrt(t0 ** 2 + t1 ** 2 + t2 ** 2)
        (ATT[1, l], ATT[2, l], ATT[3, l], ATT[4, l], ATT[5, l], ATT[6, l], ATT[7, l], ATT[8, l],
         ATT[9, l]) = _desired_attitude9(t0, t1, t2, p[P_YAW_CMD])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _attitude_wrench_lanes(Y, CMD, ATT, p, wrench):
    """``_attitude_wrench4`` for every lane of a block (the ideal mode sets each lane's attitude)."""
    nl = Y.shape[1]
    if p[P_ATT_IDEAL] != 0.0:
        for l in range(nl):
            wrench[0, l] = ideal_attitude_into(Y[:, l], CMD[0, l], CMD[1, l], CMD[2, l], p)
            wrench[1, l] = wrench[2, l] = wrench[3, l] = 0.0
        return
    for l in range(nl):
        rd = (ATT[1, l], ATT[2, l], ATT[3, l], ATT[4, l], ATT[5, l], ATT[6, l], ATT[7, l], ATT[8, l], ATT[9, l])
        w0, w1, w2, w3 = geometric_wrench4(Y[S_QUAT, l], Y[S_QUAT + 1, l], Y[S_QUAT + 2, l], Y[S_QUAT + 3, l],
                                           Y[S_OMEGA, l], Y[S_OMEGA + 1, l], Y[S_OMEGA + 2, l], ATT[0, l], rd, p)
        wrench[0, l], wrench[1, l], wrench[2, l], wrench[3, l] = w0, w1, w2, w3


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", inline="always")
def _advance_lanes(Y, CMD, T, lo, h, n_substeps, p, winds, gusts, n, integrator, accurate_substeps, ws, drum_cmds):
    """A control step of every lane of a block, in place: the saturated commands CMD (3, W) held,
    ``n_substeps`` physics steps of h from the times T (W,) (the attitude loop, the winch's drum law
    when ``drum_cmds`` (N,) holds the lanes' drum speed commands from index lo, then the integrator:
    one ROS2 step, or ``accurate_substeps`` of them with INTEGRATOR_ACCURATE). ``ws``: a
    ``lane_workspace``. Inlined into its two callers (``advance_block``, ``run_baseline``)."""
    w = Y.shape[1]
    owned = (Y, CMD, T, p, winds, gusts, ws, drum_cmds, tether_lanes(drum_cmds, n, w), np.empty((10, w)), np.empty(w))
    # the kernels below get borrowed views of these (``physics.views``): no reference counting per call
    Y, CMD, T, p, winds, gusts, ws, drum_cmds, tl, ATT, t_step = borrowed(owned)
    substeps = accurate_substeps if integrator == INTEGRATOR_ACCURATE else 1
    _command_attitude_lanes(CMD, p, ATT)
    for k in range(n_substeps):
        for l in range(w):
            t_step[l] = T[l] + k * h
        _attitude_wrench_lanes(Y, CMD, ATT, p, ws.wrench)
        drum_step_into(tl, drum_cmds, Y, p, n, lo, w)
        ros2_substeps(Y, ws.wrench, t_step, h, substeps, p, winds, gusts, lo, n, ws, tl)
    keep_alive(owned)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", inline="always")
def advance_block(states, thrust_cmds, times, lo, hi, h, n_substeps, p, c, winds, gusts, n, integrator,
                  accurate_substeps, drum_cmds, out):
    """``advance`` for simulations lo..hi-1 of a batch as one block of lanes: rows of ``states`` (N, m),
    ``thrust_cmds`` (N, 3), ``times`` (N,), ``winds``, ``gusts``, ``drum_cmds`` (N,; None without a
    winch) in; the new states into rows of ``out``.
    Inlined into its callers: LLVM re-optimises everything a compiled function calls at every level of
    the call chain, so a level less is compile time saved."""
    # a caller passing constants (the single env's block 0..1) makes lo and hi literal types here; the
    # kernels below get plain ints, so that one compilation of them serves every caller
    lo = np.int64(lo)
    w = np.int64(hi) - lo
    m = states.shape[1]
    Y = np.empty((m, w))
    CMD = np.empty((3, w))
    T = np.empty(w)
    for l in range(w):
        i = lo + l
        for j in range(m):
            Y[j, l] = states[i, j]
        CMD[0, l], CMD[1, l], CMD[2, l] = _saturate3(thrust_cmds[i, 0], thrust_cmds[i, 1], thrust_cmds[i, 2], c)
        T[l] = times[i]
    _advance_lanes(Y, CMD, T, lo, h, n_substeps, p, winds, gusts, n, integrator, accurate_substeps,
                   lane_workspace(n, m, w), drum_cmds)
    for l in range(w):
        for j in range(m):
            out[lo + l, j] = Y[j, l]


@njit(cache=True, parallel=True)
def advance_batch(states, thrust_cmds, times, h, n_substeps, p, c, winds, gusts, n, integrator, accurate_substeps,
                  n_threads, drum_cmds=None):
    """``advance`` for a batch: states (N, m), commands (N, 3), times (N,), winds (N, N_WIND),
    gusts (N, k, 3); blocks of lanes (``advance_block``, ``n_blocks``) in parallel. Returns new states (N, m)."""
    n_env = states.shape[0]
    out = np.empty_like(states)
    nb = n_blocks(n_env, n_threads)
    for bi in prange(nb):
        advance_block(states, thrust_cmds, times, bi * n_env // nb, (bi + 1) * n_env // nb, h, n_substeps, p, c,
                      winds, gusts, n, integrator, accurate_substeps, drum_cmds, out)
    return out
