# The CI regression suite: small, low resolution, deterministic (fixed seeds), a few minutes on 2 cores.
# floors: absolute requirements that fail the gate whatever the baseline says ({min: x} / {max: x}).
name: ci
entries:
  medium:
    scenario: medium_approach
    variant: default
    overrides: {frames: 40, rig: {width_px: 640, height_px: 480}, render: {spp: 4}}
    floors:
      flipped_frames: {max: 0}
      availability: {min: 0.8}
      "requirement.fraction[10-5 m]": {min: 0.8}
  short:
    scenario: short_capture
    variant: default
    overrides: {frames: 40, rig: {width_px: 640, height_px: 480}, render: {spp: 4}}
    floors:
      flipped_frames: {max: 0}
      availability: {min: 0.85}
  full:
    scenario: full_approach
    variant: default
    overrides: {frames: 60, rig: {width_px: 640, height_px: 480}, render: {spp: 4}}
    floors:
      flipped_frames: {max: 0}
      availability: {min: 0.85}
      "requirement.fraction[5-2 m]": {min: 0.8}
