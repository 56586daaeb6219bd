"""The lumped-mass elastic tether of eqs 8-17.

Nodes are counted from the anchor O (node 0, fixed) to the vehicle's centre of mass (node n-1);
element e joins nodes e and e+1, so there are n - 1 elements of unstretched length l_u = L/(n-1).
Arrays ``nodes`` and ``node_vel`` hold all n nodes (rows 0 and n-1 are the anchor and the vehicle).

Axial law (eqs 8-10), with strain eps = (l_s - l_u)/l_u and elongation rate l_s_dot:
    force along the element = EA eps + d l_s_dot     while the element is stretched (eps > 0),
                            = 0                      while it is slack (eps <= 0).
A cable cannot push: eq 8 taken literally would, so this is a deliberate departure; the literal
law is kept behind ``tension_only = False``. The damper is switched off on slack elements too
(a slack cable carries no internal stress); while a stretched element shortens fast the sum may
briefly be negative, as in the Kelvin-Voigt elements of MoorDyn.
"""

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .params import (
    FASTMATH,
    P_DAMPING,
    P_EA,
    P_GRAVITY,
    P_LINEAR_DENSITY,
    P_RHO,
    P_TENSION_ONLY,
    P_TETHER_CD,
    P_TETHER_DIAM,
    P_TETHER_LENGTH,
    S_NODES,
    S_POS,
    S_VEL,
)

# Below this length (m) an element has no direction; it is then slack and feels normal drag only.
MIN_LENGTH = 1e-9

# The tether's derived constants for n nodes, computed here only (``tether_constants``).
TetherConstants = namedtuple("TetherConstants", (
    "l_u",  # m, unstretched element length L / (n - 1)
    "ea",  # N, E A (eq 8)
    "damping",  # kg/s, d (eq 10)
    "tension_only",  # slack elements carry no force (see the module docstring)
    "drag_k",  # kg/m, 1/2 rho C_d d_c l_u of eqs 11-13 per element
    "half_weight",  # N, half an element's weight, 1/2 lambda l_u g (to each of its ends, eq 16)
    "node_mass",  # kg, an interior node's mass lambda L / (n - 1) (eqs 14-15)
))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def tether_constants_at(n_nodes, p, length):
    """The ``TetherConstants`` of a tether of ``n_nodes`` nodes and unstretched length ``length`` (m;
    a winch's paid-out length, ``physics.winch``) with the parameter vector p."""
    l_u = length / (n_nodes - 1)
    return TetherConstants(l_u, p[P_EA], p[P_DAMPING], p[P_TENSION_ONLY] != 0.0,
                           0.5 * p[P_RHO] * p[P_TETHER_CD] * p[P_TETHER_DIAM] * l_u,
                           0.5 * p[P_LINEAR_DENSITY] * l_u * p[P_GRAVITY],
                           p[P_LINEAR_DENSITY] * length / (n_nodes - 1))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def tether_constants(n_nodes, p):
    """The ``TetherConstants`` of a tether of ``n_nodes`` nodes and the parameter vector p (its length L)."""
    return tether_constants_at(n_nodes, p, p[P_TETHER_LENGTH])


@njit(cache=True, fastmath=FASTMATH)
def tether_arrays(state, n):
    """All n node positions and velocities of a state vector (anchor row 0 at rest at O, vehicle row n-1)."""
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


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def loading_normal(c, s):
    """f_p(theta) of Buckham / Driscoll-Nahon from cos(theta), sin(theta); f_p(0)=0, f_p(pi/2)=1."""
    return 0.5 - 0.1 * c + 0.1 * s - 0.4 * (c * c - s * s) - 0.011 * (2.0 * s * c)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def loading_tangential(theta):
    """f_q(theta), theta in [0, pi/2]; f_q(0) = 0.0201, f_q(pi/2) ~ 0."""
    t = theta
    return 0.01 * (2.008 + t * (-0.3858 + t * (1.9159 + t * (-4.1615 + t * (3.5064 - 1.1873 * t)))))


@njit(cache=True, fastmath=FASTMATH)
def element_geometry(nodes, node_vel):
    """Per element: unit axis t (n-1, 3), stretched length l_s (n-1,), elongation rate (n-1,)."""
    ne = nodes.shape[0] - 1
    axis = np.zeros((ne, 3))
    length = np.empty(ne)
    rate = np.zeros(ne)
    for e in range(ne):
        d0 = nodes[e + 1, 0] - nodes[e, 0]
        d1 = nodes[e + 1, 1] - nodes[e, 1]
        d2 = nodes[e + 1, 2] - nodes[e, 2]
        l = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        length[e] = l
        if l > MIN_LENGTH:
            axis[e, 0] = d0 / l
            axis[e, 1] = d1 / l
            axis[e, 2] = d2 / l
            rate[e] = (
                axis[e, 0] * (node_vel[e + 1, 0] - node_vel[e, 0])
                + axis[e, 1] * (node_vel[e + 1, 1] - node_vel[e, 1])
                + axis[e, 2] * (node_vel[e + 1, 2] - node_vel[e, 2])
            )
    return axis, length, rate


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def axial_force(length, rate, l_u, ea, d, tension_only):
    """Eqs 8-10 for one element: EA eps + d l_dot (N, positive pulls its ends together); 0 when slack."""
    strain = (length - l_u) / l_u
    if tension_only and strain <= 0.0:
        return 0.0
    return ea * strain + d * rate


@njit(cache=True, fastmath=FASTMATH)
def tether_tension(length, rate, p):
    """``axial_force`` of every element (N)."""
    ne = length.shape[0]
    tc = tether_constants(ne + 1, p)
    out = np.empty(ne)
    for e in range(ne):
        out[e] = axial_force(length[e], rate[e], tc.l_u, tc.ea, tc.damping, tc.tension_only)
    return out


# Cephes atan (S. Moshier): a rational approximation on [0, 0.66] after one range reduction, about
# 2 ulp. It is here because the batched step runs the drag over lanes of environments: numba can
# vectorise a libm call only through Intel SVML, which llvmlite's wheels do not carry, and one
# scalar atan2 per element would stop the whole element loop from being vectorised.
_ATAN_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
           -1.228866684490136173410e2, -6.485021904942025371773e1)
_ATAN_Q = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
           4.853903996359136964868e2, 1.945506571482613964425e2)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def atan2_nonneg(y, x):
    """atan2(y, x) for y, x >= 0 (rad, in [0, pi/2]; 0 at the origin), branch-free so that it vectorises."""
    small = min(x, y)
    big = max(x, y)
    r = small / big if big > 0.0 else 0.0  # in [0, 1]
    reduce = r > 0.66
    u = (r - 1.0) / (r + 1.0) if reduce else r  # atan(r) = pi/4 + atan(u)
    z = u * u
    num = (((_ATAN_P[0] * z + _ATAN_P[1]) * z + _ATAN_P[2]) * z + _ATAN_P[3]) * z + _ATAN_P[4]
    den = ((((z + _ATAN_Q[0]) * z + _ATAN_Q[1]) * z + _ATAN_Q[2]) * z + _ATAN_Q[3]) * z + _ATAN_Q[4]
    a = u + u * (z * num / den)
    if reduce:
        a += 0.25 * math.pi
    return 0.5 * math.pi - a if y > x else a


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def drag_on_element(u0, u1, u2, t0, t1, t2, k):
    """Eqs 11-13 for one element: drag (N, world) from the air velocity u relative to its midpoint.

    ``t`` is the unit axis (zero for a zero-length element), ``k = 1/2 rho C_d d_c l_u``;
    theta = angle between the axis and u, in [0, pi/2]. Normal part k f_p(theta) |u|^2 along u's
    component normal to the axis; tangential part k f_q(theta) |u|^2 along the axis, signed like u's.
    """
    speed2 = u0 * u0 + u1 * u1 + u2 * u2
    if speed2 < 1e-24:
        return 0.0, 0.0, 0.0
    speed = math.sqrt(speed2)
    ua = u0 * t0 + u1 * t1 + u2 * t2
    n0 = u0 - ua * t0
    n1 = u1 - ua * t1
    n2 = u2 - ua * t2
    un = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    theta = atan2_nonneg(un, abs(ua))
    kn = 0.0
    if un > 1e-12:
        kn = k * speed2 * loading_normal(abs(ua) / speed, un / speed) / un
    kt = k * speed2 * loading_tangential(theta) * (1.0 if ua >= 0.0 else -1.0)
    return kn * n0 + kt * t0, kn * n1 + kt * t1, kn * n2 + kt * t2


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def element_axial(d0, d1, d2, w0, w1, w2, l_u, ea, d, tension_only):
    """Eqs 8-10 for one element from its span d = x_b - x_a and its end velocity difference
    w = v_b - v_a: (unit axis t (3), stretched length, elongation rate, axial force)."""
    ls = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    # one reciprocal, no branch on the axis: written as x / ls, the batched kernels' vectorised
    # loops and their scalar remainders round the axis differently (a test caught it)
    inv = 1.0 / ls if ls > MIN_LENGTH else 0.0
    t0, t1, t2 = d0 * inv, d1 * inv, d2 * inv
    lr = t0 * w0 + t1 * w1 + t2 * w2
    return t0, t1, t2, ls, lr, axial_force(ls, lr, l_u, ea, d, tension_only)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def element_end_forces(t0, t1, t2, T, u0, u1, u2, kd, half_weight):
    """Eqs 11-13 and 16 for one element of unit axis t and axial force T, with the air velocity u
    relative to its midpoint: (force on node a (3), force on node b (3)). Eq 16: +T t on node a,
    -T t on node b, half of the drag and of the weight to each end."""
    D0, D1, D2 = drag_on_element(u0, u1, u2, t0, t1, t2, kd)
    return (T * t0 + 0.5 * D0, T * t1 + 0.5 * D1, T * t2 + 0.5 * D2 - half_weight,
            -T * t0 + 0.5 * D0, -T * t1 + 0.5 * D1, -T * t2 + 0.5 * D2 - half_weight)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def element_jacobian9(active, l, t0, t1, t2, w0, w1, w2, lr, tension, l_u, ea, d):
    """Exact Jacobian blocks of the axial force (eqs 8-10) of one element on its far node, as row-major
    9-tuples (Kx, Kv): length l, unit axis t, relative end velocity w = v_b - v_a, elongation rate lr,
    axial force ``tension``; zero when inactive (slack).

    With F_b = -g t, g = EA (l - l_u)/l_u + d l_dot:
      Kx = dF_b/dx_b = -t (EA/l_u t + d (I - t t^T) w / l)^T - g (I - t t^T)/l
      Kv = dF_b/dv_b = -d t t^T
    The near node's diagonal gets the same blocks and both off-diagonal positions get minus them.
    """
    if not active or l <= MIN_LENGTH:
        z = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        return z, z
    # (I - t t^T) v_rel / l: how the elongation rate turns with the axis
    g0 = (w0 - lr * t0) / l
    g1 = (w1 - lr * t1) / l
    g2 = (w2 - lr * t2) / l
    s = ea / l_u
    r0, r1, r2 = s * t0 + d * g0, s * t1 + d * g1, s * t2 + d * g2
    geo = tension / l
    kx = (-t0 * r0 - geo * (1.0 - t0 * t0), -t0 * r1 + geo * t0 * t1, -t0 * r2 + geo * t0 * t2,
          -t1 * r0 + geo * t1 * t0, -t1 * r1 - geo * (1.0 - t1 * t1), -t1 * r2 + geo * t1 * t2,
          -t2 * r0 + geo * t2 * t0, -t2 * r1 + geo * t2 * t1, -t2 * r2 - geo * (1.0 - t2 * t2))
    kv = (-d * t0 * t0, -d * t0 * t1, -d * t0 * t2,
          -d * t1 * t0, -d * t1 * t1, -d * t1 * t2,
          -d * t2 * t0, -d * t2 * t1, -d * t2 * t2)
    return kx, kv
