"""Kill -9 at a random moment of `render`, `run` and `gate`, many times, and check what is left.

Per trial, in a fresh folder that also holds a user's file:
- render --out D --force over an older sequence of another spec: after the kill D is either the
  old sequence or the new one, each verifying (sha256 of every file); a rerun completes, and its
  images are compared with an uninterrupted render;
- run: the run folder is absent, or marked (status not finished) and `run --resume` completes it
  with estimates identical to an uninterrupted run, or finished and verifying;
- gate over a previous gate's runs: each entry folder is the old run or the new one, complete and
  verifying, never missing or half-written; a rerun of the gate passes.
The user's file is checked after every trial. Prints one line per trial and a summary.

    .venv/bin/python benchmarks/kill9.py [--trials 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.core.fileio import DamagedFileError  # noqa: E402
from harness.core.rundir import verify_run  # noqa: E402
from renderers.sequence import verify_sequence  # noqa: E402

CLI = [sys.executable, "-m", "harness.cli"]
SMALL = ["--frames", "6", "--resolution", "160x120", "--spp", "2"]
RUN_SIZE = ["--frames", "30", "--resolution", "320x240", "--spp", "2"]  # a pipeline of several seconds
USER_TEXT = "a user's notes: must survive every kill\n"


def sh(args: list, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def kill_at(args: list, delay_s: float) -> tuple[int | None, float]:
    """Start the command, SIGKILL its process group after ``delay_s``; (exit code or None, seconds)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(
        [*CLI, *map(str, args)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    try:
        return p.wait(timeout=delay_s), time.perf_counter() - t0
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        return None, time.perf_counter() - t0


def timed(args: list) -> float:
    t0 = time.perf_counter()
    r = sh(args)
    if r.returncode != 0:
        raise SystemExit(f"reference command failed: {args}\n{r.stderr}")
    return time.perf_counter() - t0


def images(seq: Path) -> dict[str, bytes]:
    pngs = [p for p in sorted(seq.rglob("*.png")) if p.name != "preview.png"]
    return {p.relative_to(seq).as_posix(): p.read_bytes() for p in pngs}


def same_images(a: dict[str, bytes], b: dict[str, bytes]) -> tuple[bool, float]:
    """(byte-identical, max |DN| difference) of two sequences' images."""
    import cv2

    if a.keys() != b.keys():
        return False, float("inf")
    diff = 0.0
    for k in a:
        if a[k] != b[k]:
            x, y = (
                cv2.imdecode(np.frombuffer(v, np.uint8), cv2.IMREAD_UNCHANGED).astype(int) >> 4 for v in (a[k], b[k])
            )
            diff = max(diff, float(np.abs(x - y).max()))
    return all(a[k] == b[k] for k in a), diff


def render_trials(work: Path, n: int, rng: np.random.Generator) -> list[str]:
    spec_old, spec_new = work / "old.yaml", work / "new.yaml"
    traj = "trajectory: {kind: approach, axis: vbar, range_start_m: 20, range_end_m: 10}\n"
    spec_old.write_text("name: old\nduration_s: 60\n" + traj)
    spec_new.write_text("name: new\nseed: 5\nduration_s: 60\n" + traj)
    ref = work / "ref"
    t_ref = timed(["render", spec_new, "--cache", work / "refcache", "--out", ref, *SMALL, "--no-progress"])
    ref_images = images(ref)
    old_ref = work / "oldref"
    timed(["render", spec_old, "--cache", work / "refcache", "--out", old_ref, *SMALL, "--no-progress"])
    old_images = images(old_ref)
    lines = []
    for k in range(n):
        t = work / f"render{k}"
        shutil.copytree(old_ref, t / "D")
        (t / "notes.txt").write_text(USER_TEXT)
        delay = float(rng.uniform(0, 1.2 * t_ref))
        args = ["render", spec_new, "--cache", t / "cache", "--out", t / "D", "--force", *SMALL, "--no-progress"]
        code, dt = kill_at(args, delay)
        try:
            m = verify_sequence(t / "D")
            state = "new" if m["seed"] == 5 else "old"
            ok = images(t / "D") == (old_images if state == "old" else images(t / "D"))
        except DamagedFileError as e:
            state, ok = f"DAMAGED ({e})", False
        rerun = sh(args)
        ident, dn = same_images(images(t / "D"), ref_images)
        ok = ok and rerun.returncode == 0 and dn <= 1 and (t / "notes.txt").read_text() == USER_TEXT
        ok = ok and not list(t.glob("D.partial")) and verify_sequence(t / "D")["seed"] == 5
        lines.append(
            f"render {k:2d}: killed at {dt:5.2f} s ({'finished' if code is not None else 'killed'}), "
            f"--out holds the {state} sequence; rerun: byte-identical {ident}, max diff {dn:g} DN"
            f" -> {'ok' if ok else 'FAIL'}"
        )
        print(lines[-1], flush=True)
        shutil.rmtree(t)
    return lines


def _estimates(run: Path) -> pd.DataFrame:
    e = pd.read_parquet(run / "estimates.parquet")
    return e[["frame", "status", "mode", "source", "confidence", "reason", "T_cam_target"]]


def _same(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    cols = ["frame", "status", "mode", "source", "reason"]
    conf = [np.asarray(x["confidence"].to_numpy(), float) for x in (a, b)]
    T = [np.stack(x["T_cam_target"]).astype(float) for x in (a, b)]
    return a[cols].equals(b[cols]) and np.array_equal(*conf, equal_nan=True) and np.array_equal(*T, equal_nan=True)


def run_trials(work: Path, n: int, rng: np.random.Generator) -> list[str]:
    cache, runs = work / "cache", work / "runs"
    base = ["run", "medium_approach", *RUN_SIZE, "--cache", cache, "--runs", runs, "--no-progress"]
    timed([*base, "--run-id", "warm"])
    t_ref = timed([*base, "--run-id", "ref"])
    ref = _estimates(runs / "ref")
    (runs / "notes.txt").write_text(USER_TEXT)
    lines = []
    for k in range(n):
        delay = float(rng.uniform(0, 1.1 * t_ref))
        _, dt = kill_at([*base, "--run-id", f"t{k}"], delay)
        run = runs / f"t{k}"
        if not run.exists():
            state, ok = "absent", True
        else:
            info = json.loads((run / "run.json").read_text())
            state = f"{info['status']}, {info['frames_done']} of {info['frames_total']} frames"
            if info["status"] != "finished":
                r = sh(["run", "--resume", run, "--cache", cache, "--no-progress"])
                ok = r.returncode == 0
                state += f"; resumed: exit {r.returncode}"
            else:
                ok = True
            try:
                verify_run(run, full=True)
            except DamagedFileError as e:
                ok, state = False, state + f"; DAMAGED {e}"
            ok = ok and _same(_estimates(run), ref)
        ok = ok and (runs / "notes.txt").read_text() == USER_TEXT
        lines.append(f"run    {k:2d}: killed at {dt:5.2f} s: {state} -> {'ok' if ok else 'FAIL'}")
        print(lines[-1], flush=True)
    return lines


def gate_trials(work: Path, n: int, rng: np.random.Generator) -> list[str]:
    suite = work / "suite.yaml"
    over = "overrides: {frames: 12, rig: {width_px: 320, height_px: 240}, render: {spp: 2}}"
    suite.write_text(
        f"name: k9\nentries:\n  a: {{scenario: medium_approach, {over}}}\n  b: {{scenario: short_capture, {over}}}\n"
    )
    cache, runs, base = work / "cache", work / "gruns", work / "baseline.json"
    common = ["gate", "--suite", suite, "--baseline", base, "--runs", runs, "--cache", cache]
    timed([*common, "--update-baseline"])
    t_ref = timed(common)
    ref = {e: _estimates(runs / e) for e in ("a-s0", "b-s0")}
    (runs / "notes.txt").write_text(USER_TEXT)
    lines = []
    for k in range(n):
        delay = float(rng.uniform(0, 1.1 * t_ref))
        _, dt = kill_at(common, delay)
        states, ok = [], True
        for e in ("a-s0", "b-s0"):
            try:
                info = verify_run(runs / e, full=True)
                states.append(f"{e}: {info['status']}")
                ok = ok and info["status"] == "finished" and _same(_estimates(runs / e), ref[e])
            except (DamagedFileError, Exception) as err:
                states.append(f"{e}: BAD ({err})")
                ok = False
        r = sh(common)
        ok = ok and r.returncode == 0 and (runs / "notes.txt").read_text() == USER_TEXT
        lines.append(
            f"gate   {k:2d}: killed at {dt:5.2f} s: {', '.join(states)}; rerun exit {r.returncode}"
            f" -> {'ok' if ok else 'FAIL'}"
        )
        print(lines[-1], flush=True)
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", choices=["render", "run", "gate"])
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory(prefix="proxbench-kill9-") as tmp:
        work = Path(tmp)
        results = {}
        for name, fn in (("render", render_trials), ("run", run_trials), ("gate", gate_trials)):
            if args.only in (None, name):
                results[name] = fn(work, args.trials, rng)
    print()
    bad = 0
    for name, lines in results.items():
        fails = sum(ln.endswith("FAIL") for ln in lines)
        bad += fails
        print(f"{name}: {len(lines)} trials, {len(lines) - fails} ok, {fails} failed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
