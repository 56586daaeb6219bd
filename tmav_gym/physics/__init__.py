"""Floor 1: pure physics functions over arrays (no Gymnasium, no I/O)."""
