description: >-
  the default with the model-free motion stage following the previous pair's stereo points in both
  eyes where matching them to the next pair's own points leaves under 10 rigid matches
  (motion.config.match: redetect_or_follow, algorithms.motion.follow_stereo_points). Close in, the
  next pair seldom holds the same edge pixels: fresh starts on the 8 mv_* views
  (benchmarks/acquisition_frames.py --pipeline --every 3) failed at the motion stage on 63 of their 95
  failures ("only 0-6 rigid matches"). Following them, the views' runs (benchmarks/medium_views.py)
  gain mv_cubesat_rbar_backlit's 5-2 m requirement fraction 0.60 -> 0.71 (first pose 3.8 -> 5.1 m), no
  flipped frame, the other bands the same; but fresh starts that used to stop at the motion stage now
  reach acquisition on points it cannot verify, and 5 -> 14 of 176 first poses come out flipped (with rival_runout: reacquire)
  (mv_radarsat_vbar_backlit 0 -> 6, backlit: the truth's crease score there 0.08-0.13), 80 of 176
  within 3 deg and 1 % of range either way; so it is not the default (issue 9's note). Measured again with the dots'
  hints in the default (fresh starts through the whole pipeline, --pipeline --every 3 --seeds 0): 105 of 176 against
  the default's 103, flipped first poses 7 against 1 (mv_radarsat_vbar_backlit 6): still not the default
base: default
motion: {name: rigid_3d, config: {estimator: ransac, match: redetect_or_follow}}
