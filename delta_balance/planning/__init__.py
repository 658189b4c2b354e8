"""Planning: time laws, the planner and sampled trajectories."""
