"""The tether at rest against the continuous elastic catenary (``tmav_gym.reference.catenary``, written from the
textbook equations, sharing no code with the simulator).

Case: no wind, the vehicle held at [2, 0, 9.5] m (the 10 m tether sags), no ground.

* ``physics.statics.static_tether``: with 40 elements (41 nodes) every node within 1 cm of the catenary and the
  force at the vehicle within 1 % of the catenary's top tension; the largest deviation shrinks as
  1/n^2 with the element count (a lumped chain is not the continuous cable: with 9 nodes it sits
  about 8 cm off, which is discretisation, not error).
* Dynamics: from a perturbed shape, the simulator's own time stepping settles to the same shape.
  The vehicle is held by making it very heavy (1e9 kg, hovering on exactly its weight), so that
  the tether's pull (~3 N) moves it by micrometres. A hanging chain's swinging modes are damped only
  by the (quadratic) air drag, which takes minutes in air; the settling runs in a dense fluid
  (rho = 100 kg/m^3) instead -- drag vanishes at rest, so the static shape is the same.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmav_gym import sim
from tmav_gym.physics import statics
from tmav_gym.physics.statics import static_tether
from tmav_gym.config import SimConfig
from tmav_gym.physics import params as P
from tmav_gym.scenarios import kernel_settings

from tmav_gym.reference.catenary import elastic_catenary
from tmav_gym.reference.static_tops import GRID_NODES, grid_tops

TOP = np.array([2.0, 0.0, 9.5])
L = 10.0
W = 0.028 * 9.796  # N/m, Table 2 lambda g
EA = 2e9 * math.pi * 0.005**2  # N, Table 2
NO_WIND = np.zeros(P.N_WIND)
NO_GUSTS = np.zeros((0, 3))


@pytest.fixture(scope="module")
def cat():
    return elastic_catenary(tuple(TOP), L, W, EA)


def config(n_nodes: int, **vehicle) -> SimConfig:
    return SimConfig().replace(tether={"n_nodes": int(n_nodes), "ground": False}, attitude={"mode": "ideal"},
                               vehicle=vehicle)


def static_nodes(n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """(all n nodes (n, 3), force of the tether on the vehicle (3,)) of the static lumped chain."""
    cfg = config(n_nodes)
    p = cfg.params_array()
    y = sim.initial_state(TOP, params=p, n_nodes=n_nodes)
    interior = y[P.S_NODES:P.S_NODES + 3 * (n_nodes - 2)].reshape(-1, 3)
    np.testing.assert_allclose(interior, static_tether(TOP, p, n_nodes), atol=1e-14)
    force, _, _, nodes = sim.tether_readout(y, 0.0, p, NO_WIND, NO_GUSTS, n_nodes)
    return np.asarray(nodes), np.asarray(force)


def test_catenary_case_is_off_the_ground(cat):
    assert not cat["dips_below_ground"]
    assert cat["tension_top"] == pytest.approx(2.768, abs=1e-3)  # PHYSICS-NOTES.md


def test_static_chain_41_nodes_on_the_catenary(cat):
    nodes, force = static_nodes(41)
    np.testing.assert_allclose(nodes[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(nodes[-1], TOP, atol=1e-12)
    dist = cat.distance_to_curve(nodes)
    assert dist.max() < 0.01
    # also node by node along the unstretched arc length
    along = np.linalg.norm(nodes - cat.point_at(np.linspace(0.0, L, 41)), axis=1)
    assert along.max() < 0.01
    assert np.all(np.abs(nodes[:, 1]) < 1e-12)  # in the vertical plane through the ends
    # the force on the vehicle is the cable's top tension, pulling along the cable's end tangent
    assert np.linalg.norm(force) == pytest.approx(cat["tension_top"], rel=0.01)
    e_h = cat["e_h"]
    expected = -(cat["H"] * e_h + cat["V_top"] * np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(force, expected, atol=0.01 * cat["tension_top"])


def test_deviation_falls_as_one_over_n_squared(cat):
    counts = np.array([9, 17, 33, 65])
    dev = np.array([cat.distance_to_curve(static_nodes(n)[0]).max() for n in counts])
    tension_err = np.array([abs(np.linalg.norm(static_nodes(n)[1]) / cat["tension_top"] - 1.0) for n in counts])
    assert np.all(np.diff(dev) < 0) and np.all(np.diff(tension_err) < 0)
    slope = np.polyfit(np.log(counts - 1), np.log(dev), 1)[0]
    assert -2.5 < slope < -1.5
    # 9 nodes sit several centimetres off: discretisation (see the dynamic test below)
    assert 0.03 < dev[0] < 0.15
    assert dev[-1] < 0.002


def hold_and_settle(y: np.ndarray, n_nodes: int, seconds: float, integrator: int, rho: float = 100.0):
    """Advance with the vehicle held (very heavy, hovering on its weight) in still air of density rho."""
    cfg = config(n_nodes, mass=1e9, air_density=rho).replace(controller={"f_max": 1e12})
    p, c = cfg.params_array(), cfg.controller_array()
    h, _, last = kernel_settings(cfg)
    cmd = np.array([0.0, 0.0, 1e9 * 9.796])
    steps = int(round(seconds / h))
    y = sim.advance(y, cmd, 0.0, h, steps, p, c, NO_WIND, NO_GUSTS, n_nodes, integrator, last)
    return y, p


def perturbed(n_nodes: int) -> np.ndarray:
    """The static shape swung 25 degrees out of its plane about the anchor-top chord (no element
    stretched by that) and given a sideways and in-plane velocity."""
    p = config(n_nodes).params_array()
    y = sim.initial_state(TOP, params=p, n_nodes=n_nodes)
    nf = n_nodes - 2
    x = y[P.S_NODES:P.S_NODES + 3 * nf].reshape(nf, 3)
    k = TOP / np.linalg.norm(TOP)
    a = math.radians(25.0)
    x_rot = (x * math.cos(a) + np.cross(k, x) * math.sin(a) + np.outer(x @ k, k) * (1 - math.cos(a)))
    s = np.linspace(0.0, 1.0, n_nodes)[1:-1, None]
    v = np.sin(math.pi * s) * [0.3, 0.5, -0.2] + np.sin(2 * math.pi * s) * [0.2, -0.3, 0.2]
    y[P.S_NODES:P.S_NODES + 3 * nf] = x_rot.ravel()
    y[P.S_NODES + 3 * nf:P.S_NODES + 6 * nf] = v.ravel()
    return y


@pytest.mark.parametrize("integrator", [sim.INTEGRATOR_FIXED, sim.INTEGRATOR_ACCURATE])
def test_dynamic_settle_41_nodes_converges_to_the_catenary(cat, integrator):
    n = 41
    y0 = perturbed(n)
    nf = n - 2
    start = np.vstack([[0.0, 0.0, 0.0], y0[P.S_NODES:P.S_NODES + 3 * nf].reshape(nf, 3), TOP])
    assert cat.distance_to_curve(start).max() > 0.25  # really perturbed
    y, p = hold_and_settle(y0, n, 60.0, integrator)
    assert np.all(np.isfinite(y))
    top = y[P.S_POS:P.S_POS + 3]
    assert np.linalg.norm(top - TOP) < 1e-4  # held
    force, _, _, nodes = sim.tether_readout(y, 0.0, p, NO_WIND, NO_GUSTS, n)
    assert cat.distance_to_curve(nodes).max() < 0.01
    ref = np.vstack([[0.0, 0.0, 0.0], static_tether(top, p, n), top])
    assert np.linalg.norm(nodes - ref, axis=1).max() < 0.003
    assert np.linalg.norm(force) == pytest.approx(cat["tension_top"], rel=0.01)
    speed = np.abs(y[P.S_NODES + 3 * nf:P.S_NODES + 6 * nf]).max()
    assert speed < 0.01


def test_dynamic_settle_9_nodes_matches_the_lumped_statics_not_the_catenary(cat):
    """The 9-node chain settles onto its own static shape, several cm off the continuous cable."""
    n = 9
    y, p = hold_and_settle(perturbed(n), n, 60.0, sim.INTEGRATOR_FIXED)
    top = y[P.S_POS:P.S_POS + 3]
    _, _, _, nodes = sim.tether_readout(y, 0.0, p, NO_WIND, NO_GUSTS, n)
    ref = np.vstack([[0.0, 0.0, 0.0], static_tether(top, p, n), top])
    assert np.linalg.norm(nodes - ref, axis=1).max() < 0.003
    assert cat.distance_to_curve(nodes).max() > 0.03


def test_tether_energy_never_grows_with_the_vehicle_held():
    """Paper's air, vehicle held, still air: the tether's mechanical energy (kinetic + gravity +
    elastic) can only fall (axial damper, drag). Checked step by step for the accurate mode."""
    n = 17
    nf = n - 2
    y = perturbed(n)
    cfg = config(n, mass=1e9).replace(controller={"f_max": 1e12}, sim={"integrator": "accurate"})
    p, c = cfg.params_array(), cfg.controller_array()
    h, code, last = kernel_settings(cfg)
    m_node = 0.028 * L / (n - 1)
    l_u = L / (n - 1)

    def energy(y):
        x = y[P.S_NODES:P.S_NODES + 3 * nf].reshape(nf, 3)
        v = y[P.S_NODES + 3 * nf:P.S_NODES + 6 * nf]
        pts = np.vstack([[0.0, 0.0, 0.0], x, y[P.S_POS:P.S_POS + 3]])
        stretch = np.maximum(np.linalg.norm(np.diff(pts, axis=0), axis=1) - l_u, 0.0)
        return 0.5 * m_node * v @ v + m_node * 9.796 * x[:, 2].sum() + 0.5 * EA / l_u * (stretch @ stretch)

    cmd = np.array([0.0, 0.0, 1e9 * 9.796])
    e_static = energy(sim.initial_state(TOP, params=p, n_nodes=n))
    e = [energy(y)]
    for k in range(3000):
        y = sim.advance(y, cmd, k * h, h, 1, p, c, NO_WIND, NO_GUSTS, n, code, last)
        e.append(energy(y))
    e = np.array(e)
    # the held vehicle still sinks by ~1e-9 m per step under the tether's pull: allow that much work
    assert np.diff(e).max() < 1e-6
    assert e[-1] - e_static < 0.5 * (e[0] - e_static)  # and it does fall


# ---- static_chain is an equilibrium wherever the tether can hang -------------------------------


def equilibrium_residual(top, n_nodes: int) -> tuple[float, float]:
    """(largest net force on an interior node (N), largest strain) of ``physics.statics.static_tether``'s shape,
    with Hooke's law on stretched elements (eq 8), no force on slack ones, and the nodes' weight."""
    p = config(n_nodes).params_array()
    x = static_tether(np.asarray(top, float), p, n_nodes)
    if not np.all(np.isfinite(x)):
        return math.inf, math.inf
    pts = np.vstack([[0.0, 0.0, 0.0], x, top])
    d = np.diff(pts, axis=0)
    length = np.linalg.norm(d, axis=1)
    l_u = L / (n_nodes - 1)
    tension = np.where(length > l_u, EA * (length - l_u) / l_u, 0.0)
    axis = d / length[:, None]
    net = tension[1:, None] * axis[1:] - tension[:-1, None] * axis[:-1]
    net[:, 2] -= 0.028 * l_u * 9.796
    return float(np.abs(net).max()), float((length / l_u - 1.0).max())


# A hanging tether carries at most its own weight (2.74 N): strain below 2e-5.
MAX_STRAIN = 1e-4
MAX_RESIDUAL = 1e-4  # N


@pytest.mark.parametrize("n_nodes", [9, 17, 41])
@pytest.mark.parametrize("top", [(2.0, 0.0, 9.5), (3.0, 1.0, 5.0), (5.0, 0.0, 0.0), (7.0, -2.0, 5.0),
                                 (0.0, 4.0, 8.0), (9.0, 0.0, 2.0)])
def test_static_chain_is_an_equilibrium(top, n_nodes):
    res, strain = equilibrium_residual(np.array(top), n_nodes)
    assert res < MAX_RESIDUAL and strain < MAX_STRAIN


# Slack tops over a small horizontal span: no fully stretched catenary exists there; the tether
# hangs in strands joined by a slack element (``hanging_strands``), or the stretched chain needs
# another Newton start. These once gave NaN or over-stretched shapes.
@pytest.mark.parametrize("top, n_nodes", [
    ((0.3, 0.0, 2.0), 9),
    ((0.3, 0.0, 0.0), 9),
    ((0.3, 0.0, 8.0), 9),
    ((0.3, 0.0, 9.0), 9),
    ((1.0, 0.0, 2.0), 9),
    ((0.05, 0.0, 9.0), 41),
    ((0.1, 0.0, 9.9), 41),
    ((0.0, 0.0, 9.0), 41),
])
def test_static_chain_slack_small_span(top, n_nodes):
    res, strain = equilibrium_residual(np.array(top), n_nodes)
    assert res < MAX_RESIDUAL and strain < MAX_STRAIN


def test_initial_state_above_the_anchor_is_finite():
    cfg = SimConfig().replace(tether={"n_nodes": 41})
    y = sim.initial_state(np.array([0.0, 0.0, 9.0]), params=cfg.params_array(), n_nodes=41)
    assert np.all(np.isfinite(y))


@pytest.mark.parametrize("ground", [True, False])
def test_a_hanging_equilibrium_off_the_ground_leaves_no_stretched_one(ground):
    """``static_tether`` returns a hanging shape (a slack element, no node on the ground) without the
    fully stretched chain's Newton restarts; that is only right if the restarts cannot find an
    equilibrium there too. Checked on starts around the hover target, where resets need it."""
    n_nodes = 9
    p = SimConfig().replace(tether={"n_nodes": n_nodes, "ground": ground}).params_array()
    ne = n_nodes - 1
    w = 0.028 * (L / ne) * 9.796  # N, a node's weight, in static_tether's order of operations
    rng = np.random.default_rng(3)
    tops = np.array([0.0, 0.0, 10.0]) + rng.uniform(-1.0, 1.0, (300, 3)) * [1.0, 1.0, 1.5]
    tops[:100, :2] *= 0.05  # near vertical
    shortcut = 0
    for top in tops:
        chord = np.linalg.norm(top)
        top = top * min(1.0, L / chord)
        converged, _ = statics.catenary_chain(top, L, w, EA, ne, False)
        hang = statics.drape_nodes(top, L, w, EA, ne) if ground else statics.hanging_strands(top, L, w, EA, ne)
        if converged or hang is None or (ground and hang[:, 2].min() <= 0.0):
            continue
        if statics.static_residual(hang, top, L, w, EA, ground) >= statics.RESIDUAL_TOL:
            continue
        shortcut += 1
        _, full = statics.catenary_chain(top, L, w, EA, ne, True)
        if ground:
            full[:, 2] = np.maximum(full[:, 2], 0.0)
        assert statics.static_residual(full, top, L, w, EA, ground) >= statics.RESIDUAL_TOL, top
        np.testing.assert_array_equal(static_tether(top, p, n_nodes), hang)
    assert shortcut > 50


# ---- an equilibrium at every top, near vertical included -----------------------------------------


@pytest.mark.parametrize("ground", [True, False])
@pytest.mark.parametrize("n_nodes", GRID_NODES)
def test_static_tether_is_an_equilibrium_on_a_grid_of_tops(n_nodes, ground):
    """Once, within 1 cm of the anchor's vertical the chain was solved for a top 1 cm aside:
    3.8 N unbalanced at [0, 0, 10.0012] (9 nodes), 24.7 N at [0, 0, 10.2]."""
    p = SimConfig().replace(tether={"n_nodes": n_nodes, "ground": ground}).params_array()
    l_u = p[P.P_TETHER_LENGTH] / (n_nodes - 1)
    w = p[P.P_LINEAR_DENSITY] * l_u * p[P.P_GRAVITY]  # N, in static_tether's order of operations
    bad = []
    for top in grid_tops(n_nodes, p[P.P_TETHER_LENGTH], w, p[P.P_EA]):
        top = np.array(top)
        x = static_tether(top, p, n_nodes)
        r = statics.static_residual(x, top, p[P.P_TETHER_LENGTH], w, p[P.P_EA], ground)
        if not r < 1e-6:
            bad.append((top.tolist(), r))
    assert not bad, bad


def _following_velocities_reference(interior, top, top_velocity, l_u, node_mass, damping, follow_time, ground):
    """``following_velocities`` as plain numpy loops (its matrix is now built compiled)."""
    nodes = np.vstack([np.zeros(3), np.asarray(interior, dtype=np.float64).reshape(-1, 3), top])
    ne = nodes.shape[0] - 1
    nf = ne - 1
    u = np.zeros((nf, 3))
    free = nodes[1:-1, 2] > 0.0 if ground else np.ones(nf, dtype=bool)
    n_free = int(free.sum())
    if n_free == 0:
        return u
    col = np.cumsum(free) - 1
    d = np.diff(nodes, axis=0)
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    A = np.zeros((ne + 3 * n_free, 3 * n_free))
    b = np.zeros(ne + 3 * n_free)
    for e in np.flatnonzero(length > l_u):
        t = math.sqrt(damping) * d[e] / length[e]
        if e >= 1 and free[e - 1]:
            A[e, 3 * col[e - 1]:3 * col[e - 1] + 3] -= t
        if e < nf and free[e]:
            A[e, 3 * col[e]:3 * col[e] + 3] += t
        if e == ne - 1:
            b[e] = -t @ top_velocity
    A[ne:, :] = math.sqrt(node_mass / follow_time) * np.eye(3 * n_free)
    u[free] = np.linalg.lstsq(A, b, rcond=None)[0].reshape(-1, 3)
    return u


@pytest.mark.parametrize("ground", [True, False])
def test_following_velocities_keep_their_bits_over_hanging_taut_grounded_and_vertical_tops(ground):
    """The start states' node velocities: the same bits as the least squares built in numpy, over
    tops that hang, pull taut, lie partly or wholly on the ground and stand right above the anchor."""
    n = 9
    p = SimConfig().replace(tether={"n_nodes": n, "ground": ground}).params_array()
    L = p[P.P_TETHER_LENGTH]
    l_u = L / (n - 1)
    rng = np.random.default_rng(5)
    tops = [rng.uniform([-11, -11, 0.0], [11, 11, 11]) for _ in range(60)]
    tops += [np.array([0.0, 0.0, 10.0]), np.array([0.0, 0.0, 10.0012]), np.array([3.0, 0.0, 0.2]),
             np.array([9.9, 0.0, 0.05]), np.array([0.0, 0.0, 4.0])]
    for top in tops:
        chord = np.linalg.norm(top)
        if chord > 0.999 * L:
            top = top * (0.999 * L / chord)
        interior = static_tether(top, p, n)
        v = rng.normal(0.0, 1.0, 3)
        args = (interior, top, v, l_u, 0.035, 650.0, 1.0, ground)
        got, want = statics.following_velocities(*args), _following_velocities_reference(*args)
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want)), top
