"""Off-line structures over the target model: dense surface samples and the closest-point grid.

The grid is the seed's precomputed closest-point map (a distance-transform feature map): every cell
of a box around the model stores the dense surface sample closest to its centre and the few
triangles closest to it. On-line, a closest point is one array lookup; the final exact pass projects
each point onto its cell's candidate triangles, so the grid's quantisation does not bias the pose.
Grids are cached on disk, keyed by the mesh hash and the grid parameters.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.core.geometry import closest_points_on_triangles, sample_triangles
from harness.core.npzcache import cached_npz
from harness.core.types import TargetModel

GRID_VERSION = 2


def mesh_hash(model: TargetModel) -> str:
    h = hashlib.sha256()
    h.update(model.vertices_m.astype(np.float64).tobytes())
    h.update(model.faces.astype(np.int64).tobytes())
    return h.hexdigest()[:16]


def sample_surface(model: TargetModel, spacing_m: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted random samples about ``spacing_m`` apart: points (M, 3) and their triangle (M,)."""
    tri = model.triangles_m
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    n = int(np.ceil(area.sum() / spacing_m**2))
    pts, face = sample_triangles(tri, n, np.random.default_rng(seed))
    return np.vstack([pts, model.vertices_m]), np.concatenate([face, _vertex_faces(model)])


def _vertex_faces(model: TargetModel) -> np.ndarray:
    """One face per vertex, so that corners are represented exactly."""
    out = np.zeros(len(model.vertices_m), dtype=np.int64)
    out[model.faces.ravel()] = np.repeat(np.arange(len(model.faces)), 3)
    return out


def face_normals(model: TargetModel) -> np.ndarray:
    tri = model.triangles_m
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-15)


@dataclass(frozen=True)
class ClosestPointGrid:
    """Dense grid over the model's box (target frame): per cell a closest sample and K candidate faces."""

    origin_m: np.ndarray  # (3,) centre of cell (0, 0, 0)
    cell_m: float
    shape: tuple[int, int, int]
    seed_of_cell: np.ndarray  # (nx*ny*nz,) nearest occupied ("seed") cell
    sample_of_seed: np.ndarray  # (S,) index into points: the sample nearest the seed cell's centre
    faces_of_seed: np.ndarray  # (S, K) candidate triangles for the exact pass
    points_m: np.ndarray  # (M, 3) dense samples
    normals: np.ndarray  # (M, 3) their face normals
    face_of_sample: np.ndarray  # (M,) the face each sample lies on
    triangles_m: np.ndarray  # (F, 3, 3)

    def __post_init__(self) -> None:
        # flattened tables for the on-line loop, one gather per lookup, over the grid padded by one
        # cell on every side: a padding cell repeats its nearest grid cell (where a point outside the
        # grid is clamped to) and is marked outside, so that a lookup clamps once and reads
        # "inside" from a table (``cells``: 0.6x the time of six comparisons at 2000 points)
        def padded(table: np.ndarray) -> np.ndarray:
            return np.pad(table.reshape(self.shape), 1, mode="edge").ravel()

        sample = self.sample_of_seed[self.seed_of_cell].astype(np.int32)
        one_face = np.all(self.faces_of_seed == self.faces_of_seed[:, :1], axis=1)  # no other face nearby
        object.__setattr__(self, "_seed_of_cell", padded(self.seed_of_cell.astype(np.int32)))
        object.__setattr__(self, "_sample_of_cell", padded(sample))
        object.__setattr__(self, "_face_of_cell", padded(self.face_of_sample[sample].astype(np.int32)))
        object.__setattr__(self, "_one_face_cell", padded(one_face[self.seed_of_cell]))
        inside = np.pad(np.ones(self.shape, bool), 1, constant_values=False).ravel()
        object.__setattr__(self, "_inside_cell", inside)
        n_j, n_k = self.shape[1] + 2, self.shape[2] + 2
        strides = np.array([n_j * n_k, n_k, 1], dtype=float)
        object.__setattr__(self, "_strides", strides)
        object.__setattr__(self, "_offset", float(strides.sum()))  # grid cell (0, 0, 0) in the padded grid
        object.__setattr__(self, "_last", np.array(self.shape, dtype=float))  # the far padding cell
        object.__setattr__(self, "_pn", np.hstack([self.points_m, self.normals]))

    def cells(self, p_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell index (N,) of each point in the padded tables, and whether it lies inside the
        grid. ``cells_reference`` is the same without the padding."""
        ijk = np.rint((p_m - self.origin_m) * (1.0 / self.cell_m))
        np.fmax(ijk, -1.0, out=ijk)  # fmax, fmin: a NaN goes to the padding (outside)
        np.fmin(ijk, self._last, out=ijk)
        cell = (ijk @ self._strides + self._offset).astype(np.intp)  # exact: integers far below 2**53
        return cell, self._inside_cell.take(cell)

    def cells_reference(self, p_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat index (N,) into the unpadded grid of each point's cell (i, j, k), clamped to the
        grid, and whether it lies inside the grid: what ``cells`` finds in the padded tables."""
        with np.errstate(invalid="ignore"):  # a NaN casts to the lowest integer: outside, clamped to 0
            ijk = np.rint((p_m - self.origin_m) * (1.0 / self.cell_m)).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < np.array(self.shape)), axis=1)
        ijk = np.clip(ijk, 0, np.array(self.shape) - 1)
        return np.ravel_multi_index(ijk.T, self.shape), inside

    def lookup(self, p_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Grid closest points (N, 3), their normals (N, 3) and the inside mask (N,)."""
        cell, inside = self.cells(p_m)
        pn = np.take(self._pn, np.take(self._sample_of_cell, cell), axis=0)  # take: 3x a fancy index's speed
        return pn[:, :3], pn[:, 3:], inside

    def exact(self, p_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact closest points on the cell's candidate triangles: points, normals, inside, faces.

        Fast path: project onto each candidate's plane; when a projection falls inside its triangle
        and no other candidate can be closer, that is the answer. The rest go through the full
        point-triangle test (``harness.core.geometry``, the reference).
        """
        cell, inside = self.cells(p_m)
        faces = np.take(self.faces_of_seed, np.take(self._seed_of_cell, cell), axis=0)  # (N, K)
        fp = _face_planes(self)
        n = np.take(fp.normal, faces, axis=0)  # (N, K, 3)
        rel = p_m[:, None, :] - np.take(fp.v0, faces, axis=0)
        pd = np.einsum("nki,nki->nk", rel, n)
        proj = rel - pd[..., None] * n  # relative to v0
        e = np.einsum("nkji,nki->nkj", np.take(fp.edge_n, faces, axis=0), proj) - np.take(fp.edge_off, faces, axis=0)
        in_tri = np.all(e >= -1e-12, axis=2)
        apd = np.abs(pd)
        d_in = np.where(in_tri, apd, np.inf)
        k = np.argmin(d_in, axis=1)
        rows = np.arange(len(p_m))
        best = d_in[rows, k]
        q = p_m - pd[rows, k, None] * n[rows, k]
        f = faces[rows, k]
        hard = np.flatnonzero(np.any(~in_tri & (apd < best[:, None]), axis=1))
        if len(hard):
            qh = closest_points_on_triangles(p_m[hard, None, :], self.triangles_m[faces[hard]])
            kh = np.argmin(np.sum((qh - p_m[hard, None, :]) ** 2, axis=2), axis=1)
            q[hard] = qh[np.arange(len(hard)), kh]
            f[hard] = faces[hard, kh]
        return q, fp.normal[f], inside, f

    def exact_fast(self, p_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``exact`` at a fraction of the cost: a point in a cell with a single candidate face is
        projected onto that face; points in cells near several faces, or that fall outside the face,
        take the full candidate search. A compiled loop (``closest_kernels``); ``exact_fast_numpy``
        is the same in array calls."""
        from algorithms.closest_kernels import exact_fast_kernel

        cell, inside = self.cells(p_m)
        fp = _face_planes(self)
        q, n, f = exact_fast_kernel(
            np.ascontiguousarray(p_m, dtype=float),
            cell,
            self._face_of_cell,
            self._one_face_cell,
            self._seed_of_cell,
            self.faces_of_seed,
            fp.normal,
            fp.v0,
            fp.edge_n,
            fp.edge_off,
            fp.triangles,
        )
        return q, n, inside, f

    def exact_fast_numpy(self, p_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``exact_fast`` in numpy array calls (its reference)."""
        cell, inside = self.cells(p_m)
        f = np.take(self._face_of_cell, cell)
        q, n, outside = self._project(p_m, f)
        hard = np.flatnonzero(outside | ~self._one_face_cell[cell])
        if len(hard):
            qh, nh, _, fh = self.exact(p_m[hard])
            q[hard], n[hard], f[hard] = qh, nh, fh
        return q, n, inside, f

    def _project(self, p_m: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Projection onto each face's plane, its normal, and whether it fell outside the triangle."""
        fp = _face_planes(self)
        n, v0 = np.take(fp.normal, faces, axis=0), np.take(fp.v0, faces, axis=0)
        rel = p_m - v0
        pd = np.einsum("ni,ni->n", rel, n)
        q = p_m - pd[:, None] * n
        e = np.einsum("nji,ni->nj", np.take(fp.edge_n, faces, axis=0), q - v0) - np.take(fp.edge_off, faces, axis=0)
        return q, n, np.any(e < -1e-12, axis=1)

    def on_faces(self, p_m: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact closest points (N, 3) on the given faces (N,) and those faces' normals.

        Projection onto the face's plane where it falls inside the triangle, the full
        point-triangle test elsewhere. A compiled loop; ``on_faces_numpy`` is its reference.
        """
        from algorithms.closest_kernels import on_faces_kernel

        fp = _face_planes(self)
        return on_faces_kernel(
            np.ascontiguousarray(p_m, dtype=float), faces, fp.normal, fp.v0, fp.edge_n, fp.edge_off, fp.triangles
        )

    def on_faces_numpy(self, p_m: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``on_faces`` in numpy array calls (its reference)."""
        q, n, outside = self._project(p_m, faces)
        out = np.flatnonzero(outside)
        if len(out):
            q[out] = closest_points_on_triangles(p_m[out], self.triangles_m[faces[out]])
        return q, n


@dataclass(frozen=True)
class _FacePlanes:
    v0: np.ndarray  # (F, 3)
    normal: np.ndarray  # (F, 3)
    edge_n: np.ndarray  # (F, 3, 3) in-plane inward normals of the three edges
    edge_off: np.ndarray  # (F, 3) offsets so that inside means edge_n . (p - v0) >= edge_off
    triangles: np.ndarray  # (F, 3, 3) C-contiguous, for the compiled kernels


def _face_planes(g: ClosestPointGrid) -> _FacePlanes:
    """The grid's face planes, built on first use and kept on the grid itself (a cache keyed by
    ``id()`` went stale when a freed mesh's address was re-used)."""
    planes = g.__dict__.get("_planes")
    if planes is None:
        t = g.triangles_m
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        twice_area = np.linalg.norm(n, axis=1)
        n /= np.maximum(twice_area, 1e-15)[:, None]
        en, off = np.empty((len(t), 3, 3)), np.empty((len(t), 3))
        for j in range(3):
            a, b = t[:, j], t[:, (j + 1) % 3]
            en[:, j] = np.cross(n, b - a)
            off[:, j] = np.einsum("fi,fi->f", en[:, j], a - t[:, 0])
        off[twice_area < 1e-12] = np.inf  # degenerate faces always take the full test
        planes = _FacePlanes(t[:, 0].copy(), n, en, off, np.ascontiguousarray(t, dtype=float))
        object.__setattr__(g, "_planes", planes)
    return planes


def build_grid(model: TargetModel, cell_m: float, padding_m: float, k_faces: int = 6) -> ClosestPointGrid:
    """Build the grid with a Euclidean distance transform (prefer ``load_or_build_grid``).

    Cells that contain surface samples are seeds; each keeps its sample nearest the cell centre and
    up to ``k_faces`` distinct faces sampled inside it. Every other cell points at its nearest seed
    cell (``scipy.ndimage.distance_transform_edt`` with indices).
    """
    from scipy.ndimage import distance_transform_edt

    pts, face = sample_surface(model, cell_m / 3.0)
    lo = model.vertices_m.min(axis=0) - padding_m
    hi = model.vertices_m.max(axis=0) + padding_m
    shape = tuple(int(x) for x in np.ceil((hi - lo) / cell_m) + 1)
    # each sample belongs to the 8 cells whose centres surround it, so a point within half a cell
    # of a sample always finds that sample's face among its cell's candidates
    base = np.floor((pts - lo) / cell_m).astype(np.int64)
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    ijk = np.clip((base[:, None, :] + corners[None]).reshape(-1, 3), 0, np.array(shape) - 1)
    owner = np.repeat(np.arange(len(pts)), 8)
    cell = (ijk[:, 0] * shape[1] + ijk[:, 1]) * shape[2] + ijk[:, 2]
    d_centre = np.linalg.norm(pts[owner] - (lo + ijk * cell_m), axis=1)
    order = np.lexsort((d_centre, cell))
    cell_s, face_s = cell[order], face[owner[order]]
    first = np.r_[True, cell_s[1:] != cell_s[:-1]]
    seed_cells = cell_s[first]
    rep_sample = owner[order[first]]
    # up to K distinct faces per seed cell, those with the samples nearest the centre first
    _, uniq = np.unique(cell_s * (len(model.faces) + 1) + face_s, return_index=True)
    new_face = np.zeros(len(cell_s), bool)
    new_face[uniq] = True
    new_face &= ~first
    seed_id = np.cumsum(first) - 1
    faces = np.repeat(face_s[first][:, None], k_faces, axis=1).astype(np.int32)
    j = np.flatnonzero(new_face)
    sid = seed_id[j]
    rank = np.arange(len(j)) - np.searchsorted(sid, sid) + 1  # 1, 2, ... within each seed cell
    keep = rank < k_faces
    faces[sid[keep], rank[keep]] = face_s[j[keep]]
    occupied = np.zeros(int(np.prod(shape)), bool)
    occupied[seed_cells] = True
    idx = distance_transform_edt(~occupied.reshape(shape), return_distances=False, return_indices=True)
    nearest = ((idx[0] * shape[1] + idx[1]) * shape[2] + idx[2]).ravel()
    seed_of = np.full(int(np.prod(shape)), -1, dtype=np.int64)
    seed_of[seed_cells] = np.arange(len(seed_cells))
    fn = face_normals(model)
    return ClosestPointGrid(
        lo,
        float(cell_m),
        shape,
        seed_of[nearest].astype(np.int32),
        rep_sample,
        faces,
        pts,
        fn[face],
        face.astype(np.int32),
        model.triangles_m,
    )


def default_cache_dir() -> Path:
    return Path(os.environ.get("PROXBENCH_CACHE", "cache")) / "models"


def load_or_build_grid(
    model: TargetModel, cell_m: float, padding_m: float, cache_dir: Path | None = None
) -> ClosestPointGrid:
    """The grid for this mesh and these parameters, from the disk cache when it is there."""
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    key = f"grid-v{GRID_VERSION}-{mesh_hash(model)}-{cell_m:.6g}-{padding_m:.6g}"
    names = ("seed_of_cell", "sample_of_seed", "faces_of_seed", "points_m", "normals", "face_of_sample")

    def load(z) -> ClosestPointGrid:
        shape = tuple(int(x) for x in z["shape"])
        return ClosestPointGrid(z["origin_m"], float(z["cell_m"]), shape, *(z[k] for k in names), model.triangles_m)

    def arrays(g: ClosestPointGrid) -> dict:
        return {"origin_m": g.origin_m, "cell_m": g.cell_m, "shape": np.array(g.shape)} | {
            k: getattr(g, k) for k in names
        }

    return cached_npz(cache_dir / f"{key}.npz", load, lambda: build_grid(model, cell_m, padding_m), arrays)
