"""One self-contained HTML page for runs (figures embedded as PNG), and a Markdown summary.

Figures: error against range per variant, error CDFs, requirement fraction per band, the
supervisor's mode timeline, latency per stage, and frame thumbnails with the estimated model
wireframe over the image (green within the envelope, red outside).
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np
import pandas as pd

from harness.core.camera import StereoRig
from harness.core.errors import UsageError
from harness.core.estimates import Mode
from harness.core.fileio import atomic_write_bytes
from harness.core.rundir import read_run_info
from harness.core.seqlayout import RIG, image_relpath
from metrics.envelopes import within_requirement
from metrics.pose import ALL_BANDS_M, band_label
from metrics.scorecard import OK as MEASURED_OK
from results.store import load_runs, load_scorecards, run_meta

MODE_ORDER = [m.value for m in Mode]


def _png(fig) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def _figures(frames: pd.DataFrame, cards: pd.DataFrame, runs: list[Path]) -> list[tuple[str, str]]:
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["text.parse_math"] = False  # a run or scenario name is text, never TeX
    import matplotlib.pyplot as plt

    figs = []
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
    for (var, scen), g in frames.groupby(["variant", "scenario"]):
        g = g[g["has_estimate"]]
        ax[0].semilogy(g["range_m"], g["t_err_m"].clip(lower=1e-5), ".", ms=3, label=f"{var} / {scen}")
        ax[1].semilogy(g["range_m"], g["r_err_deg"].clip(lower=1e-4), ".", ms=3)
    for a, yl in zip(ax, ("translation error [m]", "rotation error [deg]"), strict=True):
        a.set_xscale("log")
        a.invert_xaxis()
        a.set_xlabel("range [m]")
        a.set_ylabel(yl)
        a.grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=7)
    figs.append(("Error against range", _png(fig)))

    fig, ax = plt.subplots(1, 2, figsize=(11, 3.4))
    for (var, scen), g in frames.groupby(["variant", "scenario"]):
        for a, col in zip(ax, ("t_err_pct", "r_err_deg"), strict=True):
            v = np.sort(g.loc[g["has_estimate"], col].to_numpy())
            if len(v):
                a.semilogx(np.maximum(v, 1e-5), np.arange(1, len(v) + 1) / len(g), label=f"{var} / {scen}")
    ax[0].set_xlabel("translation error [% of range]")
    ax[1].set_xlabel("rotation error [deg]")
    for a in ax:
        a.set_ylabel("fraction of all frames")
        a.grid(True, alpha=0.3)
    ax[0].legend(fontsize=7)
    figs.append(("Error CDFs (frames without a pose never reach 1)", _png(fig)))

    req = cards[cards["metric"].str.startswith("requirement.fraction")].copy()
    fig, ax = plt.subplots(figsize=(11, 3.2))
    labels = [band_label(lo, hi) for hi, lo in ALL_BANDS_M]
    width = 0.8 / max(req["run_id"].nunique(), 1)
    for k, (run, g) in enumerate(req.groupby("run_id")):
        vals = [g.loc[g["metric"] == f"requirement.fraction[{b}]", "value"].astype(float).sum() for b in labels]
        ax.bar(np.arange(len(labels)) + k * width, vals, width, label=run)
    ax.axhline(0.9, color="k", lw=0.8, ls="--")
    ax.set_xticks(np.arange(len(labels)) + 0.4 - width / 2, labels)
    ax.set_ylabel("frames within the requirement")
    ax.legend(fontsize=7)
    figs.append(("Requirement per range band (missing poses count as failures; dashed: pass line)", _png(fig)))

    figs.append(("Failure modes per range band", _png(_failure_figure(frames, labels))))

    fig, ax = plt.subplots(figsize=(11, 0.6 + 0.5 * frames["run_id"].nunique()))
    for k, (_run, g) in enumerate(frames.groupby("run_id")):
        y = [MODE_ORDER.index(m) if m in MODE_ORDER else -1 for m in g["mode"]]
        ax.scatter(
            g["range_m"],
            np.full(len(g), k) + 0.12 * np.array(y) - 0.3,
            c=y,
            cmap="viridis",
            vmin=0,
            vmax=len(MODE_ORDER) - 1,
            s=8,
            marker="s",
        )
    ax.set_xscale("log")
    ax.invert_xaxis()
    ax.set_yticks(range(frames["run_id"].nunique()), sorted(frames["run_id"].unique()))
    ax.set_xlabel("range [m]   (colour: " + " < ".join(MODE_ORDER) + ")")
    figs.append(("Supervisor mode timeline", _png(fig)))

    lat = cards[(cards["quantity"] == "latency") & (cards["statistic"] == "p50_ms")]
    fig, ax = plt.subplots(figsize=(11, 3.4))
    for run, g in lat.groupby("run_id"):
        g = g.sort_values("stage")
        ax.barh([f"{stage}  ({run})" for stage in g["stage"]], g["value"].astype(float))
    ax.set_xlabel("p50 latency [ms]")
    figs.append(("Latency per stage", _png(fig)))

    for run in runs[:3]:
        img = _thumbnails(run)
        if img is not None:
            figs.append(
                (f"Estimated model over the left image: {run.name} (green within the envelope, red outside)", img)
            )
    return figs


def _failure_figure(frames: pd.DataFrame, labels: list[str]):
    """Per band and run: frames by status (ok, no estimate, rejected, lost), with a pose turned by a
    near-symmetry (flipped, > 90 deg) and with another pose outside the requirement (gross), stacked."""
    import matplotlib.pyplot as plt

    from metrics.failures import flipped
    from metrics.pose import assign_band

    f = frames.assign(band=assign_band(frames["range_m"].to_numpy(), ALL_BANDS_M))
    f["flipped"] = flipped(f["has_estimate"].to_numpy(), f["r_err_deg"].to_numpy())
    f["gross"] = f["has_estimate"] & ~f["flipped"] & ~within_requirement(f["range_m"], f["t_err_m"], f["r_err_deg"])
    kinds = [
        ("no_estimate", "tab:gray"),
        ("rejected", "tab:orange"),
        ("lost", "tab:red"),
        ("flipped", "black"),
        ("gross", "tab:purple"),
    ]
    runs = sorted(f["run_id"].unique())
    fig, ax = plt.subplots(figsize=(11, 3.2))
    width = 0.8 / max(len(runs), 1)
    for k, run in enumerate(runs):
        g = f[f["run_id"] == run]
        bottom = np.zeros(len(labels))
        for kind, colour in kinds:
            col = g[kind] if kind in ("gross", "flipped") else g["status"] == kind
            vals = np.array([col[g["band"] == b].sum() for b in labels], float)
            ax.bar(
                np.arange(len(labels)) + k * width,
                vals,
                width,
                bottom=bottom,
                color=colour,
                label=kind if k == 0 else None,
                edgecolor="white",
                lw=0.3,
            )
            bottom += vals
    ax.set_xticks(np.arange(len(labels)) + 0.4 - width / 2, labels)
    ax.set_ylabel("frames (runs side by side)")
    ax.legend(fontsize=7)
    return fig


def _thumbnails(run: Path, n: int = 6) -> str | None:
    """Wireframe of the model at the estimated pose over a few left images."""
    import cv2
    import matplotlib.pyplot as plt

    model_file = run / "model.npz"
    info = read_run_info(run)
    seq = Path(info["sequence"])
    if not model_file.is_file() or not (seq / RIG).is_file():
        return None
    z = np.load(model_file)
    V, E = z["vertices_m"], z["edges"]
    rig_file = seq / "rig_true.json" if (seq / "rig_true.json").is_file() else seq / RIG  # the rendering rig
    cam = StereoRig.from_dict(json.loads(rig_file.read_text())).left
    f = pd.read_parquet(run / "frames_scored.parquet")
    est = pd.read_parquet(run / "estimates.parquet")
    pick = np.linspace(0, len(f) - 1, n).astype(int)
    fig, axes = plt.subplots(1, n, figsize=(2.2 * n, 2.0))
    for ax, i in zip(np.atleast_1d(axes), pick, strict=True):
        im = cv2.imread(str(seq / image_relpath("left", f["frame"][i])), cv2.IMREAD_UNCHANGED)
        if im is None:
            ax.axis("off")
            continue
        im = im.astype(float)
        ax.imshow(np.clip(im / max(np.percentile(im, 99.5), 1), 0, 1), cmap="gray")
        T = np.asarray(est["T_cam_target"][i], float).reshape(4, 4)
        if np.all(np.isfinite(T)):
            p = V @ T[:3, :3].T + T[:3, 3]
            uv = cam.project(np.column_stack([p[:, :2], np.maximum(p[:, 2], 1e-6)]))
            good = within_requirement(f["range_m"][i : i + 1], f["t_err_m"][i : i + 1], f["r_err_deg"][i : i + 1])[0]
            for a, b in E:
                if p[a, 2] > 0.05 and p[b, 2] > 0.05:
                    ax.plot(uv[[a, b], 0], uv[[a, b], 1], color="lime" if good else "red", lw=0.4)
        ax.set_xlim(0, im.shape[1])
        ax.set_ylim(im.shape[0], 0)
        ax.set_title(f"#{int(f['frame'][i])} {f['range_m'][i]:.1f} m {f['status'][i]}", fontsize=7)
        ax.axis("off")
    return _png(fig)


def summary_markdown(cards: pd.DataFrame) -> str:
    keys = [
        "availability",
        "speed2019.mean",
        "ape_t.rmse",
        "flipped_frames",
        "false_acquisitions",
        "track_losses",
        "supervisor.chatter",
        "rate.achieved_hz",
    ]
    lines = ["| run | scenario | variant | " + " | ".join(keys) + " |", "|" + "---|" * (3 + len(keys))]
    for run, g in cards.groupby("run_id"):
        v = dict(zip(g["metric"], g["value"], strict=True))
        cells = [f"{v[k]:.4g}" if v.get(k) is not None and v.get(k) == v.get(k) else "-" for k in keys]
        lines.append(f"| {run} | {g['scenario'].iloc[0]} | {g['variant'].iloc[0]} | " + " | ".join(cells) + " |")
    req = cards[(cards["quantity"] == "requirement") & (cards["statistic"] == "pass")]
    for run, g in req.groupby("run_id"):
        bands = [
            f"{band}: {'pass' if val == 1 else 'FAIL'}"
            for band, val, st in zip(g["band"], g["value"], g["status"], strict=True)
            if st == MEASURED_OK
        ]
        lines.append(f"\n{run} requirement per band: " + ", ".join(bands))
    return "\n".join(lines) + "\n"


def write_report(runs: list[Path], out: Path) -> tuple[Path, Path]:
    """Write the report to ``report_paths(out)`` (checked before any work)."""
    out, md_path = report_paths(out)
    frames, cards = load_runs(runs), load_scorecards(runs)
    figs = _figures(frames, cards, runs)
    md = summary_markdown(cards)
    metas = [run_meta(r) for r in runs]
    rows = "".join(
        f"<tr><td>{html.escape(m['run_id'])}</td><td>{html.escape(str(m['scenario']))}</td>"
        f"<td>{html.escape(str(m['variant']))}</td><td>{html.escape(str(m['git_commit']))[:10]}</td>"
        f"<td>{'<b>PARTIAL</b> ' if m['partial'] else ''}{html.escape(m['run_status'])}</td></tr>"
        for m in metas
    )
    partial = [m for m in metas if m["partial"]]
    if partial:
        md = (
            "".join(
                f"**partial run** {m['run_id']}: {m['run_status']}; its figures cover those frames only\n\n"
                for m in partial
            )
            + md
        )
    body = "".join(
        f'<h2>{html.escape(t)}</h2><img class="fig" alt="{html.escape(t)}" src="data:image/png;base64,{b}">'
        for t, b in figs
    )
    head = (
        "<h1>proxbench report</h1><table><tr><th>run</th><th>scenario</th><th>variant</th><th>commit</th>"
        f"<th>status</th></tr>{rows}</table>"
    )
    page = html_page("proxbench report", f"{head}\n<pre>{html.escape(md)}</pre>{body}")
    atomic_write_bytes(out, page.encode())
    atomic_write_bytes(md_path, (MD_MARK + "\n\n" + md).encode())
    return out, md_path


REPORT_MARK = "<!-- proxbench report -->"
# after load: data-figures="decoded/all" on <body>, which the headless-Chromium test reads
FIGURE_CHECK = """<script>
window.addEventListener('load', () => {
  const imgs = [...document.querySelectorAll('img.fig')];
  const ok = imgs.filter(i => i.complete && i.naturalWidth > 0).length;
  document.body.setAttribute('data-figures', ok + '/' + imgs.length);
});
</script>"""


def html_page(title: str, content: str, max_width_px: int = 1200) -> str:
    """A self-contained report page: the report mark, a small style sheet, the content and the
    figure check."""
    style = (
        f"body{{font-family:sans-serif;margin:2em;max-width:{max_width_px}px}} img.fig{{max-width:100%}}"
        " table{border-collapse:collapse} td,th{border:1px solid #ccc;padding:2px 8px}"
    )
    return (
        f'<!doctype html>{REPORT_MARK}<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{style}</style></head><body>\n{content}\n{FIGURE_CHECK}</body></html>"
    )


MD_MARK = "# proxbench summary"


def report_paths(out: Path) -> tuple[Path, Path]:
    """(HTML, Markdown) for ``-o``: ``X`` or ``X.html`` gives ``X.html`` and ``X.md``. Any other
    suffix, or an existing file that is not a proxbench report, is refused (UsageError): a report
    never overwrites a user's file."""
    out = Path(out)
    if out.suffix == "":
        out = out.with_name(out.name + ".html")
    if out.suffix.lower() != ".html":
        raise UsageError(f"report: -o {out} must name the HTML page (.html); the Markdown summary goes beside it")
    md = out.with_suffix(".md")
    for p, mark in ((out, REPORT_MARK), (md, MD_MARK)):
        if p.is_dir() or (p.exists() and not _starts_with(p, mark)):
            raise UsageError(f"report: {p} exists and is not a proxbench report; choose another -o")
    return out, md


def _starts_with(p: Path, mark: str) -> bool:
    try:
        with open(p, "rb") as f:
            head = f.read(200).decode("utf-8", "replace")
    except OSError:
        return False
    return head.startswith(mark) or head.startswith("<!doctype html>" + mark)
