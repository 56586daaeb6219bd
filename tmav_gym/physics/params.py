"""Flat layouts shared by the compiled kernels: the parameter vector and the state vector.

numba kernels take plain float64 arrays, so the typed config objects (``tmav_gym.config``) are
packed into one parameter vector whose slots are named here, once. Module-level integers are
compile-time constants inside numba functions.

State vector of one simulation (all SI, world frame ``S_R`` unless noted), ``n`` tether nodes
counted from the anchor (node 0, fixed at O) to the vehicle (node n-1, at the centre of mass),
so ``n - 1`` elements and ``n - 2`` free interior nodes:

    [0:3]    r        vehicle position, m
    [3:6]    r_dot    vehicle velocity, m/s
    [6:10]   q        attitude quaternion, scalar first (w, x, y, z), body -> world
    [10:13]  omega    body angular velocity in S_B, rad/s
    [13:13+3(n-2)]          interior node positions, m
    [13+3(n-2):13+6(n-2)]   interior node velocities, m/s
    [13+6(n-2):13+6(n-2)+2] with a winch only: paid-out unstretched length L (m), its rate (m/s)
"""

from numba import njit

# ---- parameter vector slots -------------------------------------------------------------
P_MASS = 0  # kg, m (Table 1)
P_GRAVITY = 1  # m/s^2, g (Table 1)
P_FRAME_AREA = 2  # m^2, A_o (Table 1)
P_FRAME_CD = 3  # -, C_d of the frame (Table 1)
P_I1 = 4  # kg m^2 (Table 1)
P_I2 = 5
P_I3 = 6
P_ARM = 7  # m, rotor arm length
P_YAW_COEF = 8  # m, rotor reaction torque per unit thrust
P_ROTOR_MIN = 9  # N, per-rotor thrust lower limit
P_ROTOR_MAX = 10  # N, per-rotor thrust upper limit
P_RHO = 11  # kg/m^3, air density
P_TETHER_ON = 12  # 1.0 tethered, 0.0 free flight
P_EA = 13  # N, axial stiffness E*A (eq 8)
P_DAMPING = 14  # kg/s, d (eq 10)
P_LINEAR_DENSITY = 15  # kg/m, lambda (Table 2)
P_TETHER_DIAM = 16  # m, d_c (Table 2)
P_TETHER_CD = 17  # -, C_d of the cable (Table 2)
P_TETHER_LENGTH = 18  # m, L (Table 2)
P_TENSION_ONLY = 19  # 1.0: slack elements carry no force; 0.0: eq 8 literally (pushes)
P_GROUND_ON = 20  # 1.0: nodes and vehicle are kept above z = 0
P_ATT_KR1 = 21  # N m/rad, attitude proportional gains about X_B, Y_B, Z_B
P_ATT_KR2 = 22
P_ATT_KR3 = 23
P_ATT_KW1 = 24  # N m s/rad, attitude rate gains
P_ATT_KW2 = 25
P_ATT_KW3 = 26
P_ATT_IDEAL = 27  # 1.0: Z_B = v at once (the paper's simplification)
P_YAW_CMD = 28  # rad, commanded heading
# the ground winch (``physics.winch``); read only by a winch simulation (its state has the drum rows)
P_WINCH_ON = 29  # 1.0: the state carries the drum rows (paid-out length, its rate)
P_WINCH_SPEED_MAX = 30  # m/s, pay-out / reel-in speed limit
P_WINCH_ACCEL_MAX = 31  # m/s^2, drum acceleration limit of the speed loop
P_WINCH_GAIN = 32  # 1/s, speed loop gain (drum acceleration per m/s of speed error)
P_WINCH_TORQUE_MAX = 33  # N m, motor torque limit
P_DRUM_RADIUS = 34  # m
P_DRUM_INERTIA = 35  # kg m^2, drum + motor about the drum axis
P_LENGTH_MIN = 36  # m, shortest paid-out length
P_LENGTH_MAX = 37  # m, longest paid-out length
N_PARAMS = 38

# ---- wind vector slots (one sinusoid plus a mean; gusts come as a sampled series) -------
W_MEAN_X = 0  # m/s
W_MEAN_Y = 1
W_MEAN_Z = 2
W_AMPLITUDE = 3  # m/s
W_FREQUENCY = 4  # Hz
W_PHASE = 5  # rad
W_DIR_X = 6  # unit horizontal direction of the sinusoid
W_DIR_Y = 7
W_GUST_DT = 8  # s, sample spacing of the gust series (0: no gusts)
N_WIND = 9

# Controller vector slots (packed by ``tmav_gym.config.ControllerParams.to_array``).
C_K1 = 0  # 1/s^2, height proportional gain
C_K2 = 1  # 1/s, height derivative gain
C_K3 = 2  # 1/s^2, horizontal proportional gain
C_K4 = 3  # 1/s, horizontal derivative gain
C_F_MIN = 4  # N
C_F_MAX = 5  # N
C_PHI_MAX = 6  # rad
C_MASS = 7  # kg, the controller's model of m
C_GRAVITY = 8  # m/s^2, the controller's model of g
N_CONTROLLER = 9

# ---- state vector ------------------------------------------------------------------------
S_POS = 0
S_VEL = 3
S_QUAT = 6
S_OMEGA = 10
S_NODES = 13


def state_size(n_nodes: int, winch: bool = False) -> int:
    """Length of the state vector for a tether of ``n_nodes`` nodes (free flight: any n, no nodes used);
    with a winch, two rows more (``drum_row``)."""
    return S_NODES + 6 * (n_nodes - 2) + (N_DRUM if winch else 0)


N_DRUM = 2  # the drum rows of a winch state: D_LENGTH, D_RATE after the tether's
D_LENGTH = 0  # m, paid-out unstretched length L
D_RATE = 1  # m/s, dL/dt (positive: paying out)


@njit(cache=True, forceinline=True)
def drum_row(n_nodes):
    """Index of the first drum row (L) in a winch state of ``n_nodes`` nodes (compiled: the kernels
    read it too)."""
    return S_NODES + 6 * (n_nodes - 2)


@njit(cache=True, forceinline=True)
def has_drum_rows(state, n_nodes):
    """Whether the state vector carries a winch's drum rows."""
    return state.shape[0] > drum_row(n_nodes)


# Fast-math for the kernels: only "no signed zeros". The value-changing flags (reassociation,
# contraction into FMAs, approximate reciprocals and functions) let LLVM round a callee differently
# in each caller it is inlined into, so a kernel compiled in this process and the same kernel loaded
# from numba's cache gave different last bits (``benchmarks/cache_bits.py``); IEEE arithmetic gives
# the same bits however the kernels were compiled, and in whichever lane of whichever block a
# simulation sits (reassociation and FMA contraction arrange a vectorised loop and its scalar
# remainder differently). Never "no NaN / no inf": non-finite states must stay detectable.
FASTMATH = {"nsz"}
