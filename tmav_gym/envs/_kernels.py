"""Compiled per-step kernels shared by the single and the batched hover env.

Every compiled function here is a pure function of arrays. A step is ``step_block``: ``prepare_one`` per env,
the physics of a block of envs as lanes of one ``sim.advance_block`` call (``physics.lanes``), then
``observe_one`` per env. The batch runs its blocks on several threads (``step_batch``: the compiled
block releases the GIL); the single env is a block of one (``OneEnvStep``). A lane's
result does not depend on the block it sits in (``physics.lanes`` keeps the compiler from mixing
lanes' arithmetic; a test checks it), so env ``i`` of a batch is the single env bit for bit, and
the number of threads changes no result.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

from .. import sim
from ._threads import run_blocks
from ..control.saturated import _saturate3, saturate_thrust_vector
from ..control.winch import length_law_speed
from ..physics.params import C_F_MAX, C_F_MIN, C_PHI_MAX
from ..physics.params import P_LENGTH_MAX, P_LENGTH_MIN, P_TETHER_LENGTH, S_OMEGA, S_POS, S_QUAT, S_VEL
from ..physics.params import drum_row, has_drum_rows
from ..physics.vehicle import _rotation9
from ..physics.views import borrowed
from ..physics.wind import _wind_velocity3

MODE_DIRECT = 0
MODE_RESIDUAL = 1

# ---- env settings vector ``e`` -------------------------------------------------------------
E_MODE = 0  # MODE_DIRECT | MODE_RESIDUAL
E_RESIDUAL_SCALE = 1  # N per unit action, residual mode
E_FLOOR = 2  # m, crash height
E_MAX_DISTANCE = 3  # m, |r - r_d| beyond which the episode ends
E_W_RATE = 4  # action-rate penalty weight
E_W_TILT = 5  # tilt penalty weight, 1/rad
E_TERM_CONST = 6  # termination penalty, constant part
E_TERM_PER_STEP = 7  # termination penalty per remaining step
E_ATT_MATRIX = 8  # 1: rotation-matrix columns in obs, 0: quaternion
E_OBS_WIND = 9  # 1: wind velocity appended to obs
E_NOISE = 10  # 1: sensor noise on
E_ERR_SQUARED = 11  # 1: reward_rms = -E^2 (m^2), 0: -E (m)
E_WINCH = 12  # 1: a ground winch, the action's 4th entry commands the drum
E_DRUM_MODE = 13  # MODE_DIRECT: drum speed = scale a_3; MODE_RESIDUAL: the length law + scale a_3
E_DRUM_SCALE = 14  # m/s per unit action
E_SLACK_MARGIN = 15  # m, the length law's paid-out length beyond the vehicle's distance
E_LENGTH_GAIN = 16  # 1/s, the length law's speed per metre of length error
N_E = 17

# ---- per-step record (float64) ---------------------------------------------------------------
R_POS = 0  # 3
R_VEL = 3  # 3
R_QUAT = 6  # 4
R_OMEGA = 10  # 3
R_ERR = 13  # 3, r - r_d
R_RMS = 16  # eq 26
R_TENSION = 17  # N at the vehicle
R_ANCHOR = 18  # N at the anchor
R_WIND = 19  # 3, m/s at the vehicle
R_THRUST = 22  # 3, saturated command, N world
R_TILT = 25  # rad, body Z from vertical
R_FORCE = 26  # 3, tether force on the vehicle, N world
R_REWARD = 29
R_REW_RMS = 30
R_REW_RATE = 31
R_REW_TILT = 32
R_REW_TERM = 33
R_CRASHED = 34
R_OUT_OF_BOUNDS = 35
R_NONFINITE = 36
R_TERMINATED = 37
R_ARMED = 38  # 1 once the vehicle has been above the floor
R_ERR2 = 39  # |e|^2 / 3 (for the episode RMS)
R_LENGTH = 40  # m, paid-out length (the tether's length without a winch)
R_LENGTH_RATE = 41  # m/s
R_DRUM_CMD = 42  # m/s, the drum speed command of the step (0 without a winch)
N_REC = 43


@njit(cache=True, forceinline=True)
def direct_thrust3(a0, a1, a2, c):
    """Direct action map: a in [-1, 1]^3 -> thrust vector (N, world), as a 3-tuple (no allocation).

    f = f_min + (a_2 + 1) / 2 (f_max - f_min); h = (a_0, a_1) / max(1, |(a_0, a_1)|);
    T = f (sin(phi_max) h_0, sin(phi_max) h_1, sqrt(1 - sin^2(phi_max) |h|^2)).
    A bijection from the unit disc x [-1, 1] onto the paper's feasible set (|T| in [f_min, f_max],
    tilt <= phi_max), the same structure as eqs 21-25 (v_12 = sin(phi_max) h).
    """
    f = c[C_F_MIN] + 0.5 * (a2 + 1.0) * (c[C_F_MAX] - c[C_F_MIN])
    h0, h1 = a0, a1
    nh2 = h0 * h0 + h1 * h1
    if nh2 > 1.0:
        nh = math.sqrt(nh2)
        h0 /= nh
        h1 /= nh
        nh2 = h0 * h0 + h1 * h1
    s = math.sin(c[C_PHI_MAX])
    return f * s * h0, f * s * h1, f * math.sqrt(max(1.0 - s * s * nh2, 0.0))


@njit(cache=True)
def direct_action(thrust, c):
    """Inverse of ``direct_thrust3`` on the saturated command (what the vehicle would fly)."""
    t = saturate_thrust_vector(thrust, c)
    f = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    s = math.sin(c[C_PHI_MAX])
    a = np.empty(3)
    a[0] = t[0] / (f * s)
    a[1] = t[1] / (f * s)
    a[2] = 2.0 * (f - c[C_F_MIN]) / (c[C_F_MAX] - c[C_F_MIN]) - 1.0
    for k in range(3):
        a[k] = min(max(a[k], -1.0), 1.0)
    return a


@njit(cache=True)
def prepare_one(action, state, target, c, e, a_out, cmd_out):
    """Clip the action to [-1, 1] (into a_out) and map it to a thrust-vector command (into cmd_out)."""
    for k in range(a_out.shape[0]):
        a_out[k] = min(max(action[k], -1.0), 1.0)
    if e[E_MODE] == MODE_RESIDUAL:
        base = sim.baseline_command(state, target, c)
        scale = e[E_RESIDUAL_SCALE]
        for k in range(3):
            cmd_out[k] = base[k] + scale * a_out[k]
    else:
        cmd_out[0], cmd_out[1], cmd_out[2] = direct_thrust3(a_out[0], a_out[1], a_out[2], c)


@njit(cache=True, forceinline=True)
def length_law(state, n, e, p):
    """The classical length law of the winch (``control.winch.length_law_speed``, m/s) on state y's
    true position and paid-out length, with the env's ``slack_margin`` and ``length_gain``."""
    dist = math.sqrt(state[S_POS] ** 2 + state[S_POS + 1] ** 2 + state[S_POS + 2] ** 2)
    rate = (state[S_POS] * state[S_VEL] + state[S_POS + 1] * state[S_VEL + 1] + state[S_POS + 2] * state[S_VEL + 2]) \
        / max(dist, 1e-9)
    return length_law_speed(dist, rate, state[drum_row(n)], e[E_SLACK_MARGIN], e[E_LENGTH_GAIN],
                            p[P_LENGTH_MIN], p[P_LENGTH_MAX])


@njit(cache=True, forceinline=True)
def drum_command(a, state, n, e, p):
    """The drum speed command (m/s) of a clipped winch action a (its entry 3)."""
    v = e[E_DRUM_SCALE] * a[3]
    if e[E_DRUM_MODE] == MODE_RESIDUAL:
        v += length_law(state, n, e, p)
    return v


def store_drum_command(drum, i, a, state, n, e, p):
    """drum[i] = ``drum_command`` with a winch (``drum`` an (N,) array), nothing without (None)."""
    raise NotImplementedError  # compiled only (numba overload)


@overload(store_drum_command)
def _store_drum_command(drum, i, a, state, n, e, p):
    if isinstance(drum, types.Array):
        def impl(drum, i, a, state, n, e, p):
            drum[i] = drum_command(a, state, n, e, p)
        return impl
    return lambda drum, i, a, state, n, e, p: None


def record_drum_command(drum, i, rec):
    """The step's drum command into env i's record with a winch (``readout_into`` leaves it 0)."""
    raise NotImplementedError


@overload(record_drum_command)
def _record_drum_command(drum, i, rec):
    if isinstance(drum, types.Array):
        def impl(drum, i, rec):
            rec[i, R_DRUM_CMD] = drum[i]
        return impl
    return lambda drum, i, rec: None


@njit(cache=True)
def prepare(action, state, target, c, e):
    a = np.empty(action.shape[0])
    cmd = np.empty(3)
    prepare_one(action, state, target, c, e, a, cmd)
    return a, cmd


@njit(cache=True)
def prepare_batch(actions, states, targets, c, e):
    """``prepare`` for N envs (serial: ~0.1 us per env, less than a parallel region's start-up)."""
    n_env = actions.shape[0]
    a = np.empty((n_env, actions.shape[1]))
    cmd = np.empty((n_env, 3))
    for i in range(n_env):
        prepare_one(actions[i], states[i], targets[i], c, e, a[i], cmd[i])
    return a, cmd


@njit(cache=True, forceinline=True)
def _copy_row(src, dst, i):
    """dst[i] = src[i] element by element: a row assignment would compile numba's shape-mismatch error
    paths, seconds of a first run for a copy whose shapes always match."""
    for j in range(src.shape[1]):
        dst[i, j] = src[i, j]


@njit(cache=True)
def _all_finite(x):
    for j in range(x.shape[0]):
        if not math.isfinite(x[j]):
            return False
    return True


@njit(cache=True, forceinline=True)
def readout_into(y, t, p, c, wind, gusts, n, target, cmd, rec_out, nodes_out):
    """The record of state y (info: ``position``, ``velocity``, ``quaternion``, ``angular_velocity``,
    ``position_error``, ``rms_error`` (eq 26), ``tether_tension``, ``anchor_tension``,
    ``tether_force``, ``tether_nodes``, ``wind``, ``thrust_vector``, ``tilt``; with a winch
    ``paid_out_length``, ``paid_out_rate``, the ground load cell is ``anchor_tension``) into ``rec_out`` and
    ``nodes_out``. Returns what the observation, termination and reward read: (R as a row-major
    9-tuple, tether force on the vehicle (N, world), wind at the vehicle (m/s), distance to the
    target (m)); tuples, not arrays: a step allocates nothing per env."""
    f0, f1, f2, tension, anchor = sim.tether_readout_into(y, t, p, wind, gusts, n, nodes_out)
    force = (f0, f1, f2)
    q = y[S_QUAT:S_QUAT + 4]
    R = _rotation9(q[0], q[1], q[2], q[3])
    air = _wind_velocity3(t, wind, gusts)
    thrust = _saturate3(cmd[0], cmd[1], cmd[2], c)
    err2 = 0.0
    for k in range(3):
        rec_out[R_POS + k] = y[S_POS + k]
        rec_out[R_VEL + k] = y[S_VEL + k]
        rec_out[R_OMEGA + k] = y[S_OMEGA + k]
        ek = y[S_POS + k] - target[k]
        rec_out[R_ERR + k] = ek
        err2 += ek * ek
        rec_out[R_WIND + k] = air[k]
        rec_out[R_THRUST + k] = thrust[k]
        rec_out[R_FORCE + k] = force[k]
    for k in range(4):
        rec_out[R_QUAT + k] = q[k]
    rec_out[R_RMS] = math.sqrt(err2 / 3.0)
    rec_out[R_ERR2] = err2 / 3.0
    rec_out[R_TENSION] = tension
    rec_out[R_ANCHOR] = anchor
    if has_drum_rows(y, n):
        rec_out[R_LENGTH] = y[drum_row(n)]
        rec_out[R_LENGTH_RATE] = y[drum_row(n) + 1]
    else:
        rec_out[R_LENGTH] = p[P_TETHER_LENGTH]
        rec_out[R_LENGTH_RATE] = 0.0
    rec_out[R_DRUM_CMD] = 0.0  # the step's command, when there is one, is the step's to record
    rec_out[R_TILT] = math.acos(min(max(R[8], -1.0), 1.0))
    return R, force, air, math.sqrt(err2)


@njit(cache=True, forceinline=True)
def _obs_value(v, noisy, noise, noise_std, high):
    """An observation entry: sensor noise added, a non-finite value zeroed, clipped to the space.
    Scalars only: an array passed to a helper costs a reference count at every call, inlined or not."""
    if noisy:
        v += noise_std * noise
    if not math.isfinite(v):
        v = 0.0
    return min(max(v, -high), high)


@njit(cache=True, forceinline=True)
def observation_into(y, R, force, air, action, rec, noise, noise_std, obs_high, e, obs_out):
    """The observation (``obs``; its entries are ``observation_names``): position error, velocity,
    attitude, body rates, the load cell (the tether force in the body frame, R^T F), the action just
    applied, with a winch its length, rate, ground load cell and drum action, optionally the wind;
    sensor noise added, non-finite entries zeroed, clipped to the space (``_obs_value``). R: the
    row-major 9-tuple of ``readout_into``."""
    q = y[S_QUAT:S_QUAT + 4]
    noisy = e[E_NOISE] != 0.0
    for k in range(3):
        obs_out[k] = _obs_value(rec[R_ERR + k], noisy, noise[k], noise_std[k], obs_high[k])
        obs_out[3 + k] = _obs_value(y[S_VEL + k], noisy, noise[3 + k], noise_std[3 + k], obs_high[3 + k])
    if e[E_ATT_MATRIX] != 0.0:  # R column by column; constant tuple indices (a run-time one is a branch table)
        att = (R[0], R[3], R[6], R[1], R[4], R[7], R[2], R[5], R[8])
        for k in range(9):
            obs_out[6 + k] = _obs_value(att[k], noisy, noise[6 + k], noise_std[6 + k], obs_high[6 + k])
        j = 15
    else:
        sign = -1.0 if q[0] < 0.0 else 1.0
        for k in range(4):
            obs_out[6 + k] = _obs_value(sign * q[k], noisy, noise[6 + k], noise_std[6 + k], obs_high[6 + k])
        j = 10
    for k in range(3):
        obs_out[j + k] = _obs_value(y[S_OMEGA + k], noisy, noise[j + k], noise_std[j + k], obs_high[j + k])
    load_cell = (R[0] * force[0] + R[3] * force[1] + R[6] * force[2],
                 R[1] * force[0] + R[4] * force[1] + R[7] * force[2],
                 R[2] * force[0] + R[5] * force[1] + R[8] * force[2])
    for k in range(3):
        obs_out[j + 3 + k] = _obs_value(load_cell[k], noisy, noise[j + 3 + k], noise_std[j + 3 + k],
                                        obs_high[j + 3 + k])
        obs_out[j + 6 + k] = _obs_value(action[k], noisy, noise[j + 6 + k], noise_std[j + 6 + k], obs_high[j + 6 + k])
    j += 9
    if e[E_WINCH] != 0.0:  # the winch: paid-out length and rate, its load cell, its previous action
        obs_out[j] = _obs_value(rec[R_LENGTH], noisy, noise[j], noise_std[j], obs_high[j])
        obs_out[j + 1] = _obs_value(rec[R_LENGTH_RATE], noisy, noise[j + 1], noise_std[j + 1], obs_high[j + 1])
        obs_out[j + 2] = _obs_value(rec[R_ANCHOR], noisy, noise[j + 2], noise_std[j + 2], obs_high[j + 2])
        obs_out[j + 3] = _obs_value(action[3], noisy, noise[j + 3], noise_std[j + 3], obs_high[j + 3])
        j += 4
    if e[E_OBS_WIND] != 0.0:
        for k in range(3):
            obs_out[j + k] = _obs_value(air[k], noisy, noise[j + k], noise_std[j + k], obs_high[j + k])


@njit(cache=True, forceinline=True)
def termination_into(z, dist, finite, armed, e, rec_out):
    """Whether the episode ends (``terminated``; info: ``crashed`` below the floor once armed,
    ``out_of_bounds`` beyond ``max_distance`` of the target, ``nonfinite``); arms the floor check
    once the vehicle is above it."""
    crashed = armed and z < e[E_FLOOR]
    rec_out[R_ARMED] = 1.0 if (armed or z >= e[E_FLOOR]) else 0.0
    oob = not (dist <= e[E_MAX_DISTANCE])
    terminated = crashed or oob or (not finite)
    rec_out[R_CRASHED] = 1.0 if crashed else 0.0
    rec_out[R_OUT_OF_BOUNDS] = 1.0 if oob else 0.0
    rec_out[R_NONFINITE] = 0.0 if finite else 1.0
    rec_out[R_TERMINATED] = 1.0 if terminated else 0.0
    return terminated


@njit(cache=True, forceinline=True)
def reward_terms_into(rms, tilt, action, prev_action, terminated, remaining, e, rec_out):
    """The reward and its terms (info: ``reward_rms`` -E or -E^2 of eq 26, ``reward_action_rate``,
    ``reward_tilt``, ``reward_termination``: a constant plus a cost per step left)."""
    da = 0.0
    for k in range(action.shape[0]):
        dk = action[k] - prev_action[k]
        da += dk * dk
    if not math.isfinite(rms):
        rms = e[E_MAX_DISTANCE]
    r_rms = -rms * rms if e[E_ERR_SQUARED] != 0.0 else -rms
    r_rate = -e[E_W_RATE] * da
    r_tilt = -e[E_W_TILT] * tilt if math.isfinite(tilt) else -e[E_W_TILT] * math.pi
    r_term = -(e[E_TERM_CONST] + e[E_TERM_PER_STEP] * remaining) if terminated else 0.0
    rec_out[R_REW_RMS] = r_rms
    rec_out[R_REW_RATE] = r_rate
    rec_out[R_REW_TILT] = r_tilt
    rec_out[R_REW_TERM] = r_term
    rec_out[R_REWARD] = r_rms + r_rate + r_tilt + r_term


@njit(cache=True)
def observe_one(state, prev_state, t, p, c, wind, gusts, n, target, action, prev_action, cmd, noise, noise_std,
                obs_high, e, armed, remaining, obs_out, rec_out, nodes_out):
    """What follows the physics in a step: ``readout_into`` -> ``observation_into`` ->
    ``termination_into`` -> ``reward_terms_into``, into ``obs_out``, ``rec_out`` (the info record),
    ``nodes_out``.

    A non-finite ``state`` is flagged and everything is computed from ``prev_state`` instead.
    ``action``: the clipped action just applied (the obs's "previous action" slot);
    ``prev_action``: the one before (action-rate penalty); ``remaining``: steps left after this one.
    """
    finite = _all_finite(state)
    y = state if finite else prev_state
    R, force, air, dist = readout_into(y, t, p, c, wind, gusts, n, target, cmd, rec_out, nodes_out)
    observation_into(y, R, force, air, action, rec_out, noise, noise_std, obs_high, e, obs_out)
    terminated = termination_into(y[S_POS + 2], dist, finite, armed, e, rec_out)
    reward_terms_into(rec_out[R_RMS], rec_out[R_TILT], action, prev_action, terminated, remaining, e, rec_out)


def observe(state, prev_state, t, p, c, wind, gusts, n, target, action, prev_action, cmd, noise, noise_std,
            obs_high, e, armed, remaining):
    """``observe_batch`` for one env: (obs (d,), record (N_REC,), nodes (n, 3)); ``state`` is not
    changed. One compiled readout serves the single env and the batch (a first run compiles it once)."""
    def row(x):
        return np.ascontiguousarray(x, dtype=np.float64).reshape((1,) + np.shape(x))

    obs, rec, nodes = observe_batch(row(state).copy(), row(prev_state), np.full(1, float(t)), p, c, row(wind),
                                    row(gusts), n, row(target), row(action), row(prev_action), row(cmd),
                                    np.asarray(noise, dtype=np.float32).reshape(1, 1, -1), np.zeros(1, dtype=np.int64),
                                    noise_std, obs_high, e, np.full(1, bool(armed)), np.full(1, int(remaining)))
    return obs[0], rec[0], nodes[0]


@njit(cache=True)
def observe_batch(states, prev_states, times, p, c, winds, gusts, n, targets, actions, prev_actions, cmds, noise,
                  noise_row, noise_std, obs_high, e, armed, remaining):
    """``observe`` for N envs. Rows of ``states`` that are not finite are replaced (in place) by
    ``prev_states``. ``noise`` is (N, steps + 1, d) (or (N, 1, d) when noise is off), ``noise_row``
    (N,) picks each env's row.

    Serial: the step itself runs it per env inside each block of ``step_batch``; this is for resets
    and the guarded rare path."""
    n_env = states.shape[0]
    d = obs_high.shape[0]
    obs = np.empty((n_env, d), dtype=np.float32)
    rec = np.empty((n_env, N_REC))
    nodes = np.empty((n_env, n, 3))
    for i in range(n_env):
        observe_one(states[i], prev_states[i], times[i], p, c, winds[i], gusts[i], n, targets[i], actions[i],
                    prev_actions[i], cmds[i], noise[i, noise_row[i]], noise_std, obs_high, e, armed[i],
                    remaining[i], obs[i], rec[i], nodes[i])
        if rec[i, R_NONFINITE] != 0.0:
            _copy_row(prev_states, states, i)
    return obs, rec, nodes


@njit(cache=True, forceinline=True)
def action_size(e):
    """3 (the thrust vector), 4 with a winch (its drum speed command last)."""
    return 4 if e[E_WINCH] != 0.0 else 3


@njit(cache=True)
def baseline_actions_batch(states, targets, c, e):
    """The paper's controller as actions: its direct-map inverse (direct mode) or zeros (residual). With
    a winch the drum entry is 0: the drum held (direct mode) or the length law (residual)."""
    n_env = states.shape[0]
    out = np.zeros((n_env, action_size(e)))
    if e[E_MODE] == MODE_RESIDUAL:
        return out
    for i in range(n_env):
        out[i, :3] = direct_action(sim.baseline_command(states[i], targets[i], c), c)
    return out


@njit(cache=True)
def baseline_action(state, target, c, e):
    out = np.zeros(action_size(e))
    if e[E_MODE] == MODE_RESIDUAL:
        return out
    out[:3] = direct_action(sim.baseline_command(state, target, c), c)
    return out


@njit(cache=True)
def baseline_actions_from_obs(obs, targets, c, e, att_matrix):
    """Approximate baseline from observations (float32, possibly noisy): r = e + r_d, v, v_3."""
    n_env = obs.shape[0]
    out = np.zeros((n_env, action_size(e)))
    if e[E_MODE] == MODE_RESIDUAL:
        return out
    for i in range(n_env):
        pos = np.empty(3)
        vel = np.empty(3)
        for k in range(3):
            pos[k] = np.float64(obs[i, k]) + targets[i, k]
            vel[k] = np.float64(obs[i, 3 + k])
        if att_matrix:
            v3 = np.float64(obs[i, 14])  # R[2, 2]: third column's Z
        else:
            x, y = np.float64(obs[i, 7]), np.float64(obs[i, 8])
            v3 = 1.0 - 2.0 * (x * x + y * y)
        from_state = np.zeros(13)
        from_state[S_POS:S_POS + 3] = pos
        from_state[S_VEL:S_VEL + 3] = vel
        # a quaternion with the same v_3: rotation about X_B by acos(v_3)
        ang = math.acos(min(max(v3, -1.0), 1.0))
        from_state[S_QUAT] = math.cos(0.5 * ang)
        from_state[S_QUAT + 1] = math.sin(0.5 * ang)
        out[i, :3] = direct_action(sim.baseline_command(from_state, targets[i], c), c)
    return out


@njit(cache=True, nogil=True)
def step_block(lo, hi, actions, states, times, times1, h, n_substeps, p, c, winds, gusts, n, integrator,
               accurate_substeps, targets, e, prev_actions, noise, noise_row, noise_std, obs_high, armed, remaining,
               drum, new, a, cmd, obs, rec, nodes):
    """One control step of envs lo..hi-1: the action map (``prepare_one``) per env, the physics of all
    of them as one block of lanes (``sim.advance_block``), then per env the readout, observation,
    termination and reward terms (``observe_one``). Arrays as in
    ``observe_batch``; ``drum``: scratch (N,) for the drum speed commands with a winch, None without;
    results into rows of ``new`` (the previous state again where the result is not finite), ``a``
    (clipped actions), ``cmd``, ``obs``, ``rec``, ``nodes``."""
    # borrowed views (``physics.views``; the caller holds the arrays): a row passed on per env
    # counts no references
    (actions, states, times, times1, p, c, winds, gusts, targets, e, prev_actions, noise, noise_row, noise_std,
     obs_high, armed, remaining, drum, new, a, cmd, obs, rec, nodes) = borrowed(
        (actions, states, times, times1, p, c, winds, gusts, targets, e, prev_actions, noise, noise_row, noise_std,
         obs_high, armed, remaining, drum, new, a, cmd, obs, rec, nodes))
    for i in range(lo, hi):
        prepare_one(actions[i], states[i], targets[i], c, e, a[i], cmd[i])
        store_drum_command(drum, i, a[i], states[i], n, e, p)
    sim.advance_block(states, cmd, times, lo, hi, h, n_substeps, p, c, winds, gusts, n, integrator, accurate_substeps,
                      drum, new)
    for i in range(lo, hi):
        observe_one(new[i], states[i], times1[i], p, c, winds[i], gusts[i], n, targets[i], a[i], prev_actions[i],
                    cmd[i], noise[i, noise_row[i]], noise_std, obs_high, e, armed[i], remaining[i], obs[i], rec[i],
                    nodes[i])
        record_drum_command(drum, i, rec)
        if rec[i, R_NONFINITE] != 0.0:
            _copy_row(states, new, i)


class OneEnvStep:
    """``step_block`` for the single env, a block of one lane (the same compiled code as env i of a
    batch, called from here rather than from a compiled wrapper: a first run compiles one entry less).
    It keeps the block's per-step inputs (times, flags, the noise row) as arrays of one, written in
    place each step, and the thrust command it writes (which the env does not read); ``m`` state
    entries, ``n`` nodes, ``obs_dim`` observations."""

    def __init__(self, m: int, n: int, obs_dim: int, winch: bool):
        self.m, self.n, self.obs_dim = m, n, obs_dim
        self.t, self.t1 = np.zeros(1), np.zeros(1)  # not views of one array: a pickled copy keeps no views
        self.armed = np.zeros(1, dtype=np.bool_)
        self.remaining = np.zeros(1, dtype=np.int64)
        self.noise_row = np.zeros(1, dtype=np.int64)
        self.cmd = np.empty((1, 3))
        self.drum = np.empty(1) if winch else None

    def __call__(self, action, state, t, t1, h, n_substeps, p, c, wind, gusts, n, integrator, accurate_substeps,
                 target, e, prev_action, noise, noise_std, obs_high, armed, remaining):
        """(ok, new state, clipped action, obs, record, nodes); ok is False (and nothing is
        computed) when the action contains NaN. ``action``, ``state``, ``target``, ``prev_action`` are
        float64 arrays, ``noise`` float32 (this step's row); with a winch (``e[E_WINCH]``) the action
        has 4 entries."""
        for x in action.tolist():
            if x != x:
                return False, None, None, None, None, None
        new = np.empty((1, self.m))
        a = np.empty((1, action.shape[0]))
        obs = np.empty((1, self.obs_dim), dtype=np.float32)
        rec = np.empty((1, N_REC))
        nodes = np.empty((1, self.n, 3))
        self.t[0], self.t1[0] = t, t1
        self.armed[0] = armed
        self.remaining[0] = remaining
        step_block(0, 1, action[None], state[None], self.t, self.t1, h, n_substeps, p, c, wind[None], gusts[None], n,
                   integrator, accurate_substeps, target[None], e, prev_action[None], noise[None, None],
                   self.noise_row, noise_std, obs_high, self.armed, self.remaining, self.drum, new, a, self.cmd, obs,
                   rec, nodes)
        return True, new[0], a[0], obs[0], rec[0], nodes[0]


def step_batch(actions, states, times, times1, h, n_substeps, p, c, winds, gusts, n, integrator, accurate_substeps,
               targets, e, prev_actions, noise, noise_row, noise_std, obs_high, armed, remaining, n_threads,
               between=None):
    """``step_block`` for N envs, the blocks of ``sim.n_blocks`` run on up to ``n_threads`` threads
    (``_threads.run_blocks``: the compiled block releases the GIL; ``between``: its Python jobs). Arrays
    as in ``observe_batch``; returns (new states, clipped actions, commands, obs, records, nodes)."""
    n_env = states.shape[0]
    new = np.empty_like(states)
    a = np.empty((n_env, actions.shape[1]))
    cmd = np.empty((n_env, 3))
    obs = np.empty((n_env, obs_high.shape[0]), dtype=np.float32)
    rec = np.empty((n_env, N_REC))
    nodes = np.empty((n_env, n, 3))
    drum = np.empty(n_env) if e[E_WINCH] != 0.0 else None
    run_blocks(step_block, n_env, n_threads, actions, states, times, times1, h, n_substeps, p, c, winds, gusts, n,
               integrator, accurate_substeps, targets, e, prev_actions, noise, noise_row, noise_std, obs_high, armed,
               remaining, drum, new, a, cmd, obs, rec, nodes, between=between)
    return new, a, cmd, obs, rec, nodes
