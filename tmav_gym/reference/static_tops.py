"""The top positions (vehicle-end node, m) at which the lumped tether's static shape is checked:
vertical tops around the height where the hanging chain goes taut, the same heights from 1e-12 m
to 1 cm aside of the anchor's vertical, and tops far aside (slack, draped on the ground, taut).
Shared by the statics test (tests/physics/test_statics.py) and ``python -m benchmarks.statics``."""

from __future__ import annotations

GRID_NODES = (3, 5, 9, 17, 33)
VERTICAL_Z = (0.5, 2.0, 5.0, 9.0, 9.9, 9.99, 10.0 - 1e-5, 10.0, 10.0 + 1e-5, 10.0 + 5e-5, 10.0 + 1e-4, 10.0012,
              10.01, 10.2, 10.5)  # m: hanging/draped below about L + 8.7e-5 m, taut and stretched above
ASIDE = (1e-12, 1e-6, 1e-3, 5e-3, 1e-2 - 1e-9, 1e-2)  # m, horizontal distance from the anchor's vertical
FAR = ((3.0, 0.0, 8.0), (2.0, 1.0, 9.5), (5.0, 0.0, 0.0), (0.3, 0.0, 2.0), (7.0, -2.0, 5.0), (0.05, 0.0, 9.0),
       (-4.0, 3.0, 9.5),  # slack: sagging, hanging, draped on the ground
       (8.0, 0.0, 6.0), (8.0, 0.0, 6.01), (6.0, 0.0, 8.2), (0.0, 10.3, 0.5), (-7.0, 7.0, 1.5))  # taut


def grid_tops(n_nodes: int, L: float, w: float, ea: float) -> list[tuple[float, float, float]]:
    """Vertical tops (m), with heights around L + l_u w ne (ne - 1) / (2 EA), where the vertical chain's
    lowest element goes taut (w: a node's weight, N), the same heights 1e-12 m to 1 cm aside, and tops far aside."""
    ne = n_nodes - 1
    z_taut = L + (L / ne) * w * ne * (ne - 1) / (2.0 * ea)
    zs = VERTICAL_Z + tuple(z_taut + dz for dz in (-1e-9, -1e-10, 0.0, 1e-10, 1e-9, 1e-6))
    tops = [(0.0, 0.0, z) for z in zs]
    tops += [(0.6 * d, -0.8 * d, z) for d in ASIDE for z in zs]
    tops += [(-d, 0.0, z) for d in (1e-3, 1e-2 - 1e-9) for z in zs]
    return tops + list(FAR)
