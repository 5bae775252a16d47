"""The manipulator model: constant-curvature robots, kinematics (eqs. 14-19), rotations, targets, paths."""
