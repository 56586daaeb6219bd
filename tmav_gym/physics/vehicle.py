"""The octocopter as a rigid body: attitude kinematics and dynamics (eqs 1-5), translation (eq 6),
frame drag (eq 7) and the flat octocopter's rotor allocation.

Pure functions over float64 arrays, compiled with numba. Quaternions are scalar first,
``q = (w, x, y, z)``, rotating body vectors into the reference frame ``S_R`` (Z up).
"""

import math

import numpy as np
from numba import njit

from .params import (
    FASTMATH,
    P_ARM,
    P_FRAME_AREA,
    P_FRAME_CD,
    P_I1,
    P_I2,
    P_I3,
    P_RHO,
    P_ROTOR_MAX,
    P_ROTOR_MIN,
    P_YAW_COEF,
)

N_ROTORS = 8


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _rotation9(w, x, y, z):
    """Body -> world rotation matrix of a unit quaternion as a row-major 9-tuple (no allocation)."""
    return (
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )


@njit(cache=True, fastmath=FASTMATH)
def rotation_matrix(q):
    """Body -> world rotation matrix of a unit quaternion (w, x, y, z)."""
    r = _rotation9(q[0], q[1], q[2], q[3])
    R = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[i, j] = r[3 * i + j]
    return R


@njit(cache=True, fastmath=FASTMATH)
def quaternion_from_matrix(R):
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method, stable for any angle)."""
    q = np.empty(4)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        q *= -1.0
    return q


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _quaternion_rate4(w, x, y, z, p, r_, s):
    """Eqs 1-3 on scalars: q_dot = Omega(omega) q as a 4-tuple."""
    return (
        0.5 * (-p * x - r_ * y - s * z),
        0.5 * (p * w + s * y - r_ * z),
        0.5 * (r_ * w - s * x + p * z),
        0.5 * (s * w + r_ * x - p * y),
    )


@njit(cache=True, fastmath=FASTMATH)
def quaternion_rate(q, omega):
    """Eqs 1-3: q_dot = Omega(omega) q, with omega in S_B."""
    r = _quaternion_rate4(q[0], q[1], q[2], q[3], omega[0], omega[1], omega[2])
    dq = np.empty(4)
    for k in range(4):
        dq[k] = r[k]
    return dq


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _angular_acceleration3(w0, w1, w2, tau0, tau1, tau2, p):
    """Eqs 4-5 on scalars: I omega_dot = tau - omega x (I omega), diagonal inertia; a 3-tuple."""
    i1, i2, i3 = p[P_I1], p[P_I2], p[P_I3]
    h0, h1, h2 = i1 * w0, i2 * w1, i3 * w2
    return (
        (tau0 - (w1 * h2 - w2 * h1)) / i1,
        (tau1 - (w2 * h0 - w0 * h2)) / i2,
        (tau2 - (w0 * h1 - w1 * h0)) / i3,
    )


@njit(cache=True, fastmath=FASTMATH)
def angular_acceleration(omega, torque, p):
    """Eqs 4-5: I omega_dot = tau - omega x (I omega), diagonal inertia."""
    r = _angular_acceleration3(omega[0], omega[1], omega[2], torque[0], torque[1], torque[2], p)
    out = np.empty(3)
    for k in range(3):
        out[k] = r[k]
    return out


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _frame_drag3(vx, vy, vz, wx, wy, wz, p):
    """Eq 7 on scalars (velocity v, wind w): the frame drag as a 3-tuple (N, world)."""
    u0 = wx - vx
    u1 = wy - vy
    u2 = wz - vz
    k = 0.5 * p[P_RHO] * p[P_FRAME_CD] * p[P_FRAME_AREA] * math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    return k * u0, k * u1, k * u2


@njit(cache=True, fastmath=FASTMATH)
def frame_drag(velocity, wind, p):
    """Eq 7 along the relative air velocity: D = 1/2 rho C_d A_o |u| u, u = wind - r_dot (N, world)."""
    r = _frame_drag3(velocity[0], velocity[1], velocity[2], wind[0], wind[1], wind[2], p)
    out = np.empty(3)
    for k in range(3):
        out[k] = r[k]
    return out


_R2 = math.sqrt(0.5)
# cos / sin of rotor i's angle 45 i degrees from X_B, and its spin direction
ROTOR_COS = np.array((1.0, _R2, 0.0, -_R2, -1.0, -_R2, 0.0, _R2))
ROTOR_SIN = np.array((0.0, _R2, 1.0, _R2, 0.0, -_R2, -1.0, -_R2))
ROTOR_SPIN = np.array((1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0))


@njit(cache=True, fastmath=FASTMATH)
def allocation_matrix(p):
    """Rotor thrusts (N, 8) -> [total thrust f (N), tau_1, tau_2, tau_3 (N m)] for the flat octocopter.

    Rotor i sits at angle 45 i degrees from X_B at arm length l, spinning in alternate directions
    (s_i = +1, -1, ...); its thrust T_i along Z_B gives roll torque l sin(psi_i) T_i, pitch torque
    -l cos(psi_i) T_i and a reaction yaw torque s_i k_tau T_i.
    """
    A = np.empty((4, N_ROTORS))
    arm, k_tau = p[P_ARM], p[P_YAW_COEF]
    for i in range(N_ROTORS):
        A[0, i] = 1.0
        A[1, i] = arm * ROTOR_SIN[i]
        A[2, i] = -arm * ROTOR_COS[i]
        A[3, i] = k_tau * ROTOR_SPIN[i]
    return A


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _rotor_offset(i, tau0, tau1, tau2, arm, k_tau):
    """Rotor i's share of the torques in the minimum-norm allocation (N)."""
    return (ROTOR_SIN[i] * tau0 - ROTOR_COS[i] * tau1) / (4.0 * arm) + ROTOR_SPIN[i] * tau2 / (8.0 * k_tau)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _rotor_collective(thrust, tau0, tau1, tau2, p):
    """The collective per-rotor thrust c of ``rotor_thrusts_for`` (rotor i then gets clip(d_i + c))."""
    arm, k_tau = p[P_ARM], p[P_YAW_COEF]
    lo, hi = p[P_ROTOR_MIN], p[P_ROTOR_MAX]
    dmin = 1e300
    dmax = -1e300
    for i in range(N_ROTORS):
        d = _rotor_offset(i, tau0, tau1, tau2, arm, k_tau)
        dmin = min(dmin, d)
        dmax = max(dmax, d)
    c = thrust / N_ROTORS
    c_lo = lo - dmin
    c_hi = hi - dmax
    if c_lo <= c_hi:
        c = min(max(c, c_lo), c_hi)
    return c


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _rotor_thrust(i, c, tau0, tau1, tau2, p):
    """Rotor i's thrust (N) for collective c, within [rotor_min, rotor_max]."""
    d = _rotor_offset(i, tau0, tau1, tau2, p[P_ARM], p[P_YAW_COEF])
    return min(max(d + c, p[P_ROTOR_MIN]), p[P_ROTOR_MAX])


@njit(cache=True, fastmath=FASTMATH)
def rotor_thrusts_for(thrust, torque, p):
    """Per-rotor thrusts (N) that realise (f, tau) within [rotor_min, rotor_max].

    Minimum-norm allocation (pseudo-inverse of ``allocation_matrix``; for this symmetric layout
    A A^T = diag(8, 4 l^2, 4 l^2, 8 k^2)); when a rotor would leave its range, the collective part
    is shifted first so that attitude torques keep priority (as flight stacks do), and what still
    does not fit is clipped. The result is what the rotors really give.
    """
    out = np.empty(N_ROTORS)
    c = _rotor_collective(thrust, torque[0], torque[1], torque[2], p)
    for i in range(N_ROTORS):
        out[i] = _rotor_thrust(i, c, torque[0], torque[1], torque[2], p)
    return out


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _wrench_add(i, thrust_i, w0, w1, w2, w3, arm, k_tau):
    """[f, tau_1, tau_2, tau_3] plus rotor i's contribution at thrust ``thrust_i``."""
    return (
        w0 + thrust_i,
        w1 + arm * ROTOR_SIN[i] * thrust_i,
        w2 - arm * ROTOR_COS[i] * thrust_i,
        w3 + k_tau * ROTOR_SPIN[i] * thrust_i,
    )


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _allocated_wrench4(thrust, tau0, tau1, tau2, p):
    """``wrench_from_rotors(rotor_thrusts_for(...))`` as a 4-tuple, without the rotor array."""
    arm, k_tau = p[P_ARM], p[P_YAW_COEF]
    c = _rotor_collective(thrust, tau0, tau1, tau2, p)
    w0 = w1 = w2 = w3 = 0.0
    for i in range(N_ROTORS):
        w0, w1, w2, w3 = _wrench_add(i, _rotor_thrust(i, c, tau0, tau1, tau2, p), w0, w1, w2, w3, arm, k_tau)
    return w0, w1, w2, w3


@njit(cache=True, fastmath=FASTMATH)
def wrench_from_rotors(rotor_thrusts, p):
    """[f, tau_1, tau_2, tau_3] from per-rotor thrusts."""
    arm, k_tau = p[P_ARM], p[P_YAW_COEF]
    w0 = w1 = w2 = w3 = 0.0
    for i in range(N_ROTORS):
        w0, w1, w2, w3 = _wrench_add(i, rotor_thrusts[i], w0, w1, w2, w3, arm, k_tau)
    w = np.empty(4)
    w[0], w[1], w[2], w[3] = w0, w1, w2, w3
    return w
