# The CI regression suite: small, low resolution, each entry on 3 scenario seeds. The baseline holds
# 12 runs per entry (baseline_seeds); CI's seed set 0 is their first 3, compared run by run, and
# `gate --seed-set K` draws 3 fresh seeds, ranked against all 12 (results/gate.py).
# floors: absolute requirements that fail the gate whatever the baseline says ({min: x} / {max: x}),
# held by every seed's run, or by the median over seeds with `of: median`.
name: ci
entries:
  medium:
    scenario: medium_approach
    variant: default
    overrides: {frames: 40, rig: {width_px: 640, height_px: 480}, render: {spp: 4}}
    seeds: 3
    baseline_seeds: 12
    floors:
      flipped_frames: {max: 0}
      availability: {min: 0.8, of: median}
      # over 36 fresh-seed runs at this resolution: median 0.83, p25 0.75, p10 0.54; flipped poses give ~0
      "requirement.fraction[10-5 m]": {min: 0.6, of: median}
  short:
    scenario: short_capture
    variant: default
    overrides: {frames: 40, rig: {width_px: 640, height_px: 480}, render: {spp: 4}}
    seeds: 3
    baseline_seeds: 12
    floors:
      flipped_frames: {max: 0}
      availability: {min: 0.85, of: median}
  full:
    scenario: full_approach
    variant: default
    overrides: {frames: 60, rig: {width_px: 640, height_px: 480}, render: {spp: 4}}
    seeds: 3
    baseline_seeds: 12
    floors:
      flipped_frames: {max: 0}
      availability: {min: 0.8, of: median}  # 3 frames per acquisition decide between rival hypotheses
      "requirement.fraction[5-2 m]": {min: 0.8, of: median}
