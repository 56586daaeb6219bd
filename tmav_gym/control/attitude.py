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
from ..physics.vehicle import quaternion_from_matrix, rotation_matrix, rotor_thrusts_for, wrench_from_rotors


@njit(cache=True, fastmath=FASTMATH)
def desired_attitude(thrust_vector, yaw):
    """R_d whose third column is the unit thrust direction, heading ``yaw`` (rad)."""
    f = math.sqrt(thrust_vector[0] ** 2 + thrust_vector[1] ** 2 + thrust_vector[2] ** 2)
    if f < 1e-12:
        z0, z1, z2 = 0.0, 0.0, 1.0
    else:
        z0, z1, z2 = thrust_vector[0] / f, thrust_vector[1] / f, thrust_vector[2] / f
    c0, c1 = math.cos(yaw), math.sin(yaw)
    # b2 = b3 x b1c
    y0, y1, y2 = -z2 * c1, z2 * c0, z0 * c1 - z1 * c0
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if ny < 1e-9:  # thrust along b1c: use b1c = Y instead
        y0, y1, y2 = -z2, 0.0, z0
        ny = math.sqrt(y0 * y0 + y2 * y2)
    y0, y1, y2 = y0 / ny, y1 / ny, y2 / ny
    R = np.empty((3, 3))
    R[0, 0] = y1 * z2 - y2 * z1  # b1 = b2 x b3
    R[1, 0] = y2 * z0 - y0 * z2
    R[2, 0] = y0 * z1 - y1 * z0
    R[0, 1], R[1, 1], R[2, 1] = y0, y1, y2
    R[0, 2], R[1, 2], R[2, 2] = z0, z1, z2
    return R


@njit(cache=True, fastmath=FASTMATH)
def attitude_wrench(state, thrust_vector, p):
    """[f, tau_1, tau_2, tau_3] the rotors deliver for a thrust-vector command, through allocation.

    In the ideal mode, ``state`` is modified in place (attitude set to R_d, omega to zero) and the
    wrench is the commanded thrust with no torque.
    """
    f_cmd = math.sqrt(thrust_vector[0] ** 2 + thrust_vector[1] ** 2 + thrust_vector[2] ** 2)
    Rd = desired_attitude(thrust_vector, p[P_YAW_CMD])
    wrench = np.zeros(4)
    if p[P_ATT_IDEAL] != 0.0:
        state[S_QUAT:S_QUAT + 4] = quaternion_from_matrix(Rd)
        state[S_OMEGA:S_OMEGA + 3] = 0.0
        wrench[0] = f_cmd
        return wrench
    R = rotation_matrix(state[S_QUAT:S_QUAT + 4])
    # E = R_d^T R - R^T R_d is skew; e_R = vee(E) / 2
    E01 = E02 = E10 = E12 = E20 = E21 = 0.0
    for k in range(3):
        E21 += Rd[k, 2] * R[k, 1] - R[k, 2] * Rd[k, 1]
        E02 += Rd[k, 0] * R[k, 2] - R[k, 0] * Rd[k, 2]
        E10 += Rd[k, 1] * R[k, 0] - R[k, 1] * Rd[k, 0]
    e_r = (0.5 * E21, 0.5 * E02, 0.5 * E10)
    w0, w1, w2 = state[S_OMEGA], state[S_OMEGA + 1], state[S_OMEGA + 2]
    h0, h1, h2 = p[P_I1] * w0, p[P_I2] * w1, p[P_I3] * w2
    tau = np.empty(3)
    tau[0] = -p[P_ATT_KR1] * e_r[0] - p[P_ATT_KW1] * w0 + (w1 * h2 - w2 * h1)
    tau[1] = -p[P_ATT_KR1 + 1] * e_r[1] - p[P_ATT_KW1 + 1] * w1 + (w2 * h0 - w0 * h2)
    tau[2] = -p[P_ATT_KR1 + 2] * e_r[2] - p[P_ATT_KW1 + 2] * w2 + (w0 * h1 - w1 * h0)
    return wrench_from_rotors(rotor_thrusts_for(f_cmd, tau, p), p)
