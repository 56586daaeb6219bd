"""Floor 2: controllers on top of the physics."""
