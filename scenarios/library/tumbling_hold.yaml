description: Station keeping at 8 m on V-bar while the target tumbles (torque-free, 3 deg/s)
seed: 4
frame_rate_hz: 2
duration_s: 60
target: {mockup: radarsat}
trajectory: {kind: hold, range_m: 8, axis: vbar}
attitude: {mode: tumble, initial_rpy_deg: [10, 5, 20], omega_dps: [2.0, 0.5, 2.0], inertia_kgm2: [400, 900, 1000]}
lighting: {sun_phase_deg: 35, sun_elevation_deg: 20}
render: {spp: 16}
