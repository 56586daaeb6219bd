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


@njit(cache=True)
def desired_attitude(thrust_vector, yaw):
    """R_d whose third column is the unit thrust direction, heading ``yaw`` (rad)."""
    f = math.sqrt(thrust_vector[0] ** 2 + thrust_vector[1] ** 2 + thrust_vector[2] ** 2)
    b3 = np.array([0.0, 0.0, 1.0]) if f < 1e-12 else thrust_vector / f
    b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b2 = np.cross(b3, b1c)
    nb2 = math.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2)
    if nb2 < 1e-9:  # thrust along b1c: pick any perpendicular heading
        b2 = np.cross(b3, np.array([0.0, 1.0, 0.0]))
        nb2 = math.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2)
    b2 = b2 / nb2
    b1 = np.cross(b2, b3)
    R = np.empty((3, 3))
    R[:, 0] = b1
    R[:, 1] = b2
    R[:, 2] = b3
    return R


@njit(cache=True)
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
    E = Rd.T @ R - R.T @ Rd
    e_r = 0.5 * np.array([E[2, 1], E[0, 2], E[1, 0]])
    w = state[S_OMEGA:S_OMEGA + 3]
    inertia = np.array([p[P_I1], p[P_I2], p[P_I3]])
    tau = np.empty(3)
    for k in range(3):
        tau[k] = -p[P_ATT_KR1 + k] * e_r[k] - p[P_ATT_KW1 + k] * w[k]
    h = inertia * w
    tau += np.cross(w, h)
    return wrench_from_rotors(rotor_thrusts_for(f_cmd, tau, p), p)
