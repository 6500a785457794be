description: >-
  the default with tracking's prediction from stereo odometry (medium.odometry_predict: the last
  frame's pose moved by the target's motion between the two stereo pairs, their points followed in
  both eyes) instead of the constant-velocity extrapolation; on the 8 mv_* views (issue 9's note)
  it cut mv_comms_rbar_highsun's 5-2 m slide from 8.3 to 5.9 % of range and lifted
  mv_radarsat_vbar_backlit's 10-5 m requirement fraction 0.33 -> 0.62, but took availability below
  0.9 on radarsat_vbar_backlit (0.92 -> 0.88) and added a flipped frame on comms_vbar_backlit, so it
  is not the default
base: default
medium: {odometry_predict: true}
