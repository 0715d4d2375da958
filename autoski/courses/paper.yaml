# The test course of the paper's section 4: a 5 deg slope, start at 2 m/s, speed rising to about
# 4-5 m/s; gates 12 m apart. The first two gates stand 4.4 m off the axis, so the line through the
# passage points (0.7 m inside the turning poles) swings +-3.1 m there: turns down to about 6.6 m radius
# at 2-2.7 m/s, up to 31 deg of edging, where the paper saw the outer ski almost lose contact; the later
# gates (3.4 to 2.6 m off) give gentler turns as the speed grows.
version: 1
name: paper
seed: 0
slope: {length_m: 120.0, width_m: 30.0, angle_deg: 5.0, cross_angle_deg: 0.0, profile: [],
        bumps: {amplitude_m: 0.0, wavelength_m: 8.0}}
start: {x_m: 5.0, y_m: 0.0, heading_deg: 0.0, speed_mps: 2.0}
gates:
  - {x_m: 17.0, y_m: 4.4, width_m: 4.0, color: red}
  - {x_m: 29.0, y_m: -4.4, width_m: 4.0, color: blue}
  - {x_m: 41.0, y_m: 3.4, width_m: 4.0, color: red}
  - {x_m: 53.0, y_m: -3.0, width_m: 4.0, color: blue}
  - {x_m: 65.0, y_m: 2.8, width_m: 4.0, color: red}
  - {x_m: 77.0, y_m: -2.6, width_m: 4.0, color: blue}
  - {x_m: 89.0, y_m: 2.6, width_m: 4.0, color: red}
obstacles: []
finish_x_m: 105.0
