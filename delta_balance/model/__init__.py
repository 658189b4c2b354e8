"""The robot as the library models it: description, kinematics, point masses, dynamics."""
