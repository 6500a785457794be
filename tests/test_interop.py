"""Exports (BOP, SPEED+, TUM, CSV) and the scoring of external estimates, against a rendered run.

The BOP files are read back by a reader written from the format's documentation (json, row-major,
mm), the TUM files by evo itself; every format scored back gives the run's own scorecard."""

from __future__ import annotations

import importlib.util
import json
import math

import cv2
import numpy as np
import pytest

from harness.cli import main
from harness.core import se3
from harness.core.errors import UsageError
from harness.core.seqlayout import SequenceReader
from harness.interop import tum
from harness.interop.estimates_io import read_estimates
from harness.interop.export import export
from harness.interop.external_run import score_external
from metrics.scorecard import Scorecard

pytestmark = [pytest.mark.render, pytest.mark.slow]
OVER = {"frames": 10, "rig": {"width_px": 320, "height_px": 240}, "render": {"spp": 2, "depth": True, "mask": True}}
MODE_FREE = ("latency", "latency_ratio", "rate")  # timing: not carried by TUM, BOP or Kelvins files
# the supervisor's modes and the kind of a missing pose (rejected, lost): only the proxbench CSV
# carries them; in the other formats a frame has a pose or has none (no_estimate)
MODE_BOUND = ("supervisor", "contact", "count.no_estimate", "count.rejected", "count.lost", "track_losses", "reacq")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from harness.experiment import prepare_entry, run_entry

    tmp = tmp_path_factory.mktemp("interop")
    entry = prepare_entry("short_capture", OVER, "default", tmp / "cache")
    r = run_entry(entry, tmp / "runs" / "r0", tmp / "cache", progress=False)
    return r.run.root


def _seq(run) -> SequenceReader:
    return SequenceReader(json.loads((run / "run.json").read_text())["sequence"])


def _card(run) -> Scorecard:
    return Scorecard.from_json((run / "scorecard.json").read_text())


def test_bop_export_reads_back_as_documented(run, tmp_path):
    export(run, "bop", tmp_path)
    seq = _seq(run)
    for eye in ("left", "right"):
        d = tmp_path / f"test_{eye}" / "000000"
        cams = json.loads((d / "scene_camera.json").read_text())
        gts = json.loads((d / "scene_gt.json").read_text())
        info = json.loads((d / "scene_gt_info.json").read_text())
        K = (seq.rig.left if eye == "left" else seq.rig.right).K
        for i in range(len(seq)):
            T = np.asarray(seq.truth_df.iloc[i][f"T_{eye}_target"], float).reshape(4, 4)
            g = gts[str(i)][0]
            assert g["obj_id"] == 1
            assert np.array_equal(np.array(g["cam_R_m2c"]).reshape(3, 3), T[:3, :3])  # row-major
            assert np.array_equal(np.array(g["cam_t_m2c"]), T[:3, 3] * 1000.0)  # mm
            assert np.array_equal(np.array(cams[str(i)]["cam_K"]).reshape(3, 3), K)
            scale = cams[str(i)]["depth_scale"]
            depth_mm = cv2.imread(str(d / "depth" / f"{i:06d}.png"), cv2.IMREAD_UNCHANGED) * scale
            z = seq.depth(i, eye).astype(np.float64)
            hit = np.isfinite(z) & (z > 0)
            assert np.abs(depth_mm[hit] - z[hit] * 1000.0).max() <= scale / 2 + 1e-9
            assert (depth_mm[~hit] == 0).all()
            mask = cv2.imread(str(d / "mask_visib" / f"{i:06d}_000000.png"), cv2.IMREAD_UNCHANGED) > 0
            assert np.array_equal(mask, seq.mask(i, eye) > 0)
            assert info[str(i)][0]["px_count_visib"] == int(mask.sum())
            assert cv2.imread(str(d / "gray" / f"{i:06d}.png"), cv2.IMREAD_UNCHANGED).dtype == np.uint16
    models = json.loads((tmp_path / "models" / "models_info.json").read_text())["1"]
    v = seq.model()["vertices_m"] * 1000.0
    assert models["size_x"] == pytest.approx(np.ptp(v[:, 0]), rel=1e-12)
    pair = np.linalg.norm(v[:, None] - v[None], axis=-1).max() if len(v) < 3000 else None
    if pair is not None:
        assert models["diameter"] == pytest.approx(pair, rel=1e-9)
    assert (tmp_path / "models" / "obj_000001.ply").read_text().startswith("ply\nformat ascii")


@pytest.mark.skipif(importlib.util.find_spec("evo") is None, reason="evo (test-only dependency) not installed")
def test_evo_on_the_tum_export_gives_our_ape_and_rpe(run, tmp_path, rng):
    from evo.core import metrics as em
    from evo.core import sync
    from evo.tools import file_interface

    # noisy truth for frames 0-2, 4-7 and 9 (the proxbench CSV route): two segments with pairs, gaps
    seq = _seq(run)
    lines = ["frame,qw,qx,qy,qz,tx_m,ty_m,tz_m"]
    for i in (0, 1, 2, 4, 5, 6, 7, 9):
        T = np.asarray(seq.truth_df.iloc[i]["T_left_target"], float).reshape(4, 4)
        T = se3.make_T(se3.so3_exp(rng.normal(size=3) * 0.02), rng.normal(size=3) * 0.01) @ T
        lines.append(",".join(f"{v:.17g}" for v in (i, *se3.rotmat_to_quat(T[:3, :3]), *T[:3, 3])))
    (tmp_path / "gaps.csv").write_text("\n".join(lines) + "\n")
    gappy = score_external(seq.root, tmp_path / "gaps.csv", "csv", tmp_path / "gappy").root
    export(gappy, "tum", tmp_path)
    card = _card(gappy)
    assert card.value("count.ok") == 8 and len(list((tmp_path / "segments").glob("est_*.tum"))) == 2
    assert "frames without a pose (absent here): 3, 8" in (tmp_path / "estimate.tum").read_text()
    ref = file_interface.read_tum_trajectory_file(str(tmp_path / "truth_left.tum"))
    est = file_interface.read_tum_trajectory_file(str(tmp_path / "estimate.tum"))
    ref, est = sync.associate_trajectories(ref, est, max_diff=1e-6)
    ape = em.APE(em.PoseRelation.translation_part)
    ape.process_data((ref, est))
    assert ape.get_statistic(em.StatisticsType.rmse) == pytest.approx(card.value("ape_t.rmse"), abs=1e-9)
    sq, n = 0.0, 0
    for est_file in sorted((tmp_path / "segments").glob("est_*.tum")):
        r = file_interface.read_tum_trajectory_file(str(est_file.with_name(est_file.name.replace("est_", "truth_"))))
        e = file_interface.read_tum_trajectory_file(str(est_file))
        rpe = em.RPE(em.PoseRelation.translation_part, delta=1, delta_unit=em.Unit.frames, all_pairs=False)
        rpe.process_data((r, e))
        sq, n = sq + float(np.sum(rpe.error**2)), n + len(rpe.error)
    ours = card.value("rpe_t.rmse")
    assert (n == 0 and ours is None) or math.sqrt(sq / n) == pytest.approx(ours, abs=1e-9)


@pytest.mark.parametrize(
    ("export_fmt", "file", "score_fmt"),
    [
        ("csv", "estimates.csv", "csv"),
        ("tum", "estimate.tum", "tum"),
        ("bop", "proxbench_estimates-test.csv", "bop"),
        ("speedplus", "submission.csv", "kelvins"),
    ],
)
def test_scoring_an_exported_run_gives_its_own_scorecard(run, tmp_path, export_fmt, file, score_fmt):
    export(run, export_fmt, tmp_path / "x")
    seq_root = json.loads((run / "run.json").read_text())["sequence"]
    info = None if score_fmt == "csv" else tmp_path / "x" / "proxbench_frames.csv"
    paths = score_external(seq_root, tmp_path / "x" / file, score_fmt, tmp_path / "scored", info)
    a, b = _card(run), _card(paths.root)
    skip = ()  # the CSV carries everything; the other formats with the proxbench_frames.csv beside them
    names = [m for m in a.measurements if not m.startswith(skip)]
    assert len(names) > 90
    for name in names:
        ma, mb = a.measurements[name], b.measurements[name]
        assert ma.status == mb.status, name
        if ma.value is None or mb.value is None:
            assert ma.value == mb.value, name
        else:
            assert mb.value == pytest.approx(ma.value, rel=1e-9, abs=1e-12), name
    # without the frames file the format's own content only: poses score as the run's, kinds of
    # missing poses, modes and stage times are not carried
    bare = score_external(seq_root, tmp_path / "x" / file, score_fmt, tmp_path / "bare").root
    c = _card(bare)
    for name in (m for m in a.measurements if not m.startswith(MODE_FREE + MODE_BOUND)):
        ma, mc = a.measurements[name], c.measurements[name]
        assert ma.status == mc.status and (ma.value == mc.value or mc.value == pytest.approx(ma.value, rel=1e-9)), name


def test_score_command_writes_a_run_that_rescore_and_verify_accept(run, tmp_path, capsys):
    export(run, "csv", tmp_path)
    seq_root = json.loads((run / "run.json").read_text())["sequence"]
    args = ["score", seq_root, "--estimates", str(tmp_path / "estimates.csv"), "--runs", str(tmp_path / "runs")]
    assert main([*args, "--run-id", "ext"]) == 0
    assert "error by range band" in capsys.readouterr().out
    assert main(["verify", str(tmp_path / "runs" / "ext")]) == 0
    assert main(["rescore", str(tmp_path / "runs" / "ext")]) == 0


def test_bad_external_files_fail_naming_the_line(run, tmp_path):
    t_s = _seq(run).frames_df["t_s"].to_numpy(float)
    head = "frame,qw,qx,qy,qz,tx_m,ty_m,tz_m\n"
    cases = {
        "frame 99 does not exist": head + "99,1,0,0,0,0,0,10\n",
        "norm 2": head + "0,2,0,0,0,0,0,10\n",
        "translations are in metres": head + "0,1,0,0,0,0,0,10000\n",
        "more than once": head + "1,1,0,0,0,0,0,10\n1,1,0,0,0,0,0,10\n",
        "missing columns": "frame,qw\n0,1\n",
        "is not a number": head + "0,1,0,0,x,0,0,10\n",
    }
    for want, text in cases.items():
        p = tmp_path / "bad.csv"
        p.write_text(text)
        with pytest.raises(UsageError, match=want):
            read_estimates(p, "csv", t_s)
    p = tmp_path / "bad.tum"
    p.write_text(f"{t_s[0] + 0.123} 0 0 10 0 0 0 1\n")
    with pytest.raises(UsageError, match="no frame at t"):
        read_estimates(p, "tum", t_s)
    with pytest.raises(UsageError, match="unknown format"):
        read_estimates(p, "xml", t_s)


def test_tum_round_trip_and_segments(rng, tmp_path):
    T = np.stack([se3.make_T(se3.random_rotation(rng), rng.normal(size=3) * 5) for _ in range(7)])
    t_s = np.arange(7) * 0.5 + 1e3
    tum.write_tum(tmp_path / "a.tum", t_s, T, ["a header"])
    t2, T2 = tum.read_tum(tmp_path / "a.tum")
    assert np.array_equal(t2, t_s)
    np.testing.assert_allclose(T2, T, atol=1e-15)
    assert tum.frame_ranges([3, 4, 5, 6, 7, 12]) == "3-7, 12" and tum.frame_ranges([]) == "none"
    frames = np.array([0, 1, 2, 5, 6, 9])
    assert [len(s) for s in tum.segments(frames)] == [3, 2, 1]
    assert tum.write_segments(tmp_path, frames, t_s[:6], T[:6], T[:6]) == 2  # a lone frame has no pair


@pytest.mark.skipif(importlib.util.find_spec("rosbags") is None, reason="rosbags (the ros extra) not installed")
def test_rosbag2_export_opens_with_rosbags_and_matches_the_sequence(run, tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    seq = _seq(run)
    export(run, "rosbag2", tmp_path)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    stamps = [round(t * 1e9) for t in seq.frames_df["t_s"]]
    with Reader(tmp_path / "bag") as bag:
        counts = {c.topic: c.msgcount for c in bag.connections}
        n = len(seq)
        assert counts == {
            "/stereo/left/image_raw": n,
            "/stereo/right/image_raw": n,
            "/stereo/left/camera_info": n,
            "/stereo/right/camera_info": n,
            "/truth/pose": n,
            "/tf": n,
            "/tf_static": 1,
        }
        poses = [c for c in bag.connections if c.topic == "/truth/pose"]
        got = []
        for k, (_, t, raw) in enumerate(bag.messages(connections=poses)):
            msg = ts.deserialize_cdr(raw, "geometry_msgs/msg/PoseStamped")
            assert t == stamps[k] and msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamps[k]
            p, q = msg.pose.position, msg.pose.orientation
            got.append(se3.make_T(se3.quat_to_rotmat([q.w, q.x, q.y, q.z]), [p.x, p.y, p.z]))
        truth = np.stack([np.asarray(v, float).reshape(4, 4) for v in seq.truth_df["T_left_target"]])
        np.testing.assert_allclose(np.stack(got), truth, atol=1e-12)
        imgs = [c for c in bag.connections if c.topic == "/stereo/right/image_raw"]
        _, _, raw = next(iter(bag.messages(connections=imgs)))
        img = ts.deserialize_cdr(raw, "sensor_msgs/msg/Image")
        png = cv2.imread(str(seq.root / "right" / "000000.png"), cv2.IMREAD_UNCHANGED)
        assert img.encoding == "mono16" and np.array_equal(img.data.view("<u2").reshape(png.shape), png)
        infos = [c for c in bag.connections if c.topic == "/stereo/right/camera_info"]
        _, _, raw = next(iter(bag.messages(connections=infos)))
        P = ts.deserialize_cdr(raw, "sensor_msgs/msg/CameraInfo").p.reshape(3, 4)
        baseline_m = np.linalg.norm(np.asarray(seq.rig.T_left_right)[:3, 3])
        assert P[0, 3] == pytest.approx(-seq.rig.right.fx_px * baseline_m, rel=1e-9)


def test_a_bop_scene_imported_back_scores_the_bop_results_as_the_run(run, tmp_path):
    """Export to BOP, import the left split as a truth-only sequence, score the BOP19 results file:
    the range-free figures are the run's (ADD too: models_eval holds the scoring points)."""
    export(run, "bop", tmp_path / "bop")
    seq_dir = tmp_path / "imported"
    assert main(["import-bop", str(tmp_path / "bop" / "test_left" / "000000"), "--out", str(seq_dir)]) == 0
    seq, orig = SequenceReader(seq_dir), _seq(run)
    truth = np.stack([np.asarray(v, float).reshape(4, 4) for v in seq.truth_df["T_left_target"]])
    ours = np.stack([np.asarray(v, float).reshape(4, 4) for v in orig.truth_df["T_left_target"]])
    np.testing.assert_allclose(truth, ours, rtol=0, atol=1e-15)
    assert np.array_equal(seq.rig.left.K, orig.rig.left.K)
    assert np.allclose(seq.model()["scoring_points_m"], orig.model()["scoring_points_m"], rtol=0, atol=1e-15)
    paths = score_external(seq_dir, tmp_path / "bop" / "proxbench_estimates-test.csv", "bop", tmp_path / "scored")
    a, b = _card(run), _card(paths.root)
    for name in ("count.ok", "ape_t.rmse", "ape_r.rmse", "rpe_t.rmse", "speed2019.mean", "add.mean", "adi.mean"):
        assert b.value(name) == pytest.approx(a.value(name), rel=1e-9), name
    bad = tmp_path / "bad.csv"
    text = (tmp_path / "bop" / "proxbench_estimates-test.csv").read_text().splitlines()
    fields = text[1].split(",")
    bad.write_text("\n".join([text[0], ",".join([fields[0], "9999", *fields[2:]])]) + "\n")
    with pytest.raises(UsageError, match="image id 9999 is not in the scene"):
        score_external(seq_dir, bad, "bop", tmp_path / "scored2")


def _read_ascii_ply_vertices(path) -> np.ndarray:
    lines = path.read_text().splitlines()
    n = int(next(x for x in lines if x.startswith("element vertex")).split()[-1])
    start = lines.index("end_header") + 1
    return np.array([[float(v) for v in x.split()[:3]] for x in lines[start : start + n]])


def test_bop_errors_on_the_exported_files_are_our_scorecard(run, tmp_path):
    """bop_toolkit's pose_error definitions (re, te, add, adi, mssd; mm), evaluated on the exported
    scene_gt.json, results CSV and models_eval points only, give the run's scorecard."""
    from scipy.spatial import cKDTree

    export(run, "bop", tmp_path)
    gts = json.loads((tmp_path / "test_left" / "000000" / "scene_gt.json").read_text())
    pts = _read_ascii_ply_vertices(tmp_path / "models_eval" / "obj_000001.ply")
    re_deg, te_mm, add_mm, adi_mm, mssd_mm = [], [], [], [], []
    for line in (tmp_path / "proxbench_estimates-test.csv").read_text().splitlines()[1:]:
        _, im, _, _, R, t, _ = line.split(",")
        R_e, t_e = np.array(R.split(), float).reshape(3, 3), np.array(t.split(), float)
        g = gts[im][0]
        R_g, t_g = np.array(g["cam_R_m2c"]).reshape(3, 3), np.array(g["cam_t_m2c"])
        c = np.clip(0.5 * (np.trace(R_e @ np.linalg.inv(R_g)) - 1.0), -1.0, 1.0)
        re_deg.append(math.degrees(math.acos(c)))
        te_mm.append(np.linalg.norm(t_g - t_e))
        pe, pg = pts @ R_e.T + t_e, pts @ R_g.T + t_g
        add_mm.append(np.linalg.norm(pe - pg, axis=1).mean())
        adi_mm.append(cKDTree(pe).query(pg, k=1)[0].mean())
        mssd_mm.append(np.linalg.norm(pe - pg, axis=1).max())  # no symmetries: the identity only
    card = _card(run)
    rms = lambda x: math.sqrt(np.mean(np.square(x)))  # noqa: E731
    assert len(re_deg) == card.value("count.ok") >= 3
    assert rms(re_deg) == pytest.approx(card.value("ape_r.rmse"), rel=1e-6, abs=1e-9)
    assert rms(te_mm) / 1000 == pytest.approx(card.value("ape_t.rmse"), rel=1e-9)
    assert np.mean(add_mm) / 1000 == pytest.approx(card.value("add.mean"), rel=1e-9)
    assert np.mean(adi_mm) / 1000 == pytest.approx(card.value("adi.mean"), rel=1e-9)
    assert np.mean(mssd_mm) / 1000 == pytest.approx(card.value("mssd.mean"), rel=1e-9)


def test_a_frames_file_that_contradicts_the_estimates_fails(run, tmp_path, capsys):
    export(run, "tum", tmp_path)
    seq_root = json.loads((run / "run.json").read_text())["sequence"]
    lines = (tmp_path / "proxbench_frames.csv").read_text().splitlines()
    k = next(i for i, x in enumerate(lines[1:], 1) if ",ok," in x)
    lines[k] = lines[k].replace(",ok,", ",rejected,", 1)
    (tmp_path / "bad_frames.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(UsageError, match="has a pose in the estimates file but is 'rejected'"):
        score_external(seq_root, tmp_path / "estimate.tum", "tum", tmp_path / "r1", tmp_path / "bad_frames.csv")
    # the CLI finds proxbench_frames.csv beside the estimates by itself, and says so
    args = ["score", seq_root, "--estimates", str(tmp_path / "estimate.tum"), "--format", "tum"]
    assert main([*args, "--runs", str(tmp_path / "runs"), "--run-id", "ext"]) == 0
    assert "from " + str(tmp_path / "proxbench_frames.csv") in capsys.readouterr().err
    assert _card(tmp_path / "runs" / "ext").value("count.rejected") == _card(run).value("count.rejected")
