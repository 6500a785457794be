description: the default with 4 lateral ICP starts per tracked frame as well (medium.lateral_starts), the best fit kept; measured in the notes of issue 9, not the default
stereo: {name: edges, config: {n_points: 2000}}
motion: {name: rigid_3d, config: {estimator: ransac}}
acquisition:
  name: pca_voxel
  config: {data_axes: 3, verify: silhouette, max_rivals: 5, max_points: 2000, icp_points: 1000, icp_iterations: 30, icp_exact_iterations: 0}
tracking: {name: grid_icp, config: {error: point_to_plane, point_weight: 0.1, max_iterations: 100}}
predictor: {name: constant_velocity}
medium: {rival_frames: 4, lateral_starts: 4}
