description: >-
  the default with the model-free motion stage following the previous pair's stereo points in both
  eyes (motion.config.match: follow, algorithms.motion.follow_stereo_points) instead of matching
  them to the next pair's own points; on the 8 mv_* views (issue 9's note) first poses came sooner
  (comms_rbar_highsun 16.3 -> 18.3 m, 20-10 m requirement fraction 0.71 -> 0.83;
  radarsat_vbar_backlit 0.75 -> 0.83), but mv_cubesat_rbar_backlit, acquired at 4.7 m instead of
  3.5 m, came out half turned for 15 frames and comms_rbar_highsun had 1 flipped frame, so it is not
  the default
base: default
motion: {name: rigid_3d, config: {estimator: ransac, match: follow}}
