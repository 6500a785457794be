description: Final approach from 2 m to 0.2 m along the grapple fixture axis, camera light on
seed: 2
frame_rate_hz: 10
duration_s: 30
target: {mockup: radarsat}
trajectory: {kind: approach, axis: interface, aim: interface, range_start_m: 2.0, range_end_m: 0.2, profile: geometric}
attitude: {mode: lvlh_hold}
lighting:
  sun_phase_deg: 50
  sun_elevation_deg: 30
  camera_light: {intensity_w_sr: 1.5, cutoff_deg: 35}
rig: {width_px: 1024, height_px: 768, hfov_deg: 40, baseline_m: 0.1}
render: {spp: 16}
