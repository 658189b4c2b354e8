"""The robot itself: its description, kinematics, mass model, dynamics and frame."""
