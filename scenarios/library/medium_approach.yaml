description: V-bar approach from 20 m to 2 m towards an elongated satellite holding its LVLH attitude
seed: 1
frame_rate_hz: 2
duration_s: 120
target: {mockup: radarsat}
trajectory: {kind: approach, axis: vbar, aim: centre, range_start_m: 20, range_end_m: 2, profile: geometric}
attitude: {mode: lvlh_hold, initial_rpy_deg: [0, 0, 8]}
lighting: {sun_phase_deg: 40, sun_elevation_deg: 25, earth_albedo: 0.3, earth_phase_deg: 60}
rig: {width_px: 1024, height_px: 768, hfov_deg: 40, baseline_m: 0.4}
render: {spp: 16}
