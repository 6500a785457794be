# The nightly Monte-Carlo accuracy sweep: three mockups, every approach axis, the Sun from 0 to 170
# deg phase and 0 to 70 deg elevation, and sensor noise (attitude rates are a 3-vector, which paths
# cannot disperse yet). 240 samples per variant.
name: nightly
description: medium and short range over mockups, approach axes, Sun geometry and sensor noise
scenarios: [full_approach]
variants: [default]
overrides: {frames: 60, rig: {width_px: 640, height_px: 480}, render: {spp: 8}}
design: lhs
samples: 240
seed: 2026
dispersions:
  - {path: target.mockup, dist: {kind: choice, values: [radarsat, comms, cubesat]}}
  - {path: trajectory.axis, dist: {kind: choice, values: [vbar, rbar, interface]}}
  - {path: lighting.sun_phase_deg, dist: {kind: uniform, low: 0, high: 170}}
  - {path: lighting.sun_elevation_deg, dist: {kind: uniform, low: 0, high: 70}}
  - {path: sensor.read_noise_e, dist: {kind: truncnormal, mean: 5, std: 3, low: 1, high: 20}}
