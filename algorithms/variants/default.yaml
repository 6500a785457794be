description: proxbench's default - the seed's stages with point-to-plane registration in the grid ICP
stereo: {name: edges, config: {n_points: 2000}}
# two checks on what a first pose rests on (issue 9's note): below 500 points in a frame the flip check's margin
# grows as sqrt(500 / n), the inlier fraction's sampling spread (flip_margin_points: mv_cubesat_rbar_backlit,
# acquired at 5.1 m with the motion following points (match: follow), was turned round at 4.3 m on 71 points by a lead of 0.13 and back at
# 3.4 m: 9 flipped frames), and an acquired pose is output only where 0.3 of the frame's own points fit it
# (confirm_inliers: at 4.5-4.4 m on mv_radarsat_vbar_backlit poses 133-147 deg off, found on the accumulated points,
# fitted 7 % of the frame's; right poses on the CI suite's 640 x 480 frames at 18-16 m fit 0.55-0.57; at 0.6 they were
# refused and a fresh-seed gate failed): fresh starts (benchmarks/acquisition_frames.py --pipeline --every 3)
# 81 -> 82 of 176 within 3 deg and 1 % of range, flipped first poses 9 -> 6 (a few starts are within that benchmark's
# noise: the same code with each start's motion generator reseeded gives 78 and 6); the 8 mv_* views' runs, make demo and
# medium_approach unchanged. Rivals still tied when their frames run out left without a pose (rival_runout:
# reacquire): 82 -> 80, flipped 6 -> 5, so the leader is still taken
motion: {name: rigid_3d, config: {estimator: ransac}}
acquisition:
  name: pca_voxel
  # verify: silhouette_edges ranks the hypotheses by inliers x silhouette x creases against the image's
  # edges, and depth_starts slide the winner along the line of sight: one attempt per medium-range
  # frame of the 8 mv_* views succeeded 14.5 -> 46.2 % (benchmarks/acquisition_frames.py; issue 9's note);
  # no acquisition closer than 1.5 bounding radii (a CI short_capture run acquired 173 deg off at 1.8 m; 1.0 below).
  # 10 voxels per radius, a slender correlation grid, coarse-to-fine ICP (all hypotheses on 500 points
  # for 15 iterations, the best 6 on 1000), two FFT threads: about 1.9 ->
  # 0.6-0.75 s per attempt inside the pipeline (issue 9's note; 250 coarse points re-acquired two CI
  # fresh-seed medium_approach runs half turned); no inlier where the model at the pose hides the point
  # (occlusion_gate_factor 2), which also scores the rivals and the flip check: with the flip check at 80 %
  # of the silhouette in view (flip_view_fraction) and its best two half turns edge-refined (flip_refine),
  # flipped frames over the 8 mv_* views 94 -> 25, mv_comms_rbar_highsun 78 -> 15 on one day's renders, 17 -> 6
  # on another's (issue 9's note); an ICP inlier floor of 0.4 (min_inlier_fraction; the seed's 0.6): on
  # mv_radarsat_vbar_backlit at 14-11 m the backlit foil's accumulated points fit the truth at 0.55-0.59 and
  # fresh starts were refused with the pose 1.2 deg off; a fresh medium range from every 3rd frame of the 8
  # mv_* views (benchmarks/acquisition_frames.py --pipeline --every 3): 62 -> 64 of 176 starts within 3 deg
  # and 1 % of range, 10-20 m 41 -> 43 of 47, no more flipped; the 8 views' runs unchanged; a noise blob
  # fits at 0.19-0.21 (tests/test_acquisition.py); within 2 bounding radii also starts from the points'
  # dominant plane laid on each of the model's 6 largest face orientations, roll and translation by 2D
  # correlation (plane_faces, algorithms.plane_starts: the 3D voxels are a tenth of the radius, too coarse
  # for a bus face), and the refusal moved in to 1 radius (min_range_radii 1.5 -> 1.0): fresh starts
  # (acquisition_frames.py --pipeline --every 3) 65 -> 81 of 176 within 3 deg and 1 % of range, 5-10 m
  # 13 -> 28 of 48, flipped 6 -> 9; the 8 mv_* views' runs unchanged (issue 9's note)
  # the best 4 hypotheses refined on their points and the left image's edges together and scored again before the
  # winner is chosen (edge_polish: on mv_comms_interface_lowsun at 12.5-7 m ICP left the right hypothesis 0.1-0.4 deg
  # and a few cm off, its crease score 0.50-0.80 against the truth's 0.71-0.84, below a half turn's): one attempt on
  # every 2nd medium-range frame of the 8 mv_* views (benchmarks/acquisition_frames.py --every 2, with the dots'
  # hints) 112 -> 120 of 186 within 3 deg and 1 % of range, 10-20 m 67 -> 78 %, median 0.22 s, p95 0.36 s (the dots'
  # identification batched too; issue 9's note)
  config:
    {edge_polish: 4, data_axes: 3, verify: silhouette_edges, min_inlier_fraction: 0.4, depth_starts: 3, depth_step_frac: 0.1, min_range_radii: 1.0,
     plane_faces: 6, plane_within_radii: 2.0,
     max_rivals: 5, max_points: 2000, occlusion_gate_factor: 2,
     icp_points: 1000, icp_iterations: 30, icp_exact_iterations: 0, voxels_per_radius: 10, coarse_points: 500, coarse_iterations: 15, coarse_keep: 6,
     fft_workers: 2}
tracking: {name: grid_icp, config: {error: point_to_plane, point_weight: 0.1, max_iterations: 100}}
predictor: {name: constant_velocity}
# rivals decided by inliers x the crease score (the model's visible creases against the image's
# edges), and every 5th tracked frame checked against its half turns: over 126 CI-suite runs
# (36 baseline, 90 fresh seeds) 2 runs with 47 flipped frames became 1 run with 1; four ICP starts
# turned 2 deg about the points' centroid every 2nd tracked frame, the best fit kept: full_approach
# (`make demo`) 10-5 m median 0.761 -> 0.383 % of range, 5-2 m 1.642 -> 0.217 % (issue 9's note);
# a track slid along the translation its stereo points leave free to where the creases meet the
# image's edges (slide_ratio): mv_comms_rbar_highsun 10-5 m 1.03 -> 0.03 % of range (issue 9's note)
# every tracked pose refined on its points and the left image's edges together (edge_refine):
# make demo 20-10 m rotation median 1.12 -> 0.37 deg, medium_approach 0.91 -> 0.37 (issue 9's note)
# the starts' ICP stops its grid phase at steps of 1 mm / 0.1 deg (start_tol_factor 100; the tracker's own
# stop is 10x finer): a start is only judged for its basin, and the winner is tracked afresh from there;
# make demo's starts' ICP 0.22x the time (stereo, unchanged, 0.80x between the two runs), the ci suite's
# accuracy medians unchanged (issue 15's note)
# the flip check's half turns tracked on 500 points to the starts' loose stop, the best two within 0.15 of
# the pose tracked afresh on all of them (flip_points, flip_tol_factor, flip_polish_window): make demo's flip
# check 2324 -> 708 ms, the same estimates; a winning half turn turned back and taken only if it beats that
# too, a refused one watched over 4 more tracked frames (flip_turn_back, flip_evidence_frames), a flip
# keeping the target's rate: flipped frames over the 8 mv_* views 6 -> 1, mv_comms_vbar_backlit 20-10 m
# requirement fraction 0.50 -> 0.92, mv_cubesat_rbar_backlit 5-2 m 0.34 -> 0.60 (issue 9's note);
# beyond 10 m the tracked pose through an alpha filter (0.7) about its prediction (track_alpha): at 16-18 m
# make demo's rotation swung 0.2 -> 1.6 -> 3.0 -> 0.4 deg from frame to frame (the fit is flat there);
# 20-10 m requirement fraction 0.875 -> 0.917, medium_approach's bands within 0.03 % of range of before,
# the mv_* views the same but radarsat_interface_highsun 20-10 m 0.88 -> 0.92, radarsat_vbar_backlit
# availability 0.55 -> 0.58 and 10-5 m 0.67 -> 0.58 (issue 9's note); a half turn that leads the pose by 0.02 or more, short of the margin,
# starts the watch a refused flip starts (flip_watch_lead): on mv_comms_rbar_highsun the truth led the
# tracked half turn by 0.026, 0.041 and 0.044 at 18.9, 16.3 and 14.1 m and was taken only at 12.2 m; now at
# 17.8 m (flipped frames 15 -> 2, 20-10 m requirement fraction 0.29 -> 0.83), the other 7 views, make demo
# and medium_approach unchanged (issue 9's note); a track that failed or jumped on all its points tracked
# again on those within 2 % of the range of a surface the predicted pose shows (visibility_gate): the
# specular foil's reflections and mismatches lie off it; availability on mv_radarsat_vbar_backlit
# 0.53 -> 0.92, mv_radarsat_rbar_sun70 0.83 -> 0.97, mv_comms_vbar_backlit 0.96 -> 1.00, flipped frames over
# the 8 mv_* views the same (1), the other five views unchanged (issue 9's note; gating every frame
# instead: flipped frames over the 8 views 1 -> 10); a first pose whose half turn leads it short of the
# margin held back while the flip check watches (flip_watch_holds): mv_cubesat_rbar_backlit's one flipped
# frame (3.6 m, turned round the next frame) is gone, so none on the 8 views; first poses one frame later on
# comms_rbar_highsun and comms_vbar_backlit (20-10 m requirement fraction 0.75 -> 0.71, 0.92 -> 0.88), make
# demo and medium_approach unchanged (issue 9's note); below 10 m a prior at the prediction on the
# tracked pose (hold_weak 0.05 of the best-pinned twist's point-to-plane information: a flat face's
# slides and turn keep the prediction's value) and the slide's correction learnt by the velocity
# (slide_learnt_within_m; moved with the predictor's last pose, a prediction 7.7 cm off along the face
# stayed so every frame at 4.9-4.5 m on mv_comms_rbar_highsun until the slide lost it), and the dots
# looked for first where medium range's pose puts them (targets.hint_windows: on mv_comms_vbar_backlit at
# 3.1 m the hint's region search found none of the 8 and the whole image gave 6 glints at the image's
# edge, a pose 96 deg off that medium range was then re-seeded with), and a first dots pose over 20 deg
# from medium range's pose kept only where the right camera finds half its dots (targets.hint_gate_deg:
# on mv_radarsat_vbar_backlit at 2.5 m five glints gave a pose 63 deg off that 3 of 8 let through): on
# the 8 mv_* views 5-2 m requirement fraction comms_rbar_highsun 0.10 -> 0.58, comms_vbar_backlit
# 0.48 -> 0.84, radarsat_interface_highsun 0.71 -> 0.74, radarsat_vbar_backlit 0.39 -> 0.35, 10-5 m
# radarsat_vbar_backlit 0.33 -> 0.67 (availability 0.92 -> 0.96), radarsat_interface_highsun
# 0.67 -> 0.75, comms_interface_lowsun availability 1.00 -> 0.97, no flipped frame; make demo's and
# medium_approach's bands within 0.01 % of range of before (issue 9's note); below 10 m ICP from the
# prediction also runs with its outlier gate capped at 0.5 % of the points' depth, and the image's edges
# pick between the two poses (capped_alternative: close in, a third of the foil's stereo points lie
# centimetres off the surface and the adaptive gate over them let ICP from the truth end 2.8 cm / 1.3 deg
# off on mv_radarsat_rbar_sun70 at 3.8 m): on the 8 mv_* views 5-2 m comms_rbar_highsun 0.58 -> 0.68,
# comms_vbar_backlit 0.84 -> 0.90, comms_interface_lowsun 0.74 -> 0.97, radarsat_rbar_sun70 0.29 -> 0.48,
# radarsat_vbar_backlit 0.35 -> 0.48, radarsat_interface_highsun 0.74 -> 0.84, 10-5 m cubesat_vbar
# 0.72 -> 0.78, but radarsat_vbar_backlit 0.67 -> 0.58 and radarsat_interface_highsun 0.75 -> 0.62; make
# demo 10-5 m 0.165 -> 0.076 % of range (issue 9's note)
# rival hypotheses slid and edge-refined before each frame scores them (rival_refine: the right pose a few cm
# off along a face scored below its refinable half turns), and a half turn taking over a track only 0.07 ahead
# (flip_margin): a fresh medium range from every 3rd frame of the 8 mv_* views (benchmarks/acquisition_frames.py
# --pipeline --every 3), its first pose within 3 deg and 1 % of range on 51 -> 62 of 176 starts, flipped first
# poses 18 -> 7, the comms views at 10-20 m 15 -> 24 of 24; the mv_* views' runs comms_rbar_highsun 20-10 m
# 0.71 -> 0.75, comms_vbar_backlit 0.75 -> 0.79, cubesat_rbar_backlit 5-2 m 0.60 -> 0.54, no flipped frame (at
# flip_margin 0.05: 6 on cubesat_rbar_backlit, a track slipped 5 deg at 3.1 m taken by its near-symmetric half
# turn 0.061 ahead); make demo's estimates the same bytes (issue 9's note)
# with the hypotheses refined, a lead of 0.02 decides at once (rival_margin; 0.05 before): the mv_* views'
# runs comms_rbar_highsun 20-10 m 0.75 -> 0.83, comms_vbar_backlit 0.79 -> 0.83, cubesat_rbar_backlit 5-2 m
# 0.54 -> 0.60, no flipped frame; fresh starts (--pipeline --every 3) 64 -> 65 of 176, flipped 7 -> 6 (at
# 0.03 the views' runs were unchanged) (issue 9's note)
# tracking predicts by stereo odometry (odometry_predict: the last tracked pose moved by the target's motion
# between the two pairs, their points followed in both eyes), the flat face's free twists held at that
# prediction rather than at a constant-velocity extrapolation that feeds on itself (mv_radarsat_vbar_backlit
# at 2.8-2.0 m, no relative rotation in truth: the held track turned 4 deg a frame, 52 deg off at 2 m), an
# extra ICP start replaces the prediction's pose only where the image's edges agree (start_edges: on 53 points
# at 3.2 m on mv_radarsat_rbar_sun70 a start 8 deg off fitted 5 % better), and a hypothesis that leads its rivals
# by 0.01 is output as provisional while they are decided (rival_provisional; at any lead one frame of
# mv_comms_rbar_highsun was output half turned): on the 8 mv_* views (benchmarks/medium_views.py)
# comms_rbar_highsun 5-2 m 0.87 -> 0.97, comms_vbar_backlit 20-10 m 0.83 -> 0.92, radarsat_rbar_sun70 5-2 m
# 0.45 -> 0.77, radarsat_vbar_backlit 10-5 m 0.58 -> 0.62 and 5-2 m 0.48 -> 0.71, cubesat_vbar 10-5 m
# 0.78 -> 0.83, cubesat_rbar_backlit 5-2 m 0.57 -> 0.71, no band lower, no flipped frame; start_edges alone
# took radarsat_vbar_backlit 5-2 m to 0.06 (the starts had been undoing the runaway); the odometry follows 500
# of the pair's points (odometry_points: on all 2000 it took 112 ms a tracked frame at 640x480, 10x the ICP, and
# failed the gate's latency; at 500 the views are the same but radarsat_interface_highsun 10-5 m 0.83 -> 1.00)
# (issue 9's note)
medium: {odometry_predict: true, odometry_points: 500, start_edges: true, rival_provisional: 0.01, flip_margin_points: 500, confirm_inliers: 0.3, rival_refine: true, rival_margin: 0.02, flip_margin: 0.07, capped_alternative: 0.005, capped_within_m: 10, hold_weak: 0.05, hold_weak_within_m: 10, slide_learnt_within_m: 10, flip_watch_holds: true, visibility_gate: 0.02, track_alpha: 0.7, track_alpha_from_m: 10, flip_watch_lead: 0.02, edge_refine: true, slide_ratio: 0.1, slide_px: 32, rotation_starts: 4, starts_every: 2, start_tol_factor: 100, rival_frames: 4, rival_score: inliers_x_edges, flip_check_every: 5, flip_view_fraction: 0.8, flip_refine: 2, flip_tol_factor: 100, flip_points: 500, flip_polish_window: 0.15, flip_turn_back: true, flip_evidence_frames: 4}
targets: {name: dots, config: {hint_windows: true, hint_gate_deg: 20}}
# in the overlap the dots' pose comes first only where the left camera's dots hold its rotation within 1 deg
# (one standard deviation, at least 0.1 px of pixel noise: overlap_short_sd_deg): a small pattern seen head-on
# at 2-2.8 m holds its tilt weakly (mv_radarsat_interface_highsun: 8 dots at 0.06-0.10 px, 1.2-5.1 deg off,
# standard deviation 1.7-4.5 deg); on the 8 mv_* views radarsat_interface_highsun 5-2 m 0.84 -> 0.97, the rest the
# same; make demo 5-2 m 0.06 -> 0.05 deg (p95 0.25 -> 0.11), 2-1 m 0.10 -> 0.04 deg (issue 9's note)
# while medium range acquires within 10 m (the last stereo points' median depth) the dots are looked for too and
# their pose is an acquisition hypothesis, refined on the frame's own points and held at the dots' slide and turn
# along a face that fills the view (acquire_hints_within_m; acquisition hint_hold): close in, a large target
# overfills the view and its silhouette and creases no longer tell the poses apart; and a dots' pose while medium
# range has none stands only where 0.3 of the frame's stereo points fit it (short_confirm_inliers: glints gave
# mv_comms_vbar_backlit poses 64-96 deg off at 2.3-2.5 m): fresh starts through the whole pipeline
# (benchmarks/acquisition_frames.py --pipeline --every 3 --seeds 0) 91 -> 103 of 176, flipped first poses 8 -> 1,
# 2-5 m 31 -> 36 %; with acquisition's edge_polish too, over seeds 0 1 2: 104.0 +- 2.0 of 176, flipped 1.3 +- 1.2
# (issue 9's note)
supervisor: {overlap_short_sd_deg: 1.0, acquire_hints_within_m: 10.0, short_confirm_inliers: 0.3}
