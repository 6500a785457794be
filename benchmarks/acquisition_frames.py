"""Acquisition on rendered frames: one attempt on every medium-range frame of the untuned views
(``scenarios/suites/medium_views.yaml``) from the first frame where the target fills >= 5 % of
the left image, each judged after the polish that precedes tracking (ICP on the frame's cloud, then the edge
refinement ``MediumRange.refine_pose`` where the variant has ``edge_refine``; within 3 deg and 1 %
of range, issue 9), with its time.

Per scene the frames go through the pipeline's own medium-range stages in order (stereo, then the
model-free motion's accumulation, as ``algorithms.medium.MediumRange`` runs them), and every frame
that the motion stage passes is given an attempt (``acquire`` on the accumulated points and the
left image, then ``track`` on the frame's cloud and ``refine_pose``), whatever earlier attempts did: a pipeline would
stop at the first accepted one. A rejected attempt counts as a failure. The fill is the share of
the image inside the convex hull of the model's projected vertices (the truth pose), medium range
is 20 m to 2 m. ``in_view`` is the share of the model's silhouette at the truth inside the left image
(``algorithms.medium.view_fraction``); the figures are also given by it: close in, a large target
overfills the view, and what is left in it may not fix the pose.

With the variant's ``supervisor.acquire_hints_within_m``, an attempt within that depth (the frame's
stereo points' median) is also given the visual target's pose from a whole-image search of the frame
as a hint (``Pipeline.acquisition_hints``, its time counted in the attempt's); the column ``hinted``
says which were.

``--pipeline`` judges instead the acquisition as the pipeline runs it: from each start frame a
fresh pipeline (``Pipeline.reset``: medium range, short range and the supervisor) stepped on to its
first pose (``pipeline_attempts``; time is then the whole start, every frame's stereo included; the
first pose may be the short range's where the supervisor has it run, within ``sr_max_m``).

``--seeds 0 1 2`` runs every scene once per seed, the seed given to the two sampling stages (the motion
stage's RANSAC and the acquisition's subsampling and plane fit; the variant's own seeds otherwise), and
prints each seed's figures and their spread: one start's outcome can turn on its random draws, so a
difference of a few starts between two variants is only a difference where it exceeds that spread.
``--jobs N`` runs N scenes (or scene-seed pairs) at once in separate processes (their times are then no
figure: each process has the machine's cores to share).

    .venv/bin/python benchmarks/acquisition_frames.py [--suite medium_views] [--variant default] [--every 1]
        [--pipeline] [--seeds 0 1 2] [--jobs 2] [--out rows.csv]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from algorithms.medium import view_fraction
from harness import render_job
from harness.core.estimates import Status
from harness.core.seqlayout import SequenceReader
from harness.experiment import build_pipeline, load_variant_or_fail
from harness.results_cli import load_suite
from metrics.pose import rotation_error_deg, translation_error_m

MIN_FILL, MEDIUM_M = 0.05, (2.0, 20.0)
HORIZON = 16  # frames a --pipeline start may take to its first pose


def fill_fraction(model_vertices_m: np.ndarray, T_cam_target: np.ndarray, intr) -> float:
    """Share of the image inside the convex hull of the model's vertices projected at the pose."""
    import cv2

    p = model_vertices_m @ T_cam_target[:3, :3].T + T_cam_target[:3, 3]
    p = p[p[:, 2] > 1e-3]
    if len(p) < 3:
        return 0.0
    uv = intr.project(p).astype(np.float32)
    hull = cv2.convexHull(uv)
    img = np.zeros((intr.height_px, intr.width_px), np.uint8)
    cv2.fillConvexPoly(img, np.round(hull).astype(np.int32), 1)
    return float(img.mean())


def reseeded(variant, seed: int | None):
    """The variant with ``seed`` as the seed of its motion and acquisition stages (unchanged for None)."""
    if seed is None:
        return variant
    stages = {k: getattr(variant, k) for k in ("motion", "acquisition")}
    update = {k: c.model_copy(update={"config": {**c.config, "seed": seed}}) for k, c in stages.items()}
    return variant.model_copy(update=update)


def _scene(entry: dict, variant: str | None, cache: Path, seed: int | None = None):
    """(the prepared scenario, its rendered sequence, a medium range built for it)."""
    sc = render_job.prepare(entry["scenario"], entry.get("overrides") or {})
    seq = SequenceReader(render_job.render(sc, cache, progress=False).path)
    v = reseeded(load_variant_or_fail(variant or entry.get("variant", "default")), seed)
    return sc, seq, build_pipeline(v, sc.model, seq.rig, cache)


def _judged(T: np.ndarray, T_true: np.ndarray, range_m: float) -> dict:
    """The pose's errors and its success (within 3 deg and 1 % of range, issue 9)."""
    r = float(rotation_error_deg(T[None], T_true[None])[0])
    t = float(100 * translation_error_m(T[None], T_true[None])[0] / range_m)
    return {"r_err_deg": r, "t_err_pct": t, "success": bool(r <= 3.0 and t <= 1.0)}


def attempts(name: str, entry: dict, variant: str | None, cache: Path, every: int, seed=None) -> list[dict]:
    """One acquisition attempt on every ``every``-th eligible frame (module docstring)."""
    sc, seq, pipe = _scene(entry, variant, cache, seed)
    medium, verts, rows, started = pipe.medium, sc.model.vertices_m, [], False
    for i in range(len(seq)):
        truth = seq.truth(i)
        started = started or fill_fraction(verts, truth.T_left_target, seq.rig.left) >= MIN_FILL
        frame = seq.frame(i)
        cloud = medium.stereo.compute(frame)
        if not cloud.ok:
            continue
        mot = medium.motion.update(frame, cloud)
        medium_range = MEDIUM_M[0] <= truth.range_m <= MEDIUM_M[1]
        if not (started and medium_range and mot.ok and mot.n_frames >= medium.cfg.motion_frames and i % every == 0):
            continue
        t0 = time.perf_counter()
        hints, _ = pipe.acquisition_hints(frame, float(np.median(cloud.points_cam_m[:, 2])))
        acq = medium.acquirer.acquire(mot.points_cam_m, frame.left, frame.bit_depth, hints=hints, hint_cloud=cloud)
        dt = time.perf_counter() - t0
        row = {"scene": name, "frame": i, "range_m": truth.range_m, "attempt_s": dt, "accepted": acq.ok}
        row |= {"hinted": bool(hints), "in_view": view_fraction(medium.view_scorer, truth.T_left_target)}
        row |= {"reason": acq.reason, "confidence": acq.confidence, "n_points": len(mot.points_cam_m)}
        if acq.ok:  # polished as the pipeline does: ICP on this frame, then the edge refinement (edge_refine)
            res = medium.polish_acquired(cloud, acq.T_cam_target, hints, {})
            T = medium.refine_pose(frame, cloud, res.T_cam_target) if res.ok else acq.T_cam_target
        row |= _judged(T, truth.T_left_target, truth.range_m) if acq.ok else {"success": False}
        rows.append(row)
    return rows


def pipeline_attempts(
    name: str, entry: dict, variant: str | None, cache: Path, every: int, seed: int | None = None
) -> list[dict]:
    """``--pipeline``: from every ``every``-th eligible frame, the pipeline started afresh
    (``Pipeline.reset``: a cold stereo window, the supervisor in its first state) and stepped on until
    its first pose, which is judged: the acquisition as the pipeline runs it (motion accumulated, the
    attempt with its hints, rival hypotheses decided over the next frames, the flip watch, the short
    range where the supervisor runs it), with the frames and seconds it took and its ``source``.
    A start that gives no pose within ``HORIZON`` frames or before 2 m counts as a failure."""
    sc, seq, pipe = _scene(entry, variant, cache, seed)
    rows, started = [], False
    for i in range(len(seq)):
        truth = seq.truth(i)
        started = started or fill_fraction(sc.model.vertices_m, truth.T_left_target, seq.rig.left) >= MIN_FILL
        if not (started and MEDIUM_M[0] <= truth.range_m <= MEDIUM_M[1] and i % every == 0):
            continue
        pipe.reset()
        pipe.medium.prev_t_s = None  # no previous frame: the first pose's predictor starts without a velocity
        row = {"scene": name, "frame": i, "range_m": truth.range_m, "accepted": False, "success": False}
        row["in_view"] = view_fraction(pipe.medium.view_scorer, truth.T_left_target)
        t0 = time.perf_counter()
        for j in range(i, min(len(seq), i + HORIZON)):
            truth_j = seq.truth(j)
            if truth_j.range_m < MEDIUM_M[0]:
                break
            est = pipe.step(seq.frame(j))
            if est.status == Status.OK and est.T_cam_target is not None:
                row |= {"accepted": True, "pose_frame": j, "frames": j - i + 1, "source": est.source}
                row |= _judged(est.T_cam_target, truth_j.T_left_target, truth_j.range_m)
                break
            row["reason"] = est.reason
        row["attempt_s"] = time.perf_counter() - t0
        rows.append(row)
    return rows


def _task(args: tuple) -> tuple[str, int | None, list[dict]]:
    """One scene with one seed (a process pool's unit of work): (name, seed, its rows)."""
    name, entry, variant, cache, every, seed, pipeline = args
    rows = (pipeline_attempts if pipeline else attempts)(name, entry, variant, cache, every, seed)
    return name, seed, [r | {"seed": seed} for r in rows]


def _flipped(d) -> int:
    return int((d["r_err_deg"] > 90).sum()) if "r_err_deg" in d else 0


def _scene_line(name: str, seed: int | None, d) -> str:
    tag = f"{name:28s}" + (f" seed {seed}" if seed is not None else "")
    if not len(d):
        return f"{tag} no eligible frame"
    return (
        f"{tag} attempts {len(d):3d}  success {100 * d['success'].mean():5.1f} %  "
        f"accepted {100 * d['accepted'].mean():5.1f} %  flipped {_flipped(d):2d}  "
        f"time median {d['attempt_s'].median():.3f} s, p95 {d['attempt_s'].quantile(0.95):.3f} s"
    )


def summary(d, pipeline: bool) -> None:
    """The whole run's figures and per range band; with several seeds, each seed's and their spread."""
    import pandas as pd

    what = "starts" if pipeline else "attempts"
    ok, acc, t = 100 * d["success"].mean(), 100 * d["accepted"].mean(), d["attempt_s"]
    print(f"all: {len(d)} {what}, success {ok:.1f} %, accepted {acc:.1f} %, ", end="")
    print(f"time median {t.median():.3f} s, p95 {t.quantile(0.95):.3f} s")
    if pipeline and "frames" in d:
        f = d["frames"]
        print(f"frames from the start to the first pose: median {f.median():.0f}, max {f.max():.0f}")
    bands = pd.cut(d["range_m"], [2.0, 5.0, 10.0, 20.0], labels=["2-5 m", "5-10 m", "10-20 m"])
    for band, g in d.groupby(bands, observed=True):
        print(
            f"  {band:8s} {len(g):4d} {what}: success {100 * g['success'].mean():5.1f} %, "
            f"accepted {100 * g['accepted'].mean():5.1f} %, flipped {_flipped(g)}"
        )
    if "in_view" in d:  # the share of the target's silhouette in the image
        views = pd.cut(d["in_view"], [-0.01, 0.5, 0.9, 1.0], labels=["< 0.5", "0.5-0.9", ">= 0.9"])
        for band, g in d.groupby(views, observed=True):
            print(f"  in view {band:8s} {len(g):4d} {what}: success {100 * g['success'].mean():5.1f} %")
    seeds = d["seed"].dropna().unique()
    if len(seeds) < 2:
        return
    per = d.groupby("seed").agg(n=("success", "size"), success=("success", "sum"))
    per["flipped"] = [_flipped(g) for _, g in d.groupby("seed")]
    for seed, r in per.iterrows():
        print(f"  seed {int(seed)}: {int(r.success)} of {int(r.n)} {what} succeed, flipped {int(r.flipped)}")
    s, f = per["success"], per["flipped"]
    print(
        f"  over {len(per)} seeds: success {s.mean():.1f} +- {s.std(ddof=1):.1f} (min {s.min()}, max {s.max()}), "
        f"flipped {f.mean():.1f} +- {f.std(ddof=1):.1f}"
    )
    keys = ["scene", "frame"]
    by_start = d.groupby(keys)["success"].sum()
    print(
        f"  {what} that succeed under every seed {int((by_start == len(per)).sum())}, under none "
        f"{int((by_start == 0).sum())}, under some {int(((by_start > 0) & (by_start < len(per))).sum())}"
    )


def main() -> None:
    import pandas as pd

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="medium_views")
    ap.add_argument("--variant", default=None, help="every entry with this variant (default: the entry's)")
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--every", type=int, default=1, help="an attempt on every k-th eligible frame")
    ap.add_argument("--only", nargs="*", help="these entries only")
    ap.add_argument("--pipeline", action="store_true", help="the pipeline's acquisition from each start frame")
    ap.add_argument("--seeds", type=int, nargs="*", default=None, help="run every scene once per seed")
    ap.add_argument("--jobs", type=int, default=1, help="scenes run at once, each in its own process")
    ap.add_argument("--out", type=Path, default=None, help="write every attempt's row to this CSV")
    args = ap.parse_args()
    cache = args.cache or render_job.default_cache_root()
    entries = {n: e for n, e in load_suite(args.suite)["entries"].items() if not args.only or n in args.only}
    tasks = [
        (name, entry, args.variant, cache, args.every, seed, args.pipeline)
        for seed in (args.seeds or [None])
        for name, entry in entries.items()
    ]
    rows = []
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(args.jobs) as pool:
            for fut in as_completed([pool.submit(_task, t) for t in tasks]):
                name, seed, got = fut.result()
                rows += got
                print(_scene_line(name, seed, pd.DataFrame(got)), flush=True)
    else:
        for t in tasks:
            name, seed, got = _task(t)
            rows += got
            print(_scene_line(name, seed, pd.DataFrame(got)), flush=True)
    d = pd.DataFrame(rows)
    if args.out:
        d.to_csv(args.out, index=False)
    summary(d, args.pipeline)


if __name__ == "__main__":
    main()
