"""tmav-gym: a tethered octocopter hovering in wind (physics, the paper's controller, a Gymnasium env)."""

__version__ = "0.1.0"
