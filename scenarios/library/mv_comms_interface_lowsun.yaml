description: Approach along the comms satellite's grapple-fixture axis from 20 m to 2 m, Sun on the horizon (0 deg elevation)
seed: 13
frame_rate_hz: 2
duration_s: 120
target: {mockup: comms}
trajectory: {kind: approach, axis: interface, aim: centre, range_start_m: 20, range_end_m: 2, profile: geometric}
attitude: {mode: lvlh_hold}
lighting: {sun_phase_deg: 70, sun_elevation_deg: 0, earth_albedo: 0.3, earth_phase_deg: 90}
rig: {width_px: 1024, height_px: 768, hfov_deg: 40, baseline_m: 0.4}
render: {spp: 16}
