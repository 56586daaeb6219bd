"""Inner attitude loop: turns the body Z axis toward the commanded thrust direction v.

Geometric tracking control on SO(3) (Lee, Leok & McClamroch 2010, "Geometric tracking control of a
quadrotor UAV on SE(3)"), with the desired attitude built from v and a commanded heading:

    b3 = v,  b2 = b3 x b1c / |b3 x b1c|,  b1 = b2 x b3,   b1c = (cos psi, sin psi, 0)
    e_R = 1/2 vee(R_d^T R - R^T R_d),   e_w = omega       (the command is held: omega_d = 0)
    tau = -K_R e_R - K_w e_w + omega x I omega

with K_R = I w_a^2 and K_w = 2 zeta_a w_a I per axis (``config.AttitudeParams``), so that each axis
behaves about like a second-order system of bandwidth w_a, well above the position loop's 2.5 rad/s.
The torques and the thrust go through the rotor allocation, whose per-rotor limits decide what the
vehicle really gets. In the ``ideal`` mode the body is set to R_d at once (the paper's simplification).
"""

import math

import numpy as np
from numba import njit

from ..physics.params import (
    FASTMATH,
    P_ATT_IDEAL,
    P_ATT_KR1,
    P_ATT_KW1,
    P_I1,
    P_I2,
    P_I3,
    P_YAW_CMD,
    S_OMEGA,
    S_QUAT,
)
from ..physics.vehicle import _allocated_wrench4, _rotation9, quaternion_from_matrix


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _desired_attitude9(f0, f1, f2, yaw):
    """``desired_attitude`` of the thrust vector (f0, f1, f2) as a row-major 9-tuple (no allocation)."""
    f = math.sqrt(f0 ** 2 + f1 ** 2 + f2 ** 2)
    if f < 1e-12:
        z0, z1, z2 = 0.0, 0.0, 1.0
    else:
        z0, z1, z2 = f0 / f, f1 / f, f2 / f
    c0, c1 = math.cos(yaw), math.sin(yaw)
    # b2 = b3 x b1c
    y0, y1, y2 = -z2 * c1, z2 * c0, z0 * c1 - z1 * c0
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if ny < 1e-9:  # thrust along b1c: use b1c = Y instead
        y0, y1, y2 = -z2, 0.0, z0
        ny = math.sqrt(y0 * y0 + y2 * y2)
    y0, y1, y2 = y0 / ny, y1 / ny, y2 / ny
    # columns b1 = b2 x b3, b2, b3
    return (
        y1 * z2 - y2 * z1, y0, z0,
        y2 * z0 - y0 * z2, y1, z1,
        y0 * z1 - y1 * z0, y2, z2,
    )


@njit(cache=True, fastmath=FASTMATH)
def desired_attitude(thrust_vector, yaw):
    """R_d whose third column is the unit thrust direction, heading ``yaw`` (rad)."""
    r = _desired_attitude9(thrust_vector[0], thrust_vector[1], thrust_vector[2], yaw)
    R = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[i, j] = r[3 * i + j]
    return R


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def geometric_wrench4(q0, q1, q2, q3, w0, w1, w2, f_cmd, Rd, p):
    """The geometric loop on scalars: attitude q, body rate omega, the command's thrust f_cmd (N) and
    desired attitude ``Rd`` (a 9-tuple from ``_desired_attitude9``) -> the allocated wrench
    (f, tau_1, tau_2, tau_3)."""
    R = _rotation9(q0, q1, q2, q3)
    # E = R_d^T R - R^T R_d is skew; e_R = vee(E) / 2
    E02 = E10 = E21 = 0.0
    for k in range(3):
        E21 += Rd[3 * k + 2] * R[3 * k + 1] - R[3 * k + 2] * Rd[3 * k + 1]
        E02 += Rd[3 * k] * R[3 * k + 2] - R[3 * k] * Rd[3 * k + 2]
        E10 += Rd[3 * k + 1] * R[3 * k] - R[3 * k + 1] * Rd[3 * k]
    e_r0, e_r1, e_r2 = 0.5 * E21, 0.5 * E02, 0.5 * E10
    h0, h1, h2 = p[P_I1] * w0, p[P_I2] * w1, p[P_I3] * w2
    tau0 = -p[P_ATT_KR1] * e_r0 - p[P_ATT_KW1] * w0 + (w1 * h2 - w2 * h1)
    tau1 = -p[P_ATT_KR1 + 1] * e_r1 - p[P_ATT_KW1 + 1] * w1 + (w2 * h0 - w0 * h2)
    tau2 = -p[P_ATT_KR1 + 2] * e_r2 - p[P_ATT_KW1 + 2] * w2 + (w0 * h1 - w1 * h0)
    return _allocated_wrench4(f_cmd, tau0, tau1, tau2, p)


@njit(cache=True, fastmath=FASTMATH)
def ideal_attitude_into(state, t0, t1, t2, p):
    """The ideal mode: set the state's attitude to R_d of the command and its body rate to zero;
    returns the commanded thrust (N)."""
    tv = np.empty(3)
    tv[0], tv[1], tv[2] = t0, t1, t2
    q = quaternion_from_matrix(desired_attitude(tv, p[P_YAW_CMD]))
    for k in range(4):  # element by element: a slice assignment compiles numba's shape-error paths
        state[S_QUAT + k] = q[k]
    for k in range(3):
        state[S_OMEGA + k] = 0.0
    return math.sqrt(t0 ** 2 + t1 ** 2 + t2 ** 2)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _attitude_wrench4(state, thrust_vector, p):
    """``attitude_wrench`` as a 4-tuple (f, tau_1, tau_2, tau_3), without allocating in the usual mode."""
    t0, t1, t2 = thrust_vector[0], thrust_vector[1], thrust_vector[2]
    if p[P_ATT_IDEAL] != 0.0:
        return ideal_attitude_into(state, t0, t1, t2, p), 0.0, 0.0, 0.0
    return geometric_wrench4(state[S_QUAT], state[S_QUAT + 1], state[S_QUAT + 2], state[S_QUAT + 3],
                             state[S_OMEGA], state[S_OMEGA + 1], state[S_OMEGA + 2],
                             math.sqrt(t0 ** 2 + t1 ** 2 + t2 ** 2), _desired_attitude9(t0, t1, t2, p[P_YAW_CMD]), p)


@njit(cache=True, fastmath=FASTMATH)
def attitude_wrench(state, thrust_vector, p):
    """[f, tau_1, tau_2, tau_3] the rotors deliver for a thrust-vector command, through allocation.

    In the ideal mode, ``state`` is modified in place (attitude set to R_d, omega to zero) and the
    wrench is the commanded thrust with no torque.
    """
    w0, w1, w2, w3 = _attitude_wrench4(state, thrust_vector, p)
    wrench = np.empty(4)
    wrench[0], wrench[1], wrench[2], wrench[3] = w0, w1, w2, w3
    return wrench
