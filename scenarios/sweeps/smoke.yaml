# A few samples at low resolution: the sweep path end to end in minutes on 2 cores.
name: smoke
description: Sun phase and sensor noise dispersed over a short medium-range approach
scenarios: [medium_approach]
variants: [default]
overrides: {frames: 12, rig: {width_px: 320, height_px: 240}, render: {spp: 4}}
design: lhs
samples: 4
seed: 1
dispersions:
  - {path: lighting.sun_phase_deg, dist: {kind: uniform, low: 10, high: 120}}
  - {path: sensor.read_noise_e, dist: {kind: truncnormal, mean: 5, std: 3, low: 1, high: 15}}
