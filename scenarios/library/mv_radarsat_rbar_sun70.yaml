description: R-bar approach from 20 m to 2 m to radarsat, Sun at 70 deg elevation
seed: 14
frame_rate_hz: 2
duration_s: 120
target: {mockup: radarsat}
trajectory: {kind: approach, axis: rbar, aim: centre, range_start_m: 20, range_end_m: 2, profile: geometric}
attitude: {mode: lvlh_hold, initial_rpy_deg: [0, -6, 15]}
lighting: {sun_phase_deg: 20, sun_elevation_deg: 70, earth_albedo: 0.3, earth_phase_deg: 50}
rig: {width_px: 1024, height_px: 768, hfov_deg: 40, baseline_m: 0.4}
render: {spp: 16}
