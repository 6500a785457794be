description: Approach along radarsat's grapple-fixture axis from 20 m to 2 m, Sun high (55 deg) from the side
seed: 16
frame_rate_hz: 2
duration_s: 120
target: {mockup: radarsat}
trajectory: {kind: approach, axis: interface, aim: interface, range_start_m: 20, range_end_m: 2, profile: geometric}
attitude: {mode: lvlh_hold}
lighting: {sun_phase_deg: 90, sun_elevation_deg: 55, earth_albedo: 0.3, earth_phase_deg: 60}
rig: {width_px: 1024, height_px: 768, hfov_deg: 40, baseline_m: 0.3}
render: {spp: 16}
