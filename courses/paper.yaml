# The test course of the paper's section 4: a 5 deg slope, start at 2 m/s, speed rising to about
# 5 m/s (4.5 m/s measured); gates 12 m apart with 2.6 m offsets, so that the line through the passage
# points (0.7 m inside the turning poles) swings about +-1.3 m: turns of 9-11 m radius.
version: 1
name: paper
seed: 0
slope: {length_m: 120.0, width_m: 30.0, angle_deg: 5.0, cross_angle_deg: 0.0, profile: [],
        bumps: {amplitude_m: 0.0, wavelength_m: 8.0}}
start: {x_m: 5.0, y_m: 0.0, heading_deg: 0.0, speed_mps: 2.0}
gates:
  - {x_m: 17.0, y_m: 2.6, width_m: 4.0, color: red}
  - {x_m: 29.0, y_m: -2.6, width_m: 4.0, color: blue}
  - {x_m: 41.0, y_m: 2.6, width_m: 4.0, color: red}
  - {x_m: 53.0, y_m: -2.6, width_m: 4.0, color: blue}
  - {x_m: 65.0, y_m: 2.6, width_m: 4.0, color: red}
  - {x_m: 77.0, y_m: -2.6, width_m: 4.0, color: blue}
  - {x_m: 89.0, y_m: 2.6, width_m: 4.0, color: red}
obstacles: []
finish_x_m: 105.0
