# A robot of your own, described in YAML, with one IK problem for it (a case file).
# Used by examples/custom_robot_yaml.py; `ckik run examples/custom_robot.yaml` runs the same
# problem, and `ckik fk --robot examples/custom_robot.yaml Q1 ... Q8` prints a pose of this robot.
# Lengths in mm, angles in rad, velocities in mm/s and rad/s.
robot:                         # ckik_qp.Robot.from_mapping; or a preset: `robot: paper`
  name: long_reach
  feed_limits: [0, 200]        # base feed L0
  segments:                    # base to tip: configuration [L0, phi, theta1, delta1, ..., theta3, delta3]
    - {length: 50, theta_limits: [0, 1.5708]}
    - {length: 40, theta_limits: [0, 1.5708]}
    - {length: 30, theta_limits: [0, 2.0944]}
  stems: [10, 10]              # rigid stems between consecutive segments
  gripper: 15
  prismatic_velocity: 50       # velocity limit of L0 (or velocity_limits: [8 values])
  revolute_velocity: 1.0       # velocity limit of every angle
settings:                      # every key optional; the defaults are the paper's Sec. IV
  max_iterations: 10000
  damping: 1.0e-6
strategies: [crmrc, drm, hqp, sns, wln]
cases:
  - name: reach
    start: [60, 0.3, 0.4, -0.5, 0.6, 1.0, 0.8, -1.2]
    # a pose target: tip position and rotation vector (axis times angle); here the pose of the
    # configuration [90, -0.2, 0.9, 0.2, 0.3, 1.5, 1.2, -0.6], rounded to four decimals
    target: {position: [101.2061, -38.3964, 169.8881], axis_angle: [0.0246, 1.8166, 0.2967]}
