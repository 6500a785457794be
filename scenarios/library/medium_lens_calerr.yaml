description: >-
  medium_approach through distorting lenses, with the residual errors of a good calibration in
  the rig the system is given (0.1 % focal length, half a pixel of principal point, 0.1 % of
  baseline, 0.02 deg of relative rotation, 0.005 in k1)
seed: 1
frame_rate_hz: 2
duration_s: 120
target: {mockup: radarsat}
trajectory: {kind: approach, axis: vbar, aim: centre, range_start_m: 20, range_end_m: 2, profile: geometric}
attitude: {mode: lvlh_hold, initial_rpy_deg: [0, 0, 8]}
lighting: {sun_phase_deg: 40, sun_elevation_deg: 25, earth_albedo: 0.3, earth_phase_deg: 60}
rig:
  width_px: 1024
  height_px: 768
  hfov_deg: 40
  baseline_m: 0.4
  distortion_left: [-0.15, 0.03, 0.0, 0.0, 0.0]
  distortion_right: [-0.14, 0.028, 0.0, 0.0, 0.0]
  calibration_error:
    focal_pct: 0.1
    principal_point_px: [0.5, -0.3]
    baseline_pct: 0.1
    right_rotation_deg: [0.01, 0.02, 0.01]
    k1_error: 0.005
render: {spp: 16}
