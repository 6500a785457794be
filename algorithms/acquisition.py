"""Model-based pose acquisition (paper section 4.3; Greenspan & Jasiobedzki).

Phase 1: PCA of the sensed points; the major axis is rotated onto x (both signs tried).
Phase 2: binary voxel templates of the model, precomputed for n rotations about x, are correlated
with the data's voxel grid over all translations at once (FFT). The best peaks become pose
hypotheses; ICP refines each, and the one with the most inliers wins. The confidence combines the
correlation peak against the runner-up hypothesis and the ICP inlier fraction; a low confidence is
reported as ``rejected`` so that the caller retries with more data, as the seed does.

Cost (issue 9: <= 0.4 s per attempt at 2000 points). The correlation grid spans the model's reach
along its major axis and, for y and z, its largest distance from that axis (a slender grid for an
elongated model); ``coarse_points`` refines every hypothesis on a few points first and only the
best ``coarse_keep`` on ``icp_points``; all of a frame's ICPs run as one batch
(``GridICP.track_many``). On 2000-point radarsat clouds this took the default's attempt from 1.5-1.7 s
(40 poses, a scratch run) to 0.30 s full view / 0.36 s single view, success 100 / 99 %
(``benchmarks/acquisition.py --variant default --points 2000``); inside the pipeline it costs
about twice that.

``verify: silhouette`` (proxbench's default variant) ranks the refined hypotheses by what the camera
would see under each instead: inliers under one gate shared by all hypotheses (each one's own
adaptive gate widens for poorer fits and rewarded them), times the fraction of the left image's lit
pixels that the model's silhouette covers (``algorithms.verification``). A near-symmetric target
turned half round fits the points almost as well but leaves its wings' light uncovered.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import scipy.fft as sfft
from pydantic import Field

from algorithms.base import ACQUISITION, ComponentConfig, StageTimer
from algorithms.model_index import default_cache_dir, mesh_hash, sample_surface
from algorithms.registration import MIN_POINTS, cloud_points, too_few
from algorithms.tracking import GridICP, GridICPConfig
from algorithms.verification import SilhouetteScorer
from harness.core import se3
from harness.core.camera import CameraIntrinsics
from harness.core.estimates import PoseResult, SparseCloud, Status
from harness.core.npzcache import cached_npz
from harness.core.se3 import rot_x
from harness.core.types import TargetModel
from harness.core.vec3 import norm3

TEMPLATE_VERSION = 2


class VoxelAcquisitionConfig(ComponentConfig):
    n_rotations: int = Field(36, ge=4, description="templates about the major axis (360 / n degrees apart)")
    voxels_per_radius: float = Field(12.0, ge=4, description="voxel = bounding radius / this")
    n_hypotheses: int = Field(6, ge=1, description="correlation peaks refined by ICP")
    min_confidence: float = Field(0.5, ge=0, le=1)
    min_inlier_fraction: float = Field(0.6, ge=0, le=1)
    icp_iterations: int = Field(60, ge=1)
    icp_points: int = Field(4000, ge=MIN_POINTS, description="points each hypothesis' ICP uses (subsampled)")
    icp_exact_iterations: int = Field(4, ge=0, description="exact passes of each hypothesis' ICP (0: grid only)")
    coarse_points: int = Field(
        0,
        ge=0,
        description="coarse-to-fine refinement: every hypothesis' ICP first runs on this many points, and only "
        "the coarse_keep best (shared-gate inliers) go on to icp_points (0: all hypotheses on icp_points)",
    )
    coarse_iterations: int = Field(0, ge=0, description="iterations of the coarse pass (0: icp_iterations)")
    coarse_by_group: bool = Field(
        False, description="coarse pass: keep the best of each data axis and sign before a second of one"
    )
    coarse_keep: int = Field(
        6, ge=1, description="hypotheses refined on icp_points after the coarse pass (a third of it for half turns)"
    )
    fft_workers: int = Field(1, ge=1, description="threads of the correlation's FFTs (scipy.fft)")
    max_points: int = Field(
        8000, ge=MIN_POINTS, description="accumulated points beyond this are subsampled (seeded) before acquiring"
    )
    seed: int = Field(0, description="seed of the subsampling generator")
    verify: Literal["none", "silhouette", "silhouette_edges"] = Field(
        "none",
        description="rank hypotheses by ICP inliers alone (the seed), also by the image's lit pixels "
        "(silhouette), or by both and the model's visible creases against the image's edges (silhouette_edges)",
    )
    shared_gate_fraction: float = Field(0.01, gt=0, description="verification: inlier gate = this x range")
    shared_gate_min_m: float = Field(0.03, gt=0, description="verification: the shared gate's floor")
    occlusion_gate_factor: float = Field(
        0.0,
        ge=0,
        description="verification: a point is no inlier where it lies more than this many shared gates behind the "
        "model's visible surface along its pixel's ray (the model's depth buffer at the pose): the model would hide "
        "it (0: a point near any model surface counts, hidden or not)",
    )
    max_rivals: int = Field(
        0,
        ge=0,
        description="verification: runner-up poses handed on as alternatives for the caller to resolve over "
        "frames (medium.rival_frames)",
    )
    rival_ratio: float = Field(
        0.8, gt=0, le=1, description="verification: an alternative scores at least this fraction of the winner"
    )
    depth_starts: int = Field(
        0,
        ge=0,
        description="verification: the winner also moved this many steps each way along the line of sight "
        "and refined (an end-on view fits its points with the model slid along its long axis)",
    )
    depth_step_frac: float = Field(0.15, gt=0, description="depth_starts' step, as a fraction of the model's radius")
    min_range_radii: float = Field(
        0.0,
        ge=0,
        description="verification: an attempt is rejected when the points' median range is under this many of "
        "the model's bounding radii (the target overfills the view: its silhouette and creases no longer tell "
        "the hypotheses apart; 0: never)",
    )
    edge_polish: int = Field(
        0,
        ge=0,
        description="verification: the best this many hypotheses refined on their points and the left image's edges "
        "together (algorithms.edge_refine) and scored again before the winner is chosen: the crease score falls "
        "fast with a pose's error, and ICP on the points alone can leave the right hypothesis a few tenths of a "
        "degree off, below a half turn that happens to fit the image better (0: none)",
    )
    hint_hold: float = Field(
        0.05,
        ge=0,
        description="a hint's ICP move kept only along the twists its points pin, the hint's value along the rest: "
        "the prior's weight, as a fraction of the best-pinned twist's point-to-plane information "
        "(algorithms.degeneracy.shrunk_pose; 0: the ICP's pose as it ends)",
    )
    data_axes: int = Field(
        1,
        ge=1,
        le=3,
        description="data principal axes tried as the model's major axis "
        "(1: the seed's PCA; 3: also views where the model's long axis is foreshortened)",
    )
    plane_faces: int = Field(
        0,
        ge=0,
        description="close, partial views: the data's dominant plane laid on each of the model's this many "
        "largest flat-face orientations, the roll about it and the shift in it by a 2D correlation with the faces "
        "projected on it (algorithms.plane_starts; 0: none)",
    )
    plane_min_fraction: float = Field(
        0.5, ge=0, le=1, description="plane_faces: the dominant plane holds at least this fraction of the points"
    )
    plane_tol_frac: float = Field(0.01, gt=0, description="plane_faces: the plane's inlier distance, x range")
    plane_pixels_per_radius: float = Field(40.0, ge=4, description="plane_faces: 2D template pixel = radius / this")
    plane_per_face: int = Field(4, ge=1, description="plane_faces: rolls kept per face orientation")
    plane_keep: int = Field(8, ge=1, description="plane_faces: starts kept (shared-gate inliers) for the ICP")
    plane_within_radii: float = Field(
        0.0,
        ge=0,
        description="plane_faces: only where the points' median range is under this many bounding radii (0: any range)",
    )


@dataclass(frozen=True)
class Templates:
    """Canonical frame and the FFTs of the roll templates."""

    c_model: np.ndarray  # (3,) model centroid (target frame)
    R_canon_target: np.ndarray  # (3, 3) major axis onto x
    voxel_m: float
    shape: tuple[int, int, int]  # grid cells along the canonical x, y, z
    angles_rad: np.ndarray  # (n_rot,)
    spectra: np.ndarray  # (n_rot, nx, ny, nz//2+1) complex64, conjugated


def pca_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) and a rotation R (3, 3) whose rows are the principal axes, major first."""
    c = points.mean(axis=0)
    _, V = np.linalg.eigh(np.cov((points - c).T))
    R = V[:, ::-1].T
    if np.linalg.det(R) < 0:
        R[2] *= -1
    return c, R


def voxelize(points: np.ndarray, voxel_m: float, shape: tuple[int, int, int]) -> np.ndarray:
    """Binary occupancy (float32 ``shape``) of points (N, 3) centred on the grid's middle; points
    outside the grid are dropped."""
    dims = np.asarray(shape)
    ijk = np.floor(points / voxel_m).astype(np.int64) + dims // 2
    ok = np.all((ijk >= 0) & (ijk < dims), axis=1)
    g = np.zeros(shape, np.float32)
    g[ijk[ok, 0], ijk[ok, 1], ijk[ok, 2]] = 1.0
    return g


def grid_shape(canon: np.ndarray, voxel_m: float) -> tuple[int, int, int]:
    """Correlation grid (cells) for a model whose points are ``canon`` (N, 3) in its canonical frame.

    A circular correlation shows a shift s without wrapping when the grid spans the template's
    extent plus the data's (each as far from the centre as the model reaches, 2.2 x that for a
    margin). The rolls turn the model about x, so y and z share the largest distance from the x
    axis: an elongated model gets a slender grid (radarsat 44 x 28 x 28 cells instead of 44^3 at
    10 voxels per radius, comms 44 x 14 x 14)."""
    r_x = float(np.abs(canon[:, 0]).max())
    r_perp = float(np.hypot(canon[:, 1], canon[:, 2]).max())
    nx, nyz = (int(2 * np.ceil(2.2 * r / voxel_m)) for r in (r_x, r_perp))
    return nx, nyz, nyz


def build_templates(model: TargetModel, cfg: VoxelAcquisitionConfig) -> Templates:
    pts, _ = sample_surface(model, model.bounding_radius_m / cfg.voxels_per_radius / 4.0)
    c, R = pca_frame(pts)
    voxel = model.bounding_radius_m / cfg.voxels_per_radius
    angles = 2 * np.pi * np.arange(cfg.n_rotations) / cfg.n_rotations
    canon = (pts - c) @ R.T
    shape = grid_shape(canon, voxel)
    spectra = np.stack([np.conj(np.fft.rfftn(voxelize(canon @ rot_x(a).T, voxel, shape))) for a in angles])
    return Templates(c, R, voxel, shape, angles, spectra.astype(np.complex64))


def load_or_build_templates(model: TargetModel, cfg: VoxelAcquisitionConfig, cache_dir: Path | None = None):
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    key = f"templates-v{TEMPLATE_VERSION}-{mesh_hash(model)}-{cfg.n_rotations}-{cfg.voxels_per_radius:.6g}"

    def load(z) -> Templates:
        shape = tuple(int(v) for v in z["shape"])
        return Templates(z["c"], z["R"], float(z["voxel"]), shape, z["angles"], z["spectra"])

    def arrays(t: Templates) -> dict:
        return {
            "c": t.c_model,
            "R": t.R_canon_target,
            "voxel": t.voxel_m,
            "shape": np.asarray(t.shape),
            "angles": t.angles_rad,
            "spectra": t.spectra,
        }

    return cached_npz(cache_dir / f"{key}.npz", load, lambda: build_templates(model, cfg), arrays)


def load_or_build_face_templates(model: TargetModel, cfg: VoxelAcquisitionConfig, cache_dir: Path | None = None):
    """``plane_starts.build_face_templates`` for ``plane_faces``, cached beside the roll templates."""
    from algorithms.plane_starts import FaceTemplates, build_face_templates

    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    key = (
        f"face-templates-v{TEMPLATE_VERSION}-{mesh_hash(model)}-{cfg.n_rotations}-{cfg.plane_faces}"
        f"-{cfg.plane_pixels_per_radius:.6g}"
    )
    fields = [f.name for f in dataclasses.fields(FaceTemplates)]

    def load(z) -> FaceTemplates:
        v = {k: z[k] for k in fields}
        return FaceTemplates(**{**v, "pixel_m": float(v["pixel_m"]), "size": int(v["size"])})

    def build() -> FaceTemplates:
        return build_face_templates(model, cfg.plane_faces, cfg.n_rotations, cfg.plane_pixels_per_radius)

    return cached_npz(cache_dir / f"{key}.npz", load, build, lambda t: {k: getattr(t, k) for k in fields})


@ACQUISITION.register("pca_voxel")
class VoxelAcquisition:
    """PCA major axis + FFT correlation of binary voxel templates, refined and checked by ICP."""

    Config = VoxelAcquisitionConfig

    def __init__(
        self,
        config: VoxelAcquisitionConfig,
        model: TargetModel,
        icp: GridICP | None = None,
        cache_dir=None,
        intrinsics: CameraIntrinsics | None = None,
    ):
        self.cfg = config
        self.model = model
        if config.verify != "none" and intrinsics is None:
            raise ValueError(f"verify: {config.verify} needs the camera intrinsics")
        if config.occlusion_gate_factor > 0 and config.verify == "none":
            raise ValueError("occlusion_gate_factor needs a verify other than 'none' (the scorer's depth buffer)")
        self.scorer = SilhouetteScorer(model, intrinsics) if config.verify != "none" else None
        self.intr = intrinsics
        self._edge_scorer = None
        self.templates = load_or_build_templates(model, config, cache_dir)
        self.face_templates = load_or_build_face_templates(model, config, cache_dir) if config.plane_faces else None
        voxel = self.templates.voxel_m
        icp_cfg = GridICPConfig(
            error="point_to_plane",
            max_iterations=config.icp_iterations,
            max_gate_m=2.0 * voxel,
            min_inlier_fraction=0.0,
            max_points=config.icp_points,
            exact_iterations=config.icp_exact_iterations,
        )
        self.icp = GridICP(icp_cfg, model, grid=icp.grid if icp is not None else None, cache_dir=cache_dir)
        coarse = {"max_points": max(MIN_POINTS, config.coarse_points)}
        coarse["max_iterations"] = config.coarse_iterations or config.icp_iterations
        coarse_cfg = icp_cfg.model_copy(update=coarse)
        self.coarse_icp = GridICP(coarse_cfg, model, grid=self.icp.grid) if config.coarse_points else None

    def _refine(
        self,
        p: np.ndarray,
        inits: list[np.ndarray],
        keep: int,
        groups: list[tuple[int, int]] | None = None,
        distinct_from: list[np.ndarray] | None = None,
    ) -> list[PoseResult]:
        """ICP from every hypothesis (``track_many``); with ``coarse_points``, coarse to fine: all on
        that many points, then only the ``keep`` that bring the most points within the shared gate
        go on to ``icp_points`` from where the coarse pass ended, and only those are returned (the
        rest lost on the coarse pass and are not verified). With ``coarse_by_group`` and ``groups``
        (a label per hypothesis: its data axis and sign), the best of each group is kept before any
        second of a group. Measured (issue 9's note): at 250 coarse points it did not save a
        fresh-seed CI medium_approach run that re-acquired half turned, and at 500 it cost
        single-view success in ``benchmarks/acquisition.py`` (99 -> 89 %), so the default leaves
        it off. ``distinct_from``: a coarse result that ends within ``RIVAL_DISTANCE`` of one of these
        poses, or of one already kept, is not kept (the winner's moves that slide back to it would
        crowd out a half turn that ends elsewhere)."""
        if self.coarse_icp is None or len(inits) <= keep:
            return self.icp.track_many(p, inits)
        coarse = self.coarse_icp.track_many(p, inits)
        ok = [i for i, r in enumerate(coarse) if r.T_cam_target is not None]
        if not ok:
            return coarse
        sub = p[np.linspace(0, len(p) - 1, min(len(p), self.cfg.coarse_points)).astype(int)]
        scores = self.score_poses(sub, [coarse[i].T_cam_target for i in ok], None, silhouette=False)
        ranked = [ok[j] for j in np.argsort(scores, kind="stable")[::-1]]
        if distinct_from is not None:
            ranked = _distinct(ranked, [r.T_cam_target for r in coarse], list(distinct_from))
        best = _diverse(ranked, groups, keep) if groups is not None and self.cfg.coarse_by_group else ranked[:keep]
        return self.icp.track_many(p, [coarse[i].T_cam_target for i in sorted(best)])

    def acquire(
        self,
        cloud: SparseCloud | np.ndarray,
        image: np.ndarray | None = None,
        bit_depth: int = 12,
        hints: Sequence[np.ndarray] = (),
        hint_cloud: SparseCloud | np.ndarray | None = None,
    ) -> PoseResult:
        """Pose from the points (camera frame) with no prior; ``image`` (the left image, DN, of
        ``bit_depth`` bits) is used by ``verify`` other than ``none`` and ignored otherwise.
        ``hints``: poses (4, 4) from independent evidence (the visual target's dots), refined and
        scored beside the model's own hypotheses; a winner that one of them led to is exempt from
        ``min_range_radii`` (its roll and place along a face that overfills the view come from the
        dots, not from the silhouette and creases that can no longer tell them). ``hint_cloud``: the
        points the hints are refined on, the current frame's where ``cloud`` accumulates several
        (a hint is a pose of this frame; the accumulated points carry the model-free motion's errors:
        on mv_comms_interface_lowsun at 3.7 m ICP from a dots pose 0.4 deg off ended 32 deg off on them)."""
        t = StageTimer()
        p = cloud_points(cloud)
        if (few := too_few(p, t.ms)) is not None:
            return few
        if len(p) > self.cfg.max_points:
            keep = np.random.default_rng(self.cfg.seed).choice(len(p), self.cfg.max_points, replace=False)
            p = p[np.sort(keep)]
        with t("pca"):  # phase 1: major axis onto x
            c_data, R_data = pca_frame(p)
        with t("correlate"):  # phase 2: roll and translation by template correlation
            hyps = []
            for k in range(self.cfg.data_axes):  # the k-th principal axis of the data as the model's major
                perm = [k, (k + 1) % 3, (k + 2) % 3]  # a cyclic permutation: still a rotation
                hyps += self._hypotheses(p, c_data, R_data[perm], k)
            hyps += self._plane_hypotheses(p)
        with t("refine"):  # ICP from each peak; the most inliers wins
            results = self._refine(p, [T for T, _, _ in hyps], self.cfg.coarse_keep, [g for _, _, g in hyps])
            n_model = len(results)  # the hints go to the fine pass whatever the coarse one ranks
            if len(hints):
                q = cloud_points(hint_cloud) if hint_cloud is not None else p
                results += self._hinted(q if len(q) >= MIN_POINTS else p, [np.asarray(T, float) for T in hints])
            from_hints = [i for i in range(n_model, len(results)) if results[i].T_cam_target is not None]
        verified = self.scorer is not None and image is not None
        if verified:
            with t("verify"):  # what the camera would see under each hypothesis
                scores = self._verify(p, results, image, bit_depth)
            with t("half_turns"):  # the winner turned half round about its likely symmetries and slid
                k = int(np.argmax(scores))  # along the line of sight (depth_starts), scored too, in one batch
                if results[k].T_cam_target is not None:
                    T_k = results[k].T_cam_target
                    moves = self.half_turns(T_k, p) + self.depth_shifts(T_k)
                    moves = [T for T in moves if self._new(T, results)]
                    keep = max(1, self.cfg.coarse_keep // (2 if self.cfg.depth_starts else 3))
                    done = [r.T_cam_target for r in results if r.T_cam_target is not None]
                    moved = self._refine(p, moves, keep, distinct_from=done if self.cfg.depth_starts else None)
                    results, scores = results + moved, scores + self._verify(p, moved, image, bit_depth)
            if self.cfg.edge_polish:  # the best few refined on the image's edges too, and scored again
                with t("edge_polish"):
                    results, scores = self._edge_polished(p, results, scores, image, bit_depth)
        else:
            scores = [r.inlier_fraction if r.T_cam_target is not None else -1.0 for r in results]
        range_m = float(np.median(p[:, 2]))
        overfilled = verified and range_m < self.cfg.min_range_radii * self.model.bounding_radius_m
        if overfilled and from_hints:  # only the hints' evidence tells the poses of an overfilled view apart
            results, scores = [results[i] for i in from_hints], [scores[i] for i in from_hints]
        k = int(np.argmax(scores))
        best = results[k]
        if best.T_cam_target is None:
            return PoseResult(status=Status.NO_ESTIMATE, reason=best.reason, stage_ms=t.ms)
        rivals = _rivals(results, scores, k, self.cfg.rival_ratio, self.cfg.max_rivals) if verified else []
        conf = _confidence(results, scores, k, relative=verified)
        status, reason = Status.OK, ""
        if overfilled and not from_hints:
            status, reason = Status.REJECTED, f"at {range_m:.1f} m the target overfills the view: too close to verify"
        elif best.inlier_fraction < self.cfg.min_inlier_fraction:
            status, reason = Status.REJECTED, f"ICP inlier fraction {best.inlier_fraction:.2f} too low"
        elif conf < self.cfg.min_confidence:
            status, reason = Status.REJECTED, f"confidence {conf:.2f} below {self.cfg.min_confidence}"
        return dataclasses.replace(
            best,
            status=status,
            reason=reason,
            confidence=conf,
            stage_ms=t.ms,
            alternatives=tuple(results[i].T_cam_target for i in rivals),
        )

    def _edge_polished(
        self, p: np.ndarray, results: list[PoseResult], scores: list[float], image: np.ndarray, bit_depth: int
    ) -> tuple[list[PoseResult], list[float]]:
        """``results`` and ``scores`` with the best ``edge_polish`` hypotheses' poses refined on the
        points ``p`` and the image's edges (``refine_on_image``, kept where it lowers their joint
        cost) and scored again."""
        from algorithms.edge_refine import refine_on_image

        order = [int(i) for i in np.argsort(scores, kind="stable")[::-1] if results[i].T_cam_target is not None]
        results, scores = list(results), list(scores)
        for i in order[: self.cfg.edge_polish]:
            T0 = results[i].T_cam_target
            out = refine_on_image(T0, p, self.icp.grid, self.edge_scorer, self.intr, image, bit_depth)
            if out.kept:
                results[i] = dataclasses.replace(results[i], T_cam_target=out.T_cam_target)
                scores[i] = self._verify(p, [results[i]], image, bit_depth)[0]
        return results, scores

    def _hinted(self, p: np.ndarray, hints: list[np.ndarray]) -> list[PoseResult]:
        """The hints refined by ICP on the points ``p``, each held at its hint along the twists the
        points pin least (``hint_hold``, ``algorithms.degeneracy.held_pose``): a face that fills the
        view pins its depth and tilts, and the slide across it and the turn about its normal stay
        the dots'."""
        from algorithms.degeneracy import held_pose, surface_normals

        out = []
        for T_hint, r in zip(hints, self.icp.track_many(p, hints), strict=True):
            if r.T_cam_target is not None and self.cfg.hint_hold:
                q, n = surface_normals(self.icp.grid, p, r.T_cam_target)
                if len(q) >= MIN_POINTS:
                    r = dataclasses.replace(r, T_cam_target=held_pose(r.T_cam_target, T_hint, q, n, self.cfg.hint_hold))
            out.append(r)
        return out

    def _plane_hypotheses(self, p: np.ndarray) -> list[tuple[np.ndarray, float, tuple[int, int]]]:
        """``plane_faces``: the data's dominant plane (its normal towards the camera) laid on each
        of the model's largest face orientations, the roll about it and the translation from the
        2D face templates; none where the plane holds under ``plane_min_fraction`` of the points or (with
        ``plane_within_radii``) the points lie farther than that many bounding radii."""
        from algorithms.plane_starts import dominant_plane, face_hypotheses

        if self.face_templates is None or not len(self.face_templates.frames):
            return []
        range_m = float(np.median(p[:, 2]))
        if self.cfg.plane_within_radii and range_m >= self.cfg.plane_within_radii * self.model.bounding_radius_m:
            return []
        tol_m = self.cfg.plane_tol_frac * range_m
        normal, fraction, centre = dominant_plane(p, tol_m, np.random.default_rng(self.cfg.seed))
        if fraction < self.cfg.plane_min_fraction:
            return []
        hyps = face_hypotheses(
            p, normal, centre, tol_m, self.face_templates, self.cfg.plane_per_face, self.cfg.fft_workers
        )
        if len(hyps) > self.cfg.plane_keep:  # the best by shared-gate inliers at the start, before any ICP
            sub = p[np.linspace(0, len(p) - 1, min(len(p), 300)).astype(int)]
            scores = self.score_poses(sub, [T for T, _, _ in hyps], None, silhouette=False)
            hyps = [hyps[i] for i in np.argsort(scores, kind="stable")[::-1][: self.cfg.plane_keep]]
        return [(T, c, (3 + f, 0)) for T, c, f in hyps]

    def _hypotheses(
        self, p: np.ndarray, c_data: np.ndarray, R_data: np.ndarray, axis: int = 0
    ) -> list[tuple[np.ndarray, float, tuple[int, int]]]:
        """Pose hypotheses from the correlation peaks: the same number for each sign of the major
        axis (a view of one face often fits both), distinct in roll (non-maximum suppression). Each
        comes with its group, (``axis``: the data axis taken as the major one, the sign)."""
        tp = self.templates
        n_roll = len(tp.angles_rad)
        per_sign = max(1, self.cfg.n_hypotheses // 2)
        out = []
        for sign, flip in enumerate((np.eye(3), np.diag([-1.0, -1.0, 1.0]))):  # both signs of the major axis
            R_cd = flip @ R_data  # camera -> data canonical
            D = sfft.rfftn(voxelize((p - c_data) @ R_cd.T, tp.voxel_m, tp.shape)).astype(np.complex64)
            corr = sfft.irfftn(tp.spectra * D[None], s=tp.shape, axes=(1, 2, 3), workers=self.cfg.fft_workers)
            flat = corr.reshape(n_roll, -1)
            j_best = np.argmax(flat, axis=1)
            score = flat[np.arange(n_roll), j_best]
            chosen: list[int] = []
            for j in np.argsort(-score):
                if all(min(abs(j - k), n_roll - abs(j - k)) >= 2 for k in chosen):
                    chosen.append(int(j))
                if len(chosen) == per_sign:
                    break
            for j in chosen:
                dims = np.asarray(tp.shape)
                s = (np.array(np.unravel_index(j_best[j], tp.shape)) + dims // 2) % dims - dims // 2
                R = R_cd.T @ rot_x(tp.angles_rad[j]) @ tp.R_canon_target
                t = c_data + R_cd.T @ (s * tp.voxel_m) - R @ tp.c_model
                out.append((se3.make_T(R, t), float(score[j]), (axis, sign)))
        return out

    def half_turns(
        self, T_cam_target: np.ndarray, points: np.ndarray, through_points: bool = False
    ) -> list[np.ndarray]:
        """The pose turned 180 deg about the line of sight through the points' centroid (camera
        frame) and about each of the model's principal axes through its centroid (target frame):
        the turns under which one view of a near-symmetric target fits its points almost as well.
        ``through_points``: also about each principal axis through the points' centroid, which
        reaches a pose that put the seen part on the other end of the model (1.5 m off on a
        full_approach run that tracked a half turn from 13 m)."""
        c = points.mean(axis=0)
        u = c / np.linalg.norm(c)
        out = [_half_turn(u, c) @ T_cam_target]
        m = self.templates.c_model
        c_target = se3.transform_points(se3.invert(T_cam_target), c[None])[0]
        for axis in self.templates.R_canon_target:
            out.append(T_cam_target @ _half_turn(axis, m))
            if through_points:
                out.append(T_cam_target @ _half_turn(axis, c_target))
        return out

    def depth_shifts(self, T_cam_target: np.ndarray) -> list[np.ndarray]:
        """The pose moved by +-1..``depth_starts`` steps of ``depth_step_frac`` x the model's radius
        along the line of sight through the model's centroid. Measured on mv_radarsat_rbar_sun70
        (the camera looking down the bus): accepted poses within 2 deg but 0.2-1.0 m deep along the
        bus, which the silhouette at the truth beat (0.80 against 0.55) but no hypothesis reached."""
        c = se3.transform_points(T_cam_target, self.templates.c_model[None])[0]
        u = c / np.linalg.norm(c)
        step = self.cfg.depth_step_frac * self.model.bounding_radius_m
        out = []
        for k in range(1, self.cfg.depth_starts + 1):
            for sign in (1.0, -1.0):
                T = T_cam_target.copy()
                T[:3, 3] += sign * k * step * u
                out.append(T)
        return out

    @staticmethod
    def _new(T: np.ndarray, results: list[PoseResult]) -> bool:
        """Whether ``T`` is farther than ``RIVAL_DISTANCE`` from every refined pose (a half turn that
        lands on a hypothesis already refined would converge where that one did)."""
        return all(r.T_cam_target is None or se3.pose_distance(T, r.T_cam_target) > RIVAL_DISTANCE for r in results)

    def _verify(self, p: np.ndarray, results: list[PoseResult], image: np.ndarray, bit_depth: int) -> list[float]:
        """Per hypothesis: ``score_poses`` (-1 for a hypothesis without a pose)."""
        poses = [r.T_cam_target for r in results if r.T_cam_target is not None]
        edges = self.cfg.verify == "silhouette_edges"
        it = iter(self.score_poses(p, poses, image, edges=edges, bit_depth=bit_depth))
        return [next(it) if r.T_cam_target is not None else -1.0 for r in results]

    def score_poses(
        self,
        points: np.ndarray,
        poses: list[np.ndarray],
        image: np.ndarray | None,
        silhouette: bool = True,
        edges: bool = False,
        bit_depth: int = 12,
    ) -> list[float]:
        """What the camera would see under each pose (4, 4): the fraction of the points (N, 3),
        camera frame, within one shared, range-scaled gate of the model (with an image and
        ``occlusion_gate_factor``, and not ``hidden`` by the model at that pose), times (``silhouette``)
        the IoU of the model's silhouette with the left image's lit pixels (``verify: silhouette``)
        and times (``edges``) the crease score of ``algorithms.edge_verification`` (1 - the
        chamfer distance of the model's visible creases to the image's edges over its 6 px cap)."""
        p = cloud_points(points)
        range_m = float(np.median(p[:, 2]))
        gate = max(self.cfg.shared_gate_min_m, self.cfg.shared_gate_fraction * range_m)
        lit = self.scorer.lit(image, range_m) if silhouette else None
        dist = self.edge_scorer.distance_map(image, bit_depth) if edges and image is not None else None
        occlusion = self.cfg.occlusion_gate_factor > 0 and self.scorer is not None and image is not None
        K, size = self.scorer.working(range_m) if occlusion else (None, None)
        out = []
        for T in poses:
            p_target = se3.transform_points(se3.invert(T), p)
            q, _, inside = self.icp.grid.lookup(p_target)
            inlier = inside & (norm3(q - p_target) < gate)
            depth = self.scorer.depth_buffer(T, K, size) if occlusion else None
            if depth is not None:  # near a model surface that the model itself hides from the camera: no inlier
                inlier &= ~_behind(p, depth, K, self.cfg.occlusion_gate_factor * gate)
            s = float(np.mean(inlier))
            if silhouette:  # the depth buffer covers the silhouette's pixels at the same resolution
                s *= self.scorer.iou(T, lit) if depth is None else self.scorer.iou_of(np.isfinite(depth), lit)
            if dist is not None:
                s *= self.edge_scorer.score(T, dist)
            out.append(s)
        return out

    def hidden(self, points: np.ndarray, T_cam_target: np.ndarray, range_m: float, tol_m: float) -> np.ndarray:
        """Per point (N, 3), camera frame: it lies more than ``tol_m`` behind the model's visible
        surface at its pixel (``SilhouetteScorer.depth_buffer`` at the working resolution of
        ``range_m``), so the camera could not have seen it were the target at ``T_cam_target``
        (bool (N,); False where no model surface covers the pixel)."""
        K, size = self.scorer.working(range_m)
        return _behind(points, self.scorer.depth_buffer(T_cam_target, K, size), K, tol_m)

    @property
    def edge_scorer(self):
        """The crease scorer, built on first use (sampling the model's edges takes a few ms)."""
        if self._edge_scorer is None:
            from algorithms.edge_verification import EdgeScorer

            self._edge_scorer = EdgeScorer(self.model, self.intr)
        return self._edge_scorer


def _behind(points: np.ndarray, depth: np.ndarray, K: np.ndarray, tol_m: float) -> np.ndarray:
    """Per point (N, 3), camera frame: more than ``tol_m`` behind ``depth`` (h, w; m, inf where
    empty) at the pixel it projects to under ``K`` (3, 3); False outside the image."""
    h, w = depth.shape
    z = points[:, 2]
    uv = (points @ K.T)[:, :2] / np.where(z > 0, z, np.inf)[:, None]
    u, v = np.rint(uv[:, 0]).astype(np.int64), np.rint(uv[:, 1]).astype(np.int64)
    ok = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    out = np.zeros(len(points), bool)
    out[ok] = z[ok] > depth[v[ok], u[ok]] + tol_m
    return out


def _confidence(results: list[PoseResult], scores: list[float], k: int, relative: bool = False) -> float:
    """The winner's score scaled down when another hypothesis that ends at a different pose scores
    almost as well: full at a margin of 0.2 (``relative``: of 20 % of the winner's score, and the
    winner's ICP inlier fraction in place of its score), half at none. Rivals handed on as
    alternatives count too: a low margin means more data is needed before tracking starts (measured:
    discounting them accepted poor far-range acquisitions that lost track, e.g. 0.90 -> 0.68 of
    frames with a pose on one CI medium approach)."""
    best = results[k]
    rivals = [
        scores[i]
        for i, r in enumerate(results)
        if i != k and r.T_cam_target is not None and se3.pose_distance(r.T_cam_target, best.T_cam_target) > 0.1
    ]
    if not rivals:
        margin = 1.0
    elif relative:
        margin = float(np.clip((scores[k] - max(rivals)) / max(0.2 * scores[k], 1e-9), 0.0, 1.0))
    else:
        margin = float(np.clip((scores[k] - max(rivals)) / 0.2, 0.0, 1.0))
    base = best.inlier_fraction if relative else scores[k]
    return float(base * (0.5 + 0.5 * margin))


def _diverse(ranked: list[int], groups: list, keep: int) -> list[int]:
    """``keep`` of the indices ``ranked`` best first: the best of each group first, then the next
    best overall."""
    firsts, seen = [], set()
    for i in ranked:
        if groups[i] not in seen:
            seen.add(groups[i])
            firsts.append(i)
    rest = [i for i in ranked if i not in firsts]
    chosen = set((firsts + rest)[:keep])
    return [i for i in ranked if i in chosen]


def _distinct(ranked: list[int], poses: list[np.ndarray], taken: list[np.ndarray]) -> list[int]:
    """The indices ``ranked`` (best first) whose pose is farther than ``RIVAL_DISTANCE`` from every
    pose in ``taken`` and from every better one kept."""
    out = []
    for i in ranked:
        if all(se3.pose_distance(poses[i], T) > RIVAL_DISTANCE for T in taken):
            out.append(i)
            taken = [*taken, poses[i]]
    return out


def _half_turn(axis: np.ndarray, through: np.ndarray) -> np.ndarray:
    """(4, 4): 180 deg about the unit ``axis`` through the point ``through``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    R = 2.0 * np.outer(a, a) - np.eye(3)
    return se3.make_T(R, through - R @ through)


RIVAL_DISTANCE = 0.3  # m + rad: alternatives this far from the winner and from each other


def _rivals(results: list[PoseResult], scores: list[float], k: int, ratio: float, n: int) -> list[int]:
    """Indices of the runner-up poses, best first: distinct from the winner and from each other,
    scoring at least ``ratio`` of the winner."""
    out: list[int] = []
    for i in (int(j) for j in np.argsort(scores)[::-1]):
        T = results[i].T_cam_target
        if len(out) == n or scores[i] < ratio * scores[k]:
            break
        if i == k or T is None:
            continue
        if all(se3.pose_distance(T, results[j].T_cam_target) > RIVAL_DISTANCE for j in [k, *out]):
            out.append(i)
    return out
