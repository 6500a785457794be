description: The seed system as published (ASTRA 2002), with the paper's choices at every stage
stereo: {name: edges, config: {n_points: 2000}}
motion: {name: rigid_3d, config: {estimator: ransac}}
acquisition: {name: pca_voxel, config: {n_rotations: 36}}
tracking: {name: grid_icp, config: {error: point_to_point, max_iterations: 60}}
predictor: {name: constant_velocity}
