"""Alternative acquisition: FPFH features + RANSAC (Rusu et al. 2009) through Open3D, refined by
the same grid ICP. Open3D is an optional extra (``pip install proxbench[peers]``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from pydantic import Field

from algorithms.base import ACQUISITION, ComponentConfig, StageTimer
from algorithms.tracking import GridICP, GridICPConfig
from harness.core.estimates import PoseResult, SparseCloud, Status
from harness.core.types import TargetModel


class FPFHConfig(ComponentConfig):
    voxels_per_radius: float = Field(25.0, ge=4, description="downsampling voxel = bounding radius / this")
    ransac_iterations: int = Field(100000, ge=100)
    min_inlier_fraction: float = Field(0.6, ge=0, le=1)
    seed: int = 0


@ACQUISITION.register("fpfh_ransac")
class FPFHAcquisition:
    Config = FPFHConfig

    def __init__(self, config: FPFHConfig, model: TargetModel, icp: GridICP | None = None):
        import open3d as o3d  # optional extra

        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
        self.o3d = o3d
        self.cfg = config
        self.voxel = model.bounding_radius_m / config.voxels_per_radius
        self.model_pcd, self.model_f = self._features(model.surface_points_m)
        self.icp = GridICP(
            GridICPConfig(error="point_to_plane", max_gate_m=3 * self.voxel, min_inlier_fraction=0.0),
            model,
            grid=icp.grid if icp is not None else None,
        )

    def _features(self, pts: np.ndarray):
        o3d = self.o3d
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(pts, float)))
        pcd = pcd.voxel_down_sample(self.voxel)
        pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * self.voxel, max_nn=30))
        f = o3d.pipelines.registration.compute_fpfh_feature(
            pcd, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * self.voxel, max_nn=100)
        )
        return pcd, f

    def acquire(
        self,
        cloud: SparseCloud | np.ndarray,
        image: np.ndarray | None = None,
        bit_depth: int = 12,
        hints: Sequence[np.ndarray] = (),
        hint_cloud: SparseCloud | np.ndarray | None = None,
    ) -> PoseResult:
        """Pose from the points (camera frame) with no prior; the image, ``hints`` and ``hint_cloud`` are
        not used."""
        o3d, reg = self.o3d, self.o3d.pipelines.registration
        t = StageTimer()
        p = cloud.points_cam_m if isinstance(cloud, SparseCloud) else np.asarray(cloud, dtype=float)
        if len(p) < 10:
            return PoseResult(status=Status.NO_ESTIMATE, reason=f"only {len(p)} points (need 10)", stage_ms=t.ms)
        with t("features"):
            data_pcd, data_f = self._features(p)
        with t("ransac"):
            o3d.utility.random.seed(self.cfg.seed)
            r = reg.registration_ransac_based_on_feature_matching(
                self.model_pcd,
                data_pcd,
                self.model_f,
                data_f,
                True,
                1.5 * self.voxel,
                reg.TransformationEstimationPointToPoint(False),
                3,
                [
                    reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                    reg.CorrespondenceCheckerBasedOnDistance(1.5 * self.voxel),
                ],
                reg.RANSACConvergenceCriteria(self.cfg.ransac_iterations, 0.999),
            )
        with t("refine"):
            res = self.icp.track(p, np.asarray(r.transformation))
        if res.T_cam_target is None:
            return PoseResult(status=Status.NO_ESTIMATE, reason=res.reason, stage_ms=t.ms)
        ok = res.inlier_fraction >= self.cfg.min_inlier_fraction
        status = Status.OK if ok else Status.REJECTED
        reason = "" if ok else f"ICP inlier fraction {res.inlier_fraction:.2f} too low"
        return dataclasses.replace(res, status=status, reason=reason, confidence=res.inlier_fraction, stage_ms=t.ms)
