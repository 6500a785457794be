description: the default with rival hypotheses decided patiently - a settled lead of 0.01 over the last 4 frames, up to 10 frames (fewer flips, fewer poses; issue 9's note)
stereo: {name: edges, config: {n_points: 2000}}
motion: {name: rigid_3d, config: {estimator: ransac}}
acquisition:
  name: pca_voxel
  config: {data_axes: 3, verify: silhouette, max_rivals: 5, max_points: 2000, icp_points: 1000, icp_iterations: 30, icp_exact_iterations: 0}
tracking: {name: grid_icp, config: {error: point_to_plane, point_weight: 0.1, max_iterations: 100}}
predictor: {name: constant_velocity}
medium: {rival_frames: 4, rival_frames_max: 10, rival_settle_margin: 0.01, rival_window: 4}
