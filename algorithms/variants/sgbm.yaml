description: Semi-global matching instead of edge stereo, otherwise the default
stereo: {name: sgbm, config: {n_points: 2000}}
tracking: {name: grid_icp, config: {error: point_to_plane, point_weight: 0.1}}
