description: One sequence from 20 m to 0.2 m along the grapple fixture axis, medium to short range
seed: 3
frame_rate_hz: 2
duration_s: 240
target: {mockup: radarsat}
trajectory: {kind: approach, axis: interface, aim: interface, range_start_m: 20, range_end_m: 0.2, profile: geometric}
attitude: {mode: lvlh_hold}
lighting:
  sun_phase_deg: 45
  sun_elevation_deg: 25
  camera_light: {intensity_w_sr: 1.5, cutoff_deg: 35}
rig: {width_px: 1024, height_px: 768, hfov_deg: 40, baseline_m: 0.3}
render: {spp: 16}
