description: >-
  Fly-around at 10 m with the Sun close to the line of sight behind the target: the solar disc in
  view, blooming and column smear past full well, a stray-light halo, and a flight camera's
  histogram metering over the centre of the frame
seed: 6
frame_rate_hz: 2
duration_s: 60
target: {mockup: comms}
trajectory: {kind: fly_around, range_m: 10, rate_dps: 0.5, plane: vbar_rbar}
attitude: {mode: lvlh_hold}
lighting: {sun_phase_deg: 168, sun_elevation_deg: 4, earth_albedo: 0.35, earth_phase_deg: 40, sun_disc: true}
sensor:
  auto_metering: histogram
  auto_region: centre
  auto_region_fraction: 0.5
  auto_percentile: 99
  blooming: true
  smear_transfer_ms: 0.2
  stray_light_fraction: 0.002
  psf_sigma_px: 0.7
render: {spp: 16}
