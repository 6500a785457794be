description: >-
  the default with the edge stereo's texture floor (min_texture 12: no left edge whose 11 x 11 window's
  intensity std is under 12 of 255) and Gaussian smoothing (blur_sigma_px 1.0, Canny's own first step)
  before edges and matching. On the 8-spp mv_* views the default's edge stereo is noise-limited: the
  threshold control drives Canny to its floor on a dark face and matches the renderer's noise at random
  depths (mv_radarsat_vbar_backlit 5-2 m: 15 % of the points within 1 % of range of the model at the
  truth; window mean about 1, std about 5 of 255), and on noisy foil no window correlates left to right
  (mv_cubesat_rbar_backlit at 2.8 m: 117 points). With both (benchmarks/stereo_accuracy.py, issue 9's
  note): the points within 1 % of range, median over the views' frames 0.91 -> 0.97, 10th percentile
  0.48 -> 0.83; radarsat_vbar_backlit 5-2 m 236 -> 786 points at 0.15 -> 0.96, radarsat_interface_highsun
  10-5 m 0.61 -> 0.96, cubesat_rbar_backlit 10-5 m 14 -> 192 points. Downstream it is not the default:
  acquisition, its rivals and the flip check were tuned on the default's points, and on the views
  (benchmarks/medium_views.py) runs that the default tracks acquire half turned and keep it:
  comms_rbar_highsun 78 flipped frames (acquired at 18.9 m with no rival: the right hypothesis' ICP
  ended 1.9 deg off and scored 0.45 against the half turn's 0.57, 0.64 against 0.64 once refined),
  comms_interface_lowsun 75, radarsat_rbar_sun70 42, cubesat_rbar_backlit 22, cubesat_vbar 5,
  radarsat_vbar_backlit 5; radarsat_vbar_backlit 10-5 m 0.58 -> 0.96 and 5-2 m 0.48 -> 0.94,
  radarsat_interface_highsun 10-5 m 0.62 -> 0.88 (requirement fractions). Acquisition alone is worse on
  these points (benchmarks/acquisition_frames.py --every 2: success per attempt 45.2 -> 25.3 %, 10-20 m
  68.8 -> 43.9 %, flipped attempts 30 -> 50; --pipeline --every 3: 81 -> 54 of 176 fresh starts, flipped
  first poses 9 -> 33). Why is not settled: on radarsat_rbar_sun70 the added points lie inside textured
  faces, which a half turn about the face's normal fits as well as the truth (the accumulated points
  within 0.5 % of range of a model crease at the truth, 18.9 m: 0.61 -> 0.41), but on comms_rbar_highsun
  that share rises (0.36 -> 0.41) and the half turn still wins (issue 9's note)
base: default
stereo: {config: {min_texture: 12.0, blur_sigma_px: 1.0}}
