description: V-bar approach from 8 m to 1 m to a 3U CubeSat with deployed wings, Sun at 35 deg elevation
seed: 17
frame_rate_hz: 2
duration_s: 90
target: {mockup: cubesat}
trajectory: {kind: approach, axis: vbar, aim: centre, range_start_m: 8, range_end_m: 1, profile: geometric}
attitude: {mode: lvlh_hold, initial_rpy_deg: [10, 0, 25]}
lighting: {sun_phase_deg: 50, sun_elevation_deg: 35, earth_albedo: 0.3, earth_phase_deg: 60}
rig: {width_px: 1024, height_px: 768, hfov_deg: 30, baseline_m: 0.2}
render: {spp: 16}
