# Tracking study on the paper's robot: one IK iteration per 1 ms control period.
robot: paper
settings:
  dt: 1.0e-3
  damping: 1.0e-6
strategies:
  - crmrc
  - drm
  - hqp
  - {name: hqp, velocity_limits: scaled, label: hqp-scaled}
  - sns
  - wln
  - radial
paths:
  - name: circle-interior        # a 10 mm circle at 20 mm/s, well inside the limits
    start: [75.0, 0.3, 0.8, 0.4, 1.0, -0.8]
    path: {type: circle, radius: 10, normal: [0, 0, 1], speed: 20, turns: 1}
  - name: circle-theta2-limit    # Table III #2 start: theta2 sits at its limit
    start: [29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215]
    path: {type: circle, radius: 5, normal: [0, 0, 1], speed: 20, turns: 1}
  - name: line-from-theta2-limit # Table III #1 start (theta2 at its limit), 40 mm along world x
    start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]
    path: {type: line, by: [40, 0, 0], speed: 20}
  - name: circle-straight        # starts straight (theta1 = theta2 = 0): the delta columns vanish
    start: [60.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    path: {type: circle, radius: 10, normal: [0, 1, 0], speed: 20, turns: 1}
  - name: roll-in-place          # hold the position, turn the gripper 0.8 rad about world z in 2 s
    start: [75.0, 0.3, 0.8, 0.4, 1.0, -0.8]
    path: {type: line, by: [0, 0, 0.001], speed: 0.0005, rotate: [0, 0, 0.8]}
