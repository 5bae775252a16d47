# The two case studies of the paper (Table III), with the settings of Sec. IV.
robot: paper
settings:
  dt: 1.0e-3                 # s
  v_lim: 100.0               # mm/s
  w_lim: 1.5707963267948966  # rad/s (pi/2)
  position_tolerance: 0.01   # mm
  orientation_tolerance: 0.01  # rad
  max_iterations: 10000      # 10 s
  damping: 1.0e-6
  twist: saturated
cases:
  - name: "#1"
    title: "Table III #1, the paper's Fig. 5"
    start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]
    target: {configuration: [74.0130, 0.0147, 1.0412, 1.4377, 2.0389, 1.7679]}
  - name: "#2"
    title: "Table III #2, the paper's Fig. 6"
    start: [29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215]
    target: {configuration: [41.8520, -1.0461, 1.5276, -1.3863, 2.0940, -1.5534]}
