description: Fly-around at 10 m with the Sun close to the line of sight behind the target
seed: 6
frame_rate_hz: 2
duration_s: 60
target: {mockup: comms}
trajectory: {kind: fly_around, range_m: 10, rate_dps: 0.5, plane: vbar_rbar}
attitude: {mode: lvlh_hold}
lighting: {sun_phase_deg: 168, sun_elevation_deg: 4, earth_albedo: 0.35, earth_phase_deg: 40}
render: {spp: 16}
