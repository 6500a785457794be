"""One self-contained HTML page for a sweep (figures embedded as PNG), and its Markdown summary.

Figures: each key error against each dispersed parameter (samples as points, a running median), the
requirement's failure rate per range band and parameter bin (heatmaps, from the per-frame rows), the
sensitivity of each key metric as a bar chart with intervals, and the worst samples with thumbnails
and links to their run folders. Reads the sweep's files only (results.parquet, frames.parquet).
"""

from __future__ import annotations

import html
import os
from pathlib import Path

import numpy as np
import pandas as pd

from harness.core.fileio import atomic_write_bytes, read_parquet
from metrics.envelopes import within_requirement
from metrics.pose import ALL_BANDS_M, assign_band
from results.report import MD_MARK, _png, _thumbnails, html_page, report_paths
from results.sweep import (
    BANDS,
    FRAMES,
    dispersed_columns,
    format_sensitivity,
    format_summary,
    load_results,
    sensitivity,
    sobol_table,
    summary,
)

ERRORS = ("speed2019.mean", "availability")  # per sample, scattered against each parameter
WORST_BY = "speed2019.mean"


def _numeric(s: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s)


def running_median(x: np.ndarray, y: np.ndarray, window: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(x sorted, median of y over a centred window of samples in x order); finite pairs only."""
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    order = np.argsort(x)
    x, y = x[order], y[order]
    w = window or max(3, len(x) // 8)
    med = np.array([np.median(y[max(0, i - w // 2) : i + w // 2 + 1]) for i in range(len(y))])
    return x, med


def _scatter_figure(done: pd.DataFrame, params: list[str]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(ERRORS), len(params), figsize=(3.2 * len(params), 2.6 * len(ERRORS)), squeeze=False)
    for i, metric in enumerate(ERRORS):
        y = pd.to_numeric(done.get(metric, pd.Series(np.nan, index=done.index)), errors="coerce")
        for j, p in enumerate(params):
            ax = axes[i, j]
            if _numeric(done[p]):
                x = done[p].to_numpy(float)
                ax.scatter(x, y, s=8, alpha=0.6)
                xs, med = running_median(x, y.to_numpy(float))
                if len(xs):
                    ax.plot(xs, med, color="k", lw=1.2, label="running median")
            else:
                cats = sorted(done[p].astype(str).unique())
                data = [y[done[p].astype(str) == c].dropna().to_numpy() for c in cats]
                ax.boxplot([d if len(d) else [np.nan] for d in data])
                ax.set_xticks(range(1, len(cats) + 1), cats, rotation=30, fontsize=7)
            ax.set_xlabel(p, fontsize=8)
            ax.set_ylabel(metric, fontsize=8)
            ax.tick_params(labelsize=7)
    fig.tight_layout()
    return fig


def failure_grid(frames: pd.DataFrame, done: pd.DataFrame, param: str, bins: int = 6) -> pd.DataFrame:
    """Fraction of frames that miss the requirement (no pose counts as a miss), per range band (rows)
    and bin of ``param`` (columns), over the finished samples' per-frame rows."""
    f = frames.merge(done[["sample_id", param]], on="sample_id")
    if f.empty:
        return pd.DataFrame()
    f = f.assign(
        band=assign_band(f["range_m"].to_numpy(), ALL_BANDS_M),
        miss=~within_requirement(f["range_m"], f["t_err_m"], f["r_err_deg"]),
    )
    col = pd.cut(f[param], bins) if _numeric(f[param]) and f[param].nunique() > bins else f[param].astype(str)
    grid = f.assign(bin=col).pivot_table(index="band", columns="bin", values="miss", aggfunc="mean", observed=True)
    return grid.reindex([b for b in BANDS if b in grid.index])


def _heatmap_figure(frames: pd.DataFrame, done: pd.DataFrame, params: list[str]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(params), figsize=(3.6 * len(params), 3.0), squeeze=False)
    im = None
    for k, (ax, p) in enumerate(zip(axes[0], params, strict=True)):
        g = failure_grid(frames, done, p)
        if g.empty:
            ax.axis("off")
            continue
        im = ax.imshow(g.to_numpy(float), vmin=0, vmax=1, cmap="magma_r", aspect="auto")
        ax.set_yticks(range(len(g.index)), g.index if k == 0 else [""] * len(g.index), fontsize=7)
        labels = [str(c) for c in g.columns]
        ax.set_xticks(range(len(labels)), labels, rotation=40, fontsize=6, ha="right")
        ax.set_title(p, fontsize=8)
        for (r, c), v in np.ndenumerate(g.to_numpy(float)):
            if np.isfinite(v):
                ax.text(c, r, f"{v:.2f}", ha="center", va="center", fontsize=6, color="w" if v > 0.5 else "k")
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label="requirement miss rate")
    return fig


def _sensitivity_figure(sens: pd.DataFrame):
    import matplotlib.pyplot as plt

    metrics = list(dict.fromkeys(sens["metric"]))
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.4 * len(metrics), 2.8), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        g = sens[sens["metric"] == metric].sort_values("rank")
        y = np.arange(len(g))
        e = g["effect"].to_numpy(float)
        err = np.vstack([e - g["low"].to_numpy(float), g["high"].to_numpy(float) - e])
        colors = ["C0" if k == "spearman" else "C1" for k in g["kind"]]
        ax.barh(y, np.nan_to_num(e), xerr=np.nan_to_num(err), color=colors, capsize=2)
        ax.set_yticks(y, g["parameter"], fontsize=7)
        ax.invert_yaxis()
        ax.axvline(0, color="k", lw=0.6)
        ax.set_title(metric, fontsize=8)
        ax.set_xlabel("Spearman rho (blue) / Kruskal eps2 (orange)", fontsize=7)
    fig.tight_layout()
    return fig


def _worst(done: pd.DataFrame, out_dir: Path, n: int = 4) -> str:
    """The worst samples by WORST_BY: their dispersed values, a link to the run folder, thumbnails."""
    if WORST_BY not in done:
        return ""
    worst = done.assign(_k=pd.to_numeric(done[WORST_BY], errors="coerce")).sort_values("_k", ascending=False).head(n)
    parts = []
    for _, r in worst.iterrows():
        run = Path(r["run"])
        href = os.path.relpath(run, out_dir)
        thumb = _thumbnails(run) if (run / "model.npz").is_file() else None
        img = (
            f'<img class="fig" alt="thumbnails {html.escape(r["sample_id"])}" src="data:image/png;base64,{thumb}">'
            if thumb
            else "<p>(no thumbnails: the sample's sequence is not in the cache)</p>"
        )
        parts.append(
            f'<h3><a href="{html.escape(href)}">{html.escape(r["sample_id"])}</a>: {WORST_BY} = {r["_k"]:.3g}</h3>'
            f"<p>{html.escape(r['overrides'])}</p>{img}"
        )
    return "<h2>Worst samples</h2>" + "".join(parts)


def write_sweep_report(folder: Path, out: Path) -> tuple[Path, Path]:
    """Write the sweep's report to ``report_paths(out)`` (checked before any work)."""
    out, md_path = report_paths(out)
    res, meta = load_results(folder)
    frames = read_parquet(Path(folder) / FRAMES) if (Path(folder) / FRAMES).is_file() else pd.DataFrame()
    done = res[res["result"] == "finished"]
    params = [p for p in dispersed_columns(meta) if p in done and done[p].nunique() > 1]
    sens = sensitivity(res, params)
    sobol = sobol_table(res, meta)
    md = format_summary(summary(res)) + "\n" + format_sensitivity(sens) + "\n"
    figs = []
    if len(done) and params:
        figs.append(("Error against each dispersed parameter (running median in black)", _scatter_figure(done, params)))
        if len(frames):
            title = "Requirement miss rate per range band and parameter bin (frames)"
            figs.append((title, _heatmap_figure(frames, done, params)))
        if len(sens):
            figs.append(("Sensitivity of the key metrics (95 % intervals)", _sensitivity_figure(sens)))
    body = "".join(
        f'<h2>{html.escape(t)}</h2><img class="fig" alt="{html.escape(t)}" src="data:image/png;base64,{_png(f)}">'
        for t, f in figs
    )
    if len(sobol):
        body += "<h2>Sobol indices (Saltelli design)</h2>" + sobol.to_html(index=False, float_format="%.3f")
    body += _worst(done, out.parent.resolve())
    counts = ", ".join(f"{k}={v}" for k, v in sorted(res["result"].value_counts().to_dict().items()))
    name = html.escape(meta["spec"]["name"])
    intro = f"<h1>proxbench sweep {name}</h1><p>{html.escape(meta['spec'].get('description', ''))}</p>"
    intro += f"<p>{len(res)} samples: {html.escape(counts)}</p>"
    page = html_page(f"proxbench sweep {meta['spec']['name']}", f"{intro}<pre>{html.escape(md)}</pre>{body}", 1400)
    atomic_write_bytes(out, page.encode())
    atomic_write_bytes(md_path, (MD_MARK + f" of sweep {meta['spec']['name']}\n\n" + md).encode())
    return out, md_path
