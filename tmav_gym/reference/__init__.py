"""Independent reference solutions the simulator is checked against (tests and benchmarks import
them from here): they share no code with the simulator's kernels and may use scipy."""
