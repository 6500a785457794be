description: >-
  the default with tracking's prediction by the constant-velocity extrapolation (the seed's predictor)
  instead of stereo odometry, the extra ICP starts judged on the points alone, no provisional pose
  while rival hypotheses are decided, and the dots' pose first in the overlap whatever its uncertainty
  (cef6c78's choices): what those four buy on the 8 mv_* views (issue 9's note: radarsat_rbar_sun70
  5-2 m 0.77 -> 0.45, radarsat_vbar_backlit 5-2 m 0.71 -> 0.48, comms_rbar_highsun 5-2 m 0.97 -> 0.87,
  radarsat_interface_highsun 5-2 m 0.97 -> 0.84, comms_vbar_backlit 20-10 m 0.92 -> 0.83 in requirement
  fraction)
base: default
medium: {odometry_predict: false, start_edges: false, rival_provisional: 0.0}
supervisor: {overlap_short_sd_deg: 0.0}
