description: >-
  V-bar approach from 20 m to 2 m towards the cubesat with the Sun 8 deg beside it behind: the
  solar disc in view, blooming, column smear, a stray-light halo, PSF, fixed-pattern noise and a
  flight camera's lagged histogram metering
seed: 41
frame_rate_hz: 2
duration_s: 120
target: {mockup: cubesat}
trajectory: {kind: approach, axis: vbar, aim: centre, range_start_m: 20, range_end_m: 2, profile: geometric}
attitude: {mode: lvlh_hold, initial_rpy_deg: [0, 0, 20]}
lighting: {sun_phase_deg: 172, sun_elevation_deg: 3, earth_albedo: 0.3, earth_phase_deg: 120, sun_disc: true}
rig: {width_px: 1024, height_px: 768, hfov_deg: 40, baseline_m: 0.4}
sensor:
  auto_metering: histogram
  auto_region: centre
  auto_region_fraction: 0.4
  auto_percentile: 99
  auto_lag_frames: 1
  blooming: true
  smear_transfer_ms: 0.2
  stray_light_fraction: 0.002
  psf_sigma_px: 0.7
  prnu_pct: 0.8
  dsnu_e: 2.0
  dark_current_e_per_s: 20.0
  hot_pixel_fraction: 0.0001
render: {spp: 16}
