description: >-
  R-bar approach from above, 20 m to 2 m, looking nadir at the comms satellite with the lit Earth
  (continents, clouds, the Sun's glint on the sea) filling the background; a flight camera's
  histogram metering over the centre of the frame
seed: 21
frame_rate_hz: 2
duration_s: 120
target: {mockup: comms}
trajectory: {kind: approach, axis: rbar_above, aim: centre, range_start_m: 20, range_end_m: 2, profile: geometric}
attitude: {mode: lvlh_hold, initial_rpy_deg: [0, 0, 15]}
lighting:
  sun_phase_deg: 35
  sun_elevation_deg: 30
  earth_albedo: 0.3
  earth_view: {texture: procedural, texture_seed: 3, clouds_fraction: 0.35}
rig: {width_px: 1024, height_px: 768, hfov_deg: 40, baseline_m: 0.4}
sensor: {auto_metering: histogram, auto_region: centre, auto_region_fraction: 0.5, auto_percentile: 99, auto_lag_frames: 1}
render: {spp: 16}
