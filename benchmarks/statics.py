"""The lumped tether at rest against the continuous elastic catenary (``tmav_gym.reference.catenary``).

    python -m benchmarks.statics

Vehicle held at [2, 0, 9.5] m, no wind, no ground: for each node count, the largest distance of a
node from the continuous curve, the error of the end tension, and the log-log slope of the
deviation against the element count (about -2: discretisation, 1/n^2). Then the largest unbalanced
node force of ``static_tether`` over a grid of tops (``grid_tops``: vertical, up to 1 cm aside,
far aside; slack and taut), ground on and off.
"""

from __future__ import annotations

import numpy as np

from tmav_gym import sim
from tmav_gym.config import SimConfig
from tmav_gym.physics import params as P
from tmav_gym.physics.statics import static_residual, static_tether
from tmav_gym.reference.catenary import elastic_catenary
from tmav_gym.reference.static_tops import GRID_NODES, grid_tops

TOP = np.array([2.0, 0.0, 9.5])
NO_WIND = np.zeros(9)
NO_GUSTS = np.zeros((0, 3))

def grid_worst_residual() -> tuple[float, bool, int, tuple[float, float, float]]:
    """(largest unbalanced node force (N), ground, n_nodes, top) of ``static_tether`` over the grid."""
    worst = (0.0, True, 0, (0.0, 0.0, 0.0))
    for ground in (True, False):
        for n in GRID_NODES:
            p = SimConfig().replace(tether={"n_nodes": n, "ground": ground}).params_array()
            L, ea = p[P.P_TETHER_LENGTH], p[P.P_EA]
            w = p[P.P_LINEAR_DENSITY] * (L / (n - 1)) * p[P.P_GRAVITY]  # in static_tether's order of operations
            for top in grid_tops(n, L, w, ea):
                t = np.array(top)
                r = static_residual(static_tether(t, p, n), t, L, w, ea, ground)
                worst = max(worst, (r, ground, n, top))
    return worst


def main() -> int:
    base = SimConfig().replace(tether={"ground": False})
    t = base.tether
    cat = elastic_catenary(tuple(TOP), t.length, t.linear_density * base.vehicle.gravity, t.axial_stiffness)
    print(f"continuous elastic catenary through O and {TOP.tolist()}: top tension {cat['tension_top']:.4f} N")
    print(f"{'nodes':>6}{'elements':>10}{'max node deviation (mm)':>25}{'end tension error (%)':>23}")
    elements, devs = [], []
    for n in (9, 17, 33, 41, 65, 129):
        cfg = base.replace(tether={"n_nodes": n})
        p = cfg.params_array()
        y = sim.initial_state(TOP, params=p, n_nodes=n)
        force, _, _, nodes = sim.tether_readout(y, 0.0, p, NO_WIND, NO_GUSTS, n)
        dev = float(np.max(cat.distance_to_curve(np.asarray(nodes)[1:-1])))
        err = 100.0 * (np.linalg.norm(force) / cat["tension_top"] - 1.0)
        elements.append(n - 1)
        devs.append(dev)
        print(f"{n:>6}{n - 1:>10}{1e3 * dev:>25.2f}{err:>23.3f}")
    slope = np.polyfit(np.log(elements), np.log(devs), 1)[0]
    print(f"log-log slope of the deviation against the element count: {slope:.2f}")
    r, ground, n, top = grid_worst_residual()
    print(f"static_tether over the grid of tops: worst unbalanced node force {r:.3g} N "
          f"({n} nodes, ground {'on' if ground else 'off'}, top {list(top)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
