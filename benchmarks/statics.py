"""The lumped tether at rest against the continuous elastic catenary (benchmarks/catenary.py).

    python -m benchmarks.statics

Vehicle held at [2, 0, 9.5] m, no wind, no ground: for each node count, the largest distance of a
node from the continuous curve, the error of the end tension, and the log-log slope of the
deviation against the element count (about -2: discretisation, 1/n^2).
"""

from __future__ import annotations

import numpy as np

from benchmarks.catenary import elastic_catenary
from tmav_gym import sim
from tmav_gym.config import SimConfig

TOP = np.array([2.0, 0.0, 9.5])
NO_WIND = np.zeros(9)
NO_GUSTS = np.zeros((0, 3))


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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
