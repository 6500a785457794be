description: >-
  the default with tracking's outlier gate capped at 0.5 % of the cloud's median depth below 10 m
  (tracking.max_gate_frac, max_gate_within_m; the inlier fraction that accepts a pose stays the
  adaptive gate's). Close in, a third of the edge stereo's points on foil lie centimetres off the
  surface, and the adaptive gate (median + 3 MAD) over them lets ICP slide: on mv_radarsat_rbar_sun70
  at 3.8 m, ICP from the truth ended 2.8 cm / 1.3 deg off (0.4 cm without those points), and from
  starts 1 cm / 0.3 deg off the truth over all 80 frames the translation error's p90 was 12.9 % of
  range, 0.97 % capped (requirement fraction 0.72 -> 0.90). In the pipeline (benchmarks/medium_views.py,
  issue 9's note) it lifts 5-2 m on comms (rbar 0.58 -> 0.65, vbar 0.84 -> 0.90, interface 0.74 ->
  0.97) and radarsat_interface (0.74 -> 0.84), but a capped track cannot come back from a slide larger
  than the cap: radarsat_rbar_sun70 5-2 m 0.29 -> 0.00 and radarsat_vbar_backlit 0.35 -> 0.00 with a
  flipped frame, so it is not the default
base: default
tracking: {config: {max_gate_frac: 0.005, max_gate_within_m: 10.0}}
