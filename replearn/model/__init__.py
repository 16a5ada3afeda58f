"""The robot: URDF loading and checks, Pinocchio's dynamics, constraints, IK, gains from inertia."""
