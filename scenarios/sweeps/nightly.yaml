# The nightly Monte-Carlo accuracy sweep: three mockups, every approach axis, the Sun from 0 to 170
# deg phase and 0 to 70 deg elevation, attitude held or tumbling at up to 1 deg/s per body axis, and
# sensor noise. 240 samples per variant (Latin hypercube).
name: nightly
description: medium and short range over mockups, approach axes, Sun geometry, attitude rates and sensor noise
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
  - {path: attitude.mode, dist: {kind: choice, values: [lvlh_hold, tumble]}}
  - {path: "attitude.omega_dps[0]", dist: {kind: uniform, low: -1, high: 1}}
  - {path: "attitude.omega_dps[1]", dist: {kind: uniform, low: -1, high: 1}}
  - {path: "attitude.omega_dps[2]", dist: {kind: uniform, low: -1, high: 1}}
  - {path: sensor.read_noise_e, dist: {kind: truncnormal, mean: 5, std: 3, low: 1, high: 20}}
