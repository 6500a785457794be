description: Natural relative motion (Clohessy-Wiltshire) past a slowly spinning CubeSat
seed: 7
frame_rate_hz: 2
duration_s: 60
target: {mockup: cubesat}
trajectory: {kind: cw_drift, position_m: [0.0, 4.0, 0.3], velocity_mps: [0.004, -0.01, 0.0]}
attitude: {mode: spin, omega_dps: [0, 0, 4]}
rig: {hfov_deg: 30}
render: {spp: 16}
