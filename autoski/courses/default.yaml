version: 1
name: default
seed: 1
slope:
  length_m: 173.0
  width_m: 40.0
  angle_deg: 6.81
  cross_angle_deg: 0.0
  profile:
  - [0.0, 6.81]
  - [60.5, 5.26]
  - [173.0, 5.38]
  bumps: {amplitude_m: 0.022, wavelength_m: 8.0}
start: {x_m: 5.0, y_m: 0.0, heading_deg: 0.0, speed_mps: 2.0}
gates:
- {x_m: 23.8, y_m: -1.52, width_m: 4.0, color: red}
- {x_m: 40.65, y_m: 1.65, width_m: 4.0, color: blue}
- {x_m: 55.92, y_m: -2.06, width_m: 4.0, color: red}
- {x_m: 71.15, y_m: 1.84, width_m: 4.0, color: blue}
- {x_m: 85.23, y_m: -2.0, width_m: 4.0, color: red}
- {x_m: 100.84, y_m: 1.66, width_m: 4.0, color: blue}
- {x_m: 117.21, y_m: -1.64, width_m: 4.0, color: red}
- {x_m: 132.57, y_m: 1.51, width_m: 4.0, color: blue}
obstacles:
- {x_m: 32.12, y_m: -0.92, radius_m: 0.59, kind: tree}
finish_x_m: 157.5682669408549
