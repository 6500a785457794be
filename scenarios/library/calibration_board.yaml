description: >-
  A checkerboard (calboard mockup) 2 m from a rig with distorting lenses, turning once about an
  axis 40 deg off its normal: twelve views tilted 40 deg every way, for cv2.calibrateCamera
seed: 31
frames: 12
duration_s: 11
target: {mockup: calboard}
trajectory: {kind: hold, range_m: 2.0, axis: vbar}
attitude: {mode: spin, initial_rpy_deg: [0, 0, 40], omega_dps: [19.284, 22.981, 0.0]}
lighting: {sun_phase_deg: 25, sun_elevation_deg: 15}
rig:
  width_px: 1024
  height_px: 768
  hfov_deg: 40
  baseline_m: 0.1
  distortion_left: [-0.2, 0.05, 0.0, 0.0, 0.0]
  distortion_right: [-0.18, 0.04, 0.0, 0.0, 0.0]
sensor: {exposure: auto}
render: {spp: 16}
