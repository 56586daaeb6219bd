"""Training, evaluation and shipped PPO policies for the tethered-hover envs (floor 4)."""
