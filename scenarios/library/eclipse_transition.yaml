description: Slow V-bar approach from 14 m to 7 m while the pair enters the Earth's shadow
seed: 5
frame_rate_hz: 2
duration_s: 60
target: {mockup: comms}
trajectory: {kind: approach, axis: vbar, aim: centre, range_start_m: 14, range_end_m: 7, profile: linear}
attitude: {mode: lvlh_hold, initial_rpy_deg: [0, 0, -15]}
lighting: {sun_phase_deg: 40, sun_elevation_deg: 20, eclipse_s: [[30, 1000]], penumbra_s: 8}
render: {spp: 16}
