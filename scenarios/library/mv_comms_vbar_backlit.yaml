description: V-bar approach from 20 m to 2 m to the comms satellite, Sun behind the target (phase 150 deg)
seed: 12
frame_rate_hz: 2
duration_s: 120
target: {mockup: comms}
trajectory: {kind: approach, axis: vbar, aim: centre, range_start_m: 20, range_end_m: 2, profile: geometric}
attitude: {mode: lvlh_hold, initial_rpy_deg: [3, 0, 20]}
lighting: {sun_phase_deg: 150, sun_elevation_deg: 15, earth_albedo: 0.35, earth_phase_deg: 40}
rig: {width_px: 1024, height_px: 768, hfov_deg: 40, baseline_m: 0.4}
render: {spp: 16}
