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
is 20 m to 2 m.

``--pipeline`` judges instead the acquisition as the pipeline runs it: from each start frame a
fresh medium range stepped on to its first pose (``pipeline_attempts``; time is then the whole
start, every frame's stereo included).

    .venv/bin/python benchmarks/acquisition_frames.py [--suite medium_views] [--variant default] [--every 1]
        [--pipeline]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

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


def _scene(entry: dict, variant: str | None, cache: Path):
    """(the prepared scenario, its rendered sequence, a medium range built for it)."""
    sc = render_job.prepare(entry["scenario"], entry.get("overrides") or {})
    seq = SequenceReader(render_job.render(sc, cache, progress=False).path)
    v = load_variant_or_fail(variant or entry.get("variant", "default"))
    return sc, seq, build_pipeline(v, sc.model, seq.rig, cache).medium


def _judged(T: np.ndarray, T_true: np.ndarray, range_m: float) -> dict:
    """The pose's errors and its success (within 3 deg and 1 % of range, issue 9)."""
    r = float(rotation_error_deg(T[None], T_true[None])[0])
    t = float(100 * translation_error_m(T[None], T_true[None])[0] / range_m)
    return {"r_err_deg": r, "t_err_pct": t, "success": bool(r <= 3.0 and t <= 1.0)}


def attempts(name: str, entry: dict, variant: str | None, cache: Path, every: int) -> list[dict]:
    sc, seq, medium = _scene(entry, variant, cache)
    verts, rows, started = sc.model.vertices_m, [], False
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
        acq = medium.acquirer.acquire(mot.points_cam_m, frame.left, frame.bit_depth)
        dt = time.perf_counter() - t0
        row = {"scene": name, "frame": i, "range_m": truth.range_m, "attempt_s": dt, "accepted": acq.ok}
        row |= {"reason": acq.reason, "confidence": acq.confidence, "n_points": len(mot.points_cam_m)}
        if acq.ok:  # polished as the pipeline does: ICP on this frame, then the edge refinement (edge_refine)
            res = medium.tracker.track(cloud, acq.T_cam_target)
            T = medium.refine_pose(frame, cloud, res.T_cam_target) if res.ok else acq.T_cam_target
        row |= _judged(T, truth.T_left_target, truth.range_m) if acq.ok else {"success": False}
        rows.append(row)
    return rows


def pipeline_attempts(name: str, entry: dict, variant: str | None, cache: Path, every: int) -> list[dict]:
    """``--pipeline``: from every ``every``-th eligible frame, the pipeline's medium range started
    afresh (``MediumRange.reset``, a cold stereo window) and stepped on until its first pose, which
    is judged: the acquisition as the pipeline runs it (motion accumulated, the attempt, rival
    hypotheses decided over the next frames, the flip watch), with the frames and seconds it took.
    A start that gives no pose within ``HORIZON`` frames or before 2 m counts as a failure."""
    sc, seq, medium = _scene(entry, variant, cache)
    rows, started = [], False
    for i in range(len(seq)):
        truth = seq.truth(i)
        started = started or fill_fraction(sc.model.vertices_m, truth.T_left_target, seq.rig.left) >= MIN_FILL
        if not (started and MEDIUM_M[0] <= truth.range_m <= MEDIUM_M[1] and i % every == 0):
            continue
        medium.reset()
        medium.prev_t_s = None  # no previous frame: the first pose's predictor starts without a velocity
        row = {"scene": name, "frame": i, "range_m": truth.range_m, "accepted": False, "success": False}
        t0 = time.perf_counter()
        for j in range(i, min(len(seq), i + HORIZON)):
            truth_j = seq.truth(j)
            if truth_j.range_m < MEDIUM_M[0]:
                break
            est = medium.step(seq.frame(j))
            if est.status == Status.OK and est.T_cam_target is not None:
                row |= {"accepted": True, "pose_frame": j, "frames": j - i + 1}
                row |= _judged(est.T_cam_target, truth_j.T_left_target, truth_j.range_m)
                break
            row["reason"] = est.reason
        row["attempt_s"] = time.perf_counter() - t0
        rows.append(row)
    return rows


def main() -> None:
    import pandas as pd

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="medium_views")
    ap.add_argument("--variant", default=None, help="every entry with this variant (default: the entry's)")
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--every", type=int, default=1, help="an attempt on every k-th eligible frame")
    ap.add_argument("--only", nargs="*", help="these entries only")
    ap.add_argument("--pipeline", action="store_true", help="the pipeline's acquisition from each start frame")
    ap.add_argument("--out", type=Path, default=None, help="write every attempt's row to this CSV")
    args = ap.parse_args()
    cache = args.cache or render_job.default_cache_root()
    rows = []
    for name, entry in load_suite(args.suite)["entries"].items():
        if args.only and name not in args.only:
            continue
        got = (pipeline_attempts if args.pipeline else attempts)(name, entry, args.variant, cache, args.every)
        rows += got
        d = pd.DataFrame(got)
        flipped = int((d["r_err_deg"] > 90).sum()) if "r_err_deg" in d else 0
        if len(d):
            print(
                f"{name:28s} attempts {len(d):3d}  success {100 * d['success'].mean():5.1f} %  "
                f"accepted {100 * d['accepted'].mean():5.1f} %  flipped {flipped:2d}  "
                f"time median {d['attempt_s'].median():.3f} s, p95 {d['attempt_s'].quantile(0.95):.3f} s",
                flush=True,
            )
        else:
            print(f"{name:28s} no eligible frame", flush=True)
    d = pd.DataFrame(rows)
    if args.out:
        d.to_csv(args.out, index=False)
    ok, acc, t = 100 * d["success"].mean(), 100 * d["accepted"].mean(), d["attempt_s"]
    what = "starts" if args.pipeline else "attempts"
    print(f"all: {len(d)} {what}, success {ok:.1f} %, accepted {acc:.1f} %, ", end="")
    print(f"time median {t.median():.3f} s, p95 {t.quantile(0.95):.3f} s")
    if args.pipeline and "frames" in d:
        print(
            f"frames from the start to the first pose: median {d['frames'].median():.0f}, max {d['frames'].max():.0f}"
        )
    bands = pd.cut(d["range_m"], [2.0, 5.0, 10.0, 20.0], labels=["2-5 m", "5-10 m", "10-20 m"])
    for band, g in d.groupby(bands, observed=True):
        flipped = int((g["r_err_deg"] > 90).sum()) if "r_err_deg" in g else 0
        print(
            f"  {band:8s} {len(g):4d} {what}: success {100 * g['success'].mean():5.1f} %, "
            f"accepted {100 * g['accepted'].mean():5.1f} %, flipped {flipped}"
        )


if __name__ == "__main__":
    main()
