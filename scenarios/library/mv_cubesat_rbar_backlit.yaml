description: R-bar approach from 8 m to 1 m to a CubeSat, Sun behind it (phase 140 deg, 20 deg elevation)
seed: 18
frame_rate_hz: 2
duration_s: 90
target: {mockup: cubesat}
trajectory: {kind: approach, axis: rbar, aim: centre, range_start_m: 8, range_end_m: 1, profile: geometric}
attitude: {mode: lvlh_hold, initial_rpy_deg: [0, 15, 40]}
lighting: {sun_phase_deg: 140, sun_elevation_deg: 20, earth_albedo: 0.35, earth_phase_deg: 50}
rig: {width_px: 1024, height_px: 768, hfov_deg: 30, baseline_m: 0.2}
render: {spp: 16}
