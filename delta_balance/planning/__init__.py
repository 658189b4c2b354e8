"""Moves planned for the robot: time laws, the planner and sampled joint trajectories."""
