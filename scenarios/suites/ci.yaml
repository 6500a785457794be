# The CI regression suite: small, low resolution, deterministic (fixed seeds), a few minutes on 2 cores.
name: ci
entries:
  medium:
    scenario: medium_approach
    variant: default
    overrides: {frames: 40, rig: {width_px: 640, height_px: 480}, render: {spp: 4}}
  short:
    scenario: short_capture
    variant: default
    overrides: {frames: 40, rig: {width_px: 640, height_px: 480}, render: {spp: 4}}
  full:
    scenario: full_approach
    variant: default
    overrides: {frames: 60, rig: {width_px: 640, height_px: 480}, render: {spp: 4}}
