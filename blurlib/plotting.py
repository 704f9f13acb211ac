"""Figures of the paper, one function per figure, and the shared style.

Every ``figNN_*`` function draws onto a new figure and returns ``(fig, data)``, where
``data`` is the :class:`pandas.DataFrame` that was plotted; :func:`save_figure` writes both
(``figNN_<name>.png`` at 150 dpi and ``figNN_<name>.csv``), so a test can check the numbers
rather than the pixels. The per-frame figures take the tidy table of
:func:`blurlib.analysis.experiment.paper_results` (one row per frame).

Conventions of every "vs range" figure: one line per lens (colour, :data:`LENS_COLORS`) and
test (line style, :data:`TEST_STYLES`); the x axis is range in mm, **decreasing from left to
right** like the approach; frames whose blur is not valid (``blur_valid`` False: too few
valid blocks or most edges beyond the estimator's range) are left out, which leaves a gap.

The real-camera figures (11-14, notebook 07) take tidy tables with a ``sequence`` column
(one label per image sequence, e.g. ``"img1"``), built by the notebook from
:mod:`blurlib.analysis.experiment` and :mod:`blurlib.analysis.calibrate`; this module computes nothing but the
drawing.

Nothing in the library imports this module (figures are a consumer, not a dependency).
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import matplotlib.pyplot as plt  # the backend comes from MPLBACKEND (Agg in headless runs)
import numpy as np
import pandas as pd
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.colors import ListedColormap
from matplotlib.patches import Circle, Ellipse, Patch, Rectangle
from PIL import Image

from . import teaching
from .analysis import calibrate, coverage, experiment
from .analysis.experiment import ESTIMATOR_LABELS
from .collision.filters import moving_average
from .collision.looming import looming
from .estimate import MAX_SIGMA_PX, BlockStatus, BlurMap, central_window
from .io.datasets import load_synthetic
from .simulate.optics import blur_circle_px, paper_camera

__all__ = [
    "DPI", "LENS_COLORS", "TEST_STYLES", "use_style", "save_figure", "select", "lines_vs_range",
    "fig01_circle_of_confusion", "fig02_blur_map", "fig03_blur_mean", "fig04_blur_std",
    "fig05_looming_raw", "fig06_looming_ma", "fig07_looming_kalman", "fig08_error_raw",
    "fig09_error_ma", "fig10_error_kalman",
    "looming_warning",
    "fig15_looming_corrected", "error_table", "fig11_real_blur_maps", "fig12_real_blur_vs_range",
    "fig13_real_looming", "fig14_real_range_from_blur", "fig16_looming_cues", "fig17_closed_loop",
    "fig20_defocus_explorer", "defocus_explorer", "approach_animation", "fig21_own_camera",
    "fig22_longer_lens",
]

#: Resolution of every saved figure (dots per inch).
DPI = 150
#: One colour per lens preset.
LENS_COLORS = {"25mm": "#1f4e9c", "8mm": "#d1495b", "4.3mm": "#2a9d5c", "50mm": "#7b3294"}
#: One line style per test.
TEST_STYLES = {1: "-", 2: ":"}
_TRUE_STYLE = {"color": "black", "lw": 1.6, "alpha": 0.8}
_FOCUS_STYLE = {"color": "black", "lw": 1.4, "ls": "--", "alpha": 0.8}
_NAME = re.compile(r"^fig\d\d_[A-Za-z0-9_]+$")


def use_style() -> None:
    """Set the shared figure style (fixed DPI, readable fonts, light grid); Agg-safe."""
    plt.rcParams.update({
        "figure.dpi": DPI, "savefig.dpi": DPI, "figure.figsize": (6.4, 4.0),
        "font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 8,
        "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False, "axes.spines.right": False,
        "savefig.bbox": "tight", "image.cmap": "gray",
    })


def save_figure(fig, data: pd.DataFrame, name: str, out_dir) -> tuple[Path, Path]:
    """Write ``out_dir/<name>.png`` (150 dpi) and ``out_dir/<name>.csv`` (the plotted data).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    data : pandas.DataFrame
        What the figure plots.
    name : str
        ``figNN_<name>``, e.g. ``"fig03_blur_mean"``.
    out_dir : str or os.PathLike
        Created if missing.

    Returns
    -------
    (png_path, csv_path)
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"name must look like 'figNN_<name>' (letters, digits, _), got {name!r}")
    if not isinstance(data, pd.DataFrame):
        raise TypeError(f"data must be a pandas.DataFrame, got {type(data).__name__}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png, csv = out / f"{name}.png", out / f"{name}.csv"
    fig.savefig(png, dpi=DPI)
    data.to_csv(csv, index=False, float_format="%.6g")
    return png, csv


def _require(table, columns, name, *, rows: bool = False):
    """A table check: TypeError if not a DataFrame, ValueError naming the missing columns
    (and listing the columns given), or, with ``rows``, saying the table is empty."""
    if not isinstance(table, pd.DataFrame):
        raise TypeError(f"{name} must be a pandas.DataFrame, got {type(table).__name__}")
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ValueError(f"{name} must have columns {missing}, got columns {list(table.columns)}")
    if rows and len(table) == 0:
        raise ValueError(f"{name} has no rows (columns {list(table.columns)}); nothing to plot")


def select(results: pd.DataFrame, lenses=None, tests=None) -> pd.DataFrame:
    """The rows of ``results`` for the given lenses and tests (None: all)."""
    _require(results, [c for c, v in (("lens", lenses), ("test", tests)) if v is not None], "results")
    m = np.ones(len(results), bool)
    if lenses is not None:
        m &= results["lens"].isin(list(lenses)).to_numpy()
    if tests is not None:
        m &= results["test"].isin([int(t) for t in tests]).to_numpy()
    return results.loc[m].reset_index(drop=True)


def _approach_axis(ax, ylabel: str, title: str) -> None:
    ax.set_xlabel("range to target (mm), approach from left to right")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if not ax.xaxis_inverted():
        ax.invert_xaxis()


def lines_vs_range(ax, results: pd.DataFrame, column: str, *, valid_only: bool = True,
                   focus_in_label: bool = False) -> pd.DataFrame:
    """Draw one line per lens x test of ``column`` against ``range_mm``; return the plotted rows.

    Frames with ``blur_valid`` False are left out when ``valid_only`` (their points are set to
    NaN, so the line has a gap); rows where ``column`` is NaN are dropped from the returned data.
    ``focus_in_label`` adds each run's hand focus (``focus_mm``) to its legend entry.
    """
    _require(results, ["lens", "test", "frame", "range_mm", column], "results", rows=True)
    parts = []
    for (lens, test), g in results.groupby(["lens", "test"], sort=False):
        y = g[column].to_numpy(float).copy()
        if valid_only and "blur_valid" in g:
            y[~g["blur_valid"].astype(bool).to_numpy()] = np.nan
        label = f"{lens} test {int(test)}"
        if focus_in_label and "focus_mm" in g:
            label += f", focused at {float(g['focus_mm'].iloc[0]):.0f} mm"
        ax.plot(g["range_mm"], y, color=LENS_COLORS.get(lens, "grey"),
                ls=TEST_STYLES.get(int(test), "-."), lw=1.3, label=label)
        d = pd.DataFrame({"lens": lens, "test": int(test), "frame": g["frame"].to_numpy(),
                          "range_mm": g["range_mm"].to_numpy(float), column: y})
        parts.append(d[np.isfinite(y)])
    return pd.concat(parts, ignore_index=True)


def _true_curves(ax, results: pd.DataFrame, focus: bool = True) -> pd.DataFrame:
    """Both truths of the first run (the same approach for all): the object's looming ``v / R``
    and, where the table has it, the focus-referenced L_f (docs/theory.md, "Two readings of the
    truth")."""
    _require(results, ["lens", "test", "range_mm", "looming_true"], "results", rows=True)
    lens, test = results[["lens", "test"]].iloc[0]
    g = results[(results["lens"] == lens) & (results["test"] == test)]
    out = pd.DataFrame({"range_mm": g["range_mm"].to_numpy(float),
                        "looming_true": g["looming_true"].to_numpy(float)})
    ax.plot(out["range_mm"], out["looming_true"], label="truth: object's looming v/R", **_TRUE_STYLE)
    if focus and "looming_true_focus" in g:
        out["looming_true_focus"] = g["looming_true_focus"].to_numpy(float)
        ax.plot(out["range_mm"], out["looming_true_focus"], label="truth: focus-referenced L_f (R_f = 1 m)",
                **_FOCUS_STYLE)
    return out


def _estimator_panels(results, n_rows: int = 1, height: float = 4.2):
    """The figure's panels: one column per estimator of ``results`` (its ``estimator`` column,
    the paper's first), or one when it has none. Returns ``(fig, axes, groups)``."""
    if "estimator" in results and results["estimator"].nunique() > 1:
        order = [e for e in ESTIMATOR_LABELS if e in set(results["estimator"])]
        order += sorted(set(results["estimator"]) - set(order))
        groups = [(e, results[results["estimator"] == e]) for e in order]
    else:
        groups = [(None, results)]
    k = len(groups)
    fig, axes = plt.subplots(n_rows, k, figsize=(6.4 * k if k > 1 else 6.4, height * n_rows), squeeze=False,
                             sharex=True, sharey="row")
    return fig, axes, groups


def _panel_title(estimator, title):
    return title if estimator is None else f"{title}\n{ESTIMATOR_LABELS.get(estimator, estimator)}"


def _per_frame_figure(results, column, ylabel, title, *, truth=False, zero_line=False, ylim=None,
                      focus_in_label=False):
    need = ["lens", "test", "frame", "range_mm", column] + (["looming_true"] if truth else [])
    _require(results, need, "results", rows=True)  # before a figure is opened
    fig, axes, groups = _estimator_panels(results)
    parts = []
    for ax, (estimator, res) in zip(axes[0], groups):
        data = lines_vs_range(ax, res, column, focus_in_label=focus_in_label)
        if truth:
            data = data.merge(_true_curves(ax, res), on="range_mm", how="left")
        if zero_line:
            ax.axhline(0.0, color="black", lw=0.8)
        if ylim is not None:
            ax.set_ylim(*ylim)
        _approach_axis(ax, ylabel, _panel_title(estimator, title))
        ax.legend(ncol=2, loc="best", fontsize=7)
        parts.append(data if estimator is None else data.assign(estimator=estimator))
    fig.tight_layout()
    return fig, pd.concat(parts, ignore_index=True)


def _error_figure(results, filt: str, title: str):
    """Error (estimate − true) of one filter's looming, a row per truth, a column per estimator."""
    rows = [("error_" + filt, "against the object's looming v/R")]
    if "error_focus_" + filt in results:
        rows.append(("error_focus_" + filt, "against the focus-referenced L_f (R_f = 1 m)"))
    _require(results, ["lens", "test", "frame", "range_mm"] + [c for c, _ in rows], "results", rows=True)
    fig, axes, groups = _estimator_panels(results, n_rows=len(rows), height=3.6)
    parts = []
    for i, (column, against) in enumerate(rows):
        for ax, (estimator, res) in zip(axes[i], groups):
            data = lines_vs_range(ax, res, column)
            ax.axhline(0.0, color="black", lw=0.8)
            _approach_axis(ax, "looming error, estimate − true (1/frame)",
                           _panel_title(estimator, f"{title}, {against}"))
            ax.title.set_fontsize(9)
            if i < len(rows) - 1:
                ax.set_xlabel("")
            ax.legend(ncol=2, loc="best", fontsize=7)
            d = data.rename(columns={column: "error"}).assign(truth="object" if i == 0 else "focus")
            parts.append(d if estimator is None else d.assign(estimator=estimator))
    fig.tight_layout()
    return fig, pd.concat(parts, ignore_index=True)


# --- figure 1: the thin lens ------------------------------------------------------------------
def _schematic(ax) -> None:
    """Thin-lens diagram (arbitrary units, f = 1): an out-of-focus point and its blur circle."""
    f, sf, s, A = 1.0, 4.0, 2.2, 1.3
    vf = 1.0 / (1.0 / f - 1.0 / sf)  # sensor: the image of the focus plane
    v = 1.0 / (1.0 / f - 1.0 / s)    # the image of the nearer point, behind the sensor
    half_c = (A / 2) * (v - vf) / v
    ax.axhline(0, color="grey", lw=0.6)
    ax.add_patch(Ellipse((0, 0), 0.18, A * 1.1, fc="#cde3f5", ec="#1f4e9c", lw=1.2))
    ax.plot([-sf, -sf], [-0.9, 0.9], color="grey", ls="--", lw=1)
    ax.text(-sf, 0.95, "focus plane $s_f$", ha="center", va="bottom", fontsize=8)
    ax.plot([vf, vf], [-0.9, 0.9], color="black", lw=2)
    ax.text(vf, 0.95, "sensor", ha="center", va="bottom", fontsize=8)
    for y in (A / 2, -A / 2):  # in-focus point: rays meet on the sensor
        ax.plot([-sf, 0, vf], [0, y, 0], color="grey", lw=0.8)
    for y in (A / 2, -A / 2):  # nearer point: rays meet behind the sensor
        ax.plot([-s, 0, v], [0, y, 0], color="#d1495b", lw=1.1)
    ax.plot([-s], [0], "o", color="#d1495b", ms=4)
    ax.text(-s, -0.12, "object $s$", ha="center", va="top", fontsize=8, color="#d1495b")
    ax.annotate("", xy=(vf - 0.08, half_c), xytext=(vf - 0.08, -half_c),
                arrowprops={"arrowstyle": "<->", "color": "#d1495b"})
    ax.text(v + 0.1, 0.0, "blur circle $c$", va="center", fontsize=9, color="#d1495b")
    ax.text(0, -A * 0.62, "lens, aperture $A=f/N$", ha="center", va="top", fontsize=8)
    ax.set_xlim(-sf - 0.4, v + 1.4)
    ax.set_ylim(-1.1, 1.2)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title("circle of confusion: $c = A f\\,|s - s_f| / (s (s_f - f))$")


def fig01_circle_of_confusion(lenses=("25mm", "8mm", "4.3mm"), focus_mm: float = 1000.0,
                              ranges_mm=None):
    """Thin-lens schematic and blur-circle diameter (px) vs range for each lens focused at ``focus_mm``.

    Parameters
    ----------
    lenses : sequence of str
        Presets of :func:`blurlib.simulate.optics.paper_camera`.
    focus_mm : float
        Focus distance (mm). Default 1000 (the paper's hand focus).
    ranges_mm : array_like, optional
        Ranges (mm); default 200 to 2000 mm in 10 mm steps.

    Returns
    -------
    fig, data : data has ``lens``, ``range_mm``, ``blur_circle_px``.
    """
    r = np.arange(200.0, 2000.0 + 1e-9, 10.0) if ranges_mm is None else np.asarray(ranges_mm, float)
    data = pd.concat([pd.DataFrame({"lens": lens, "range_mm": r,
                                    "blur_circle_px": blur_circle_px(paper_camera(lens, focus_mm), r)})
                      for lens in lenses], ignore_index=True)
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 4.0), gridspec_kw={"width_ratios": [1.25, 1]})
    _schematic(a0)
    for lens, g in data.groupby("lens", sort=False):
        a1.plot(g["range_mm"], g["blur_circle_px"], color=LENS_COLORS.get(lens, "grey"), label=lens)
    a1.axvline(focus_mm, color="grey", ls="--", lw=0.8)
    a1.set_yscale("log")
    a1.set_ylim(0.05, None)
    _approach_axis(a1, "blur-circle diameter c (px); σ = c/4 for a disc (Fig. 3)",
                   f"thin-lens blur, focused at {focus_mm:g} mm")
    a1.legend()
    fig.tight_layout()
    return fig, data


# --- figure 2: an image and its blur map --------------------------------------------------------
def fig02_blur_map(image, bmap, window=0.5, pixel_map=None):
    """Image beside its blur maps (light = more blur, NaN blocks orange, window drawn).

    The paper's Fig. 2 is its estimator's map: with ``pixel_map`` (per-pixel blur, px, e.g.
    :func:`blurlib.estimate.hu2006_pixel_map`) a middle panel shows it, its colour scale from
    0 to its 99th percentile, so the edges and their penumbra show. blurlib's block map is on
    a scale from 0 to twice the window's median blur: a planar target at one range is blurred
    uniformly, and its map then reads as one grey (the title says so), not as noise stretched
    over the whole scale.

    Parameters
    ----------
    image : numpy.ndarray
        The frame (grey or colour, any dtype).
    bmap : blurlib.estimate.BlurMap
        Its blur map (:func:`blurlib.blur_map`).
    window : float or (x0, y0, x1, y1)
        The averaging window drawn as a rectangle (fraction of each side, or px).
    pixel_map : numpy.ndarray, optional
        ``(H, W)`` per-pixel blur (px), NaN where none.

    Returns
    -------
    fig, data : one row per block: ``row``, ``col``, ``x0_px``, ``y0_px``, ``sigma_px``,
        ``status`` (name), ``in_window``; with ``pixel_map`` also ``pixel_sigma_px`` (the
        median of the block's pixel values, NaN where none).
    """

    if not isinstance(bmap, BlurMap):
        raise TypeError(f"bmap must be a blurlib.BlurMap (blurlib.blur_map(image)), got {type(bmap).__name__}")
    h, w = bmap.image_shape
    if pixel_map is not None and np.shape(pixel_map) != (h, w):
        raise ValueError(f"pixel_map must be {h} x {w} like the image, got shape {np.shape(pixel_map)}")
    x0, y0, x1, y1 = central_window((h, w), window) if np.isscalar(window) else tuple(window)
    in_win = bmap.block_mask((x0, y0, x1, y1))
    ii, jj = np.indices(bmap.sigma.shape)
    data = pd.DataFrame({
        "row": ii.ravel(), "col": jj.ravel(), "x0_px": jj.ravel() * bmap.block,
        "y0_px": ii.ravel() * bmap.block, "sigma_px": bmap.sigma.ravel(),
        "status": [BlockStatus(int(s)).name for s in bmap.status.ravel()],
        "in_window": in_win.ravel(),
    })
    panels = 3 if pixel_map is not None else 2
    fig, axes = plt.subplots(1, panels, figsize=(5.5 * panels, 4.0))
    a0, a1 = axes[0], axes[-1]
    a0.imshow(image, cmap="gray", vmin=0, vmax=255 if np.asarray(image).dtype == np.uint8 else None)
    a0.set_title("input image")
    cmap = plt.get_cmap("gray").with_extremes(bad="#e07a5f")  # NaN blocks: a colour no blur takes
    if pixel_map is not None:
        pm = np.asarray(pixel_map, float)
        b = bmap.block
        tiles = pm[: ii.shape[0] * b, : ii.shape[1] * b].reshape(ii.shape[0], b, ii.shape[1], b)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # blocks without a pixel value
            data["pixel_sigma_px"] = np.nanmedian(tiles.transpose(0, 2, 1, 3).reshape(*ii.shape, -1), axis=2).ravel()
        top = float(np.nanpercentile(pm, 99)) if np.isfinite(pm).any() else 1.0
        im = axes[1].imshow(np.ma.masked_invalid(pm), cmap=cmap, vmin=0.0, vmax=top, interpolation="nearest")
        fig.colorbar(im, ax=axes[1], label="blur σ (px)", fraction=0.04)
        axes[1].set_title("the paper's estimator, per pixel:\nlight = more blur, the penumbra beside edges",
                          fontsize=9)
    img = bmap.to_image()
    med = bmap.stats((x0, y0, x1, y1)).median
    top = 2.0 * med if math.isfinite(med) and med > 0 else None
    im = a1.imshow(np.ma.masked_invalid(img), cmap=cmap, vmin=0.0, vmax=top, interpolation="nearest")
    fig.colorbar(im, ax=a1, label="blur σ (px)", fraction=0.04)
    a1.set_title("blurlib's block map (scale 0 to 2x its median):\nuniform, as a planar target's blur; "
                 "orange = none", fontsize=9)
    for a in axes:
        a.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="#ffb000", lw=1.5))
        a.set_xticks([]), a.set_yticks([])
        a.grid(False)
    fig.tight_layout()
    return fig, data


def looming_warning(table: pd.DataFrame, threshold: float, title: str = ""):
    """One approach's blur and looming per frame, the threshold and where the warning fires.

    The figure of ``blurlib loom`` (:mod:`blurlib.cli`): top, the mean blur (px) of each
    frame; bottom, the raw looming (dots), its moving average (line), the true looming when
    the range is known, the threshold ``v / R_min`` (dashed) and the frames where the warning
    is on (shaded), the first one marked. Frames without a blur (NaN rows) are ticked in red.

    Parameters
    ----------
    table : pandas.DataFrame
        One row per frame: ``frame``, ``blur_mean`` (px), ``looming_raw``, ``looming_ma``
        (1/frame), ``warning`` (bool); optional ``looming_true`` (1/frame).
    threshold : float
        The warning threshold ``v / R_min`` (1/frame).
    title : str
        Figure title.

    Returns
    -------
    fig, data : the plotted columns, one row per frame, and ``threshold``.
    """
    cols = ["frame", "blur_mean", "looming_raw", "looming_ma", "warning"]
    _require(table, cols, "table")
    extra = [c for c in ("range_mm", "looming_true") if c in table]
    data = table[cols + extra].reset_index(drop=True).copy()
    data["threshold"] = float(threshold)
    k = data["frame"].to_numpy()
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True, height_ratios=(1, 1.6))
    a0.plot(k, data["blur_mean"], ".-", ms=3, lw=1, color="#1f4e9c")
    a0.set_ylabel("mean blur (px)")
    missing = k[~np.isfinite(data["blur_mean"].to_numpy(float))]
    for a in (a0, a1):
        for m in missing:
            a.axvline(m, color="#d1495b", lw=0.8, alpha=0.5)
    a1.plot(k, data["looming_raw"], ".", ms=3, color="0.6", label="looming (raw)")
    a1.plot(k, data["looming_ma"], "-", lw=1.6, color="#1f4e9c", label="looming (moving average)")
    if "looming_true" in data:
        a1.plot(k, data["looming_true"], "k-", lw=1.0, alpha=0.7, label="true looming")
    a1.axhline(threshold, color="#d1495b", ls="--", lw=1.2, label=f"threshold v / R_min = {threshold:.3g}")
    warn = data["warning"].to_numpy(bool)
    if warn.any():
        a1.fill_between(k, 0, 1, where=warn, transform=a1.get_xaxis_transform(), color="#ffb000",
                        alpha=0.2, step="mid", label="warning on")
        first = int(k[np.argmax(warn)])
        a1.axvline(first, color="#ffb000", lw=1.5)
        a1.annotate(f"first warning: frame {first}", (first, threshold), xytext=(4, 8),
                    textcoords="offset points", fontsize=8)
    finite = data[["looming_raw", "looming_ma"]].to_numpy(float)
    finite = finite[np.isfinite(finite)]
    if finite.size:  # keep a few wild raw values from flattening the curve
        lo, hi = np.percentile(finite, [2, 98])
        pad = 0.15 * max(hi - lo, threshold)
        a1.set_ylim(min(lo, 0.0) - pad, max(hi, threshold) + pad)
    a1.set_xlabel("frame")
    a1.set_ylabel("looming (1/frame)")
    a1.legend(fontsize=7, loc="upper left")
    if title:
        a0.set_title(title)
    fig.tight_layout()
    return fig, data


# --- figures 3-10: per-frame series -------------------------------------------------------------
def fig03_blur_mean(results):
    """Mean blur σ (px) in the central window vs range, valid frames only; a panel per estimator
    when ``results`` has an ``estimator`` column (:func:`blurlib.analysis.experiment.paper_results_by_estimator`).

    σ is the moment-matched blur, a quarter of the blur circle's diameter c of Fig. 1 for a
    disc (σ = c/4; docs/theory.md, "Notation and units")."""
    return _per_frame_figure(results, "blur_mean", "mean blur σ (px), σ = c/4 for a disc",
                             "mean blur vs range", focus_in_label=True)


def fig04_blur_std(results):
    """Spread of the block blur in the window vs range: the std (px) and, beside it, the
    relative spread std / mean (the paper's "variance largest at the sharpest image" is a
    statement about either). Valid frames only; one row per estimator when ``results`` has
    an ``estimator`` column."""
    _require(results, ["lens", "test", "frame", "range_mm", "blur_std", "blur_mean"], "results", rows=True)
    res = results.assign(blur_rel_spread=results["blur_std"] / results["blur_mean"])
    if "estimator" in res and res["estimator"].nunique() > 1:
        order = [e for e in ESTIMATOR_LABELS if e in set(res["estimator"])]
        groups = [(e, res[res["estimator"] == e]) for e in order]
    else:
        groups = [(None, res)]
    fig, axes = plt.subplots(len(groups), 2, figsize=(12.0, 3.9 * len(groups)), squeeze=False, sharex=True)
    parts = []
    for i, (estimator, g) in enumerate(groups):
        a = lines_vs_range(axes[i, 0], g, "blur_std")
        r = lines_vs_range(axes[i, 1], g, "blur_rel_spread")
        _approach_axis(axes[i, 0], "std of block blur σ (px)", _panel_title(estimator, "spread of blur vs range"))
        _approach_axis(axes[i, 1], "relative spread, std / mean", _panel_title(estimator, "relative spread vs range"))
        for ax in axes[i]:
            ax.title.set_fontsize(9)
            ax.legend(ncol=2, loc="best", fontsize=7)
        d = a.merge(r, on=["lens", "test", "frame", "range_mm"], how="outer")
        parts.append(d if estimator is None else d.assign(estimator=estimator))
    fig.tight_layout()
    return fig, pd.concat(parts, ignore_index=True)


def fig05_looming_raw(results):
    """Raw looming L = Δσ/σ vs range, with both truths: the object's v/R and the
    focus-referenced L_f; a panel per estimator."""
    return _per_frame_figure(results, "looming_raw", "looming (1/frame)", "raw looming vs range",
                             truth=True)


def fig06_looming_ma(results):
    """Moving-average looming vs range, with both truths; a panel per estimator."""
    return _per_frame_figure(results, "looming_ma", "looming (1/frame)",
                             "moving-average looming vs range", truth=True)


def fig07_looming_kalman(results):
    """Kalman-filtered looming vs range, with both truths; a panel per estimator."""
    return _per_frame_figure(results, "looming_kalman", "looming (1/frame)",
                             "Kalman-filtered looming vs range", truth=True)


def fig08_error_raw(results):
    """Raw looming error (estimate − true) vs range: a row per truth, a panel per estimator."""
    return _error_figure(results, "raw", "raw looming error")


def fig09_error_ma(results):
    """Moving-average looming error (estimate − true) vs range, per truth and estimator."""
    return _error_figure(results, "ma", "moving-average looming error")


def fig10_error_kalman(results):
    """Kalman looming error (estimate − true) vs range, per truth and estimator."""
    return _error_figure(results, "kalman", "Kalman looming error")


# --- finite-focus correction (the offsets and tables come from blurlib.analysis.calibrate) ----------------
def fig15_looming_corrected(corrected, ylim=None):
    """Moving-average looming of each looming form vs range, one panel per form, with the truth.

    Parameters
    ----------
    corrected : pandas.DataFrame or dict of str to pandas.DataFrame
        One per-frame table (one panel), e.g. :func:`blurlib.analysis.calibrate.corrected_results`,
        or ``{panel title: table}`` to show forms side by side: the paper's ``L = dc / c``
        (:func:`blurlib.analysis.experiment.paper_results`), the finite-focus line fit
        (:func:`blurlib.analysis.calibrate.corrected_results`) and the corrected form with the floor in
        quadrature (:func:`blurlib.analysis.calibrate.quadrature_results`).
    ylim : (float, float), optional
        Looming axis limits (1/frame), shared by the panels.

    Returns
    -------
    fig, data : the plotted rows (``lens``, ``test``, ``frame``, ``range_mm``, ``looming_ma``,
        ``looming_true``, ``looming_true_focus``), with a ``form`` column (the panel title)
        when a dict was given.
    """
    if isinstance(corrected, pd.DataFrame):
        return _per_frame_figure(corrected, "looming_ma", "looming (1/frame)",
                                 "MA looming, corrected L = Δσ_d/(σ_d + c_f)", truth=True, ylim=ylim)
    if not isinstance(corrected, dict) or not corrected:
        raise TypeError(f"corrected must be a DataFrame or a non-empty dict of DataFrames, "
                        f"got {type(corrected).__name__}")
    k = len(corrected)
    fig, axes = plt.subplots(1, k, figsize=(5.2 * k, 4.2), sharey=True, squeeze=False)
    parts = []
    for ax, (title, table) in zip(axes[0], corrected.items()):
        d = lines_vs_range(ax, table, "looming_ma")
        t = _true_curves(ax, table)
        parts.append(d.merge(t, on="range_mm", how="left").assign(form=str(title)))
        if ylim is not None:
            ax.set_ylim(*ylim)
        _approach_axis(ax, "MA looming (1/frame)" if ax is axes[0][0] else "", str(title))
    axes[0][-1].legend(ncol=2, loc="best", fontsize=7)
    fig.tight_layout()
    return fig, pd.concat(parts, ignore_index=True)


def fig22_longer_lens(forms: dict, lenses=("25mm", "50mm"), ylim=(-0.05, 0.6)):
    """The paper's question, "say a 50mm": MA looming of each form vs range for a short and a long lens.

    Parameters
    ----------
    forms : dict of str to pandas.DataFrame
        ``{panel title: per-frame table}``, e.g. the paper's form
        (:func:`blurlib.analysis.experiment.paper_results`) and the corrected form
        (:func:`blurlib.analysis.calibrate.quadrature_results`).
    lenses : sequence of str
        The lenses drawn (one colour each, :data:`LENS_COLORS`).
    ylim : (float, float)
        Looming axis limits (1/frame).

    Returns
    -------
    fig, data : as :func:`fig15_looming_corrected` with a dict, for ``lenses`` only.
    """
    if not isinstance(forms, dict) or not forms:
        raise TypeError(f"forms must be a non-empty dict of DataFrames, got {type(forms).__name__}")
    return fig15_looming_corrected({k: select(v, lenses) for k, v in forms.items()}, ylim=ylim)


def error_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Mean absolute looming error per lens (rows) and filter (columns), averaged over tests."""
    _require(summary, ["lens", "filter", "mean_abs_error"], "summary")
    t = summary.pivot_table(index="lens", columns="filter", values="mean_abs_error", aggfunc="mean")
    return t.reindex(columns=[c for c in ("raw", "ma", "kalman") if c in t.columns])


# --- figures 11-14: the real fixed-focus camera (notebook 07) ----------------------------------
#: Colours of :class:`blurlib.estimate.BlockStatus` codes 0..7 in the status panels, one per
#: status (a test checks there is one for every status).
STATUS_COLORS = ("#4c72b0", "#dddddd", "#c44e52", "#8172b2", "#dd8452", "#55a868", "#e8c547", "#222222")


def fig11_real_blur_maps(images, bmaps, z_mm, range_mm, window=0.5, vmax_px: float = 10.0):
    """Frames (top), their block blur maps (middle) and block status (bottom), one column each.

    Parameters
    ----------
    images : sequence of numpy.ndarray
        The frames.
    bmaps : sequence of blurlib.estimate.BlurMap
        Their blur maps, same length.
    z_mm, range_mm : sequence of float
        Machine Z and range (mm) of each frame, for the titles and the data.
    window : float or (x0, y0, x1, y1)
        The averaging window; the title gives the median valid blur inside it (px).
    vmax_px : float
        Top of the blur colour scale (px).

    Returns
    -------
    fig, data : one row per block and frame: ``z_mm``, ``range_mm``, ``block_row``,
        ``block_col``, ``sigma_px``, ``status`` (name), ``level``, ``in_window``.
    """


    images, bmaps = list(images), list(bmaps)
    bad = [i for i, b in enumerate(bmaps) if not isinstance(b, BlurMap)]
    if bad:
        raise TypeError(f"bmaps must hold blurlib.BlurMap objects, got {type(bmaps[bad[0]]).__name__} "
                        f"at index {bad[0]}")
    z_mm, range_mm = list(z_mm), list(range_mm)
    if not (len(images) == len(bmaps) == len(z_mm) == len(range_mm)) or not images:
        raise ValueError(f"images, bmaps, z_mm and range_mm must have the same non-zero length, got "
                         f"{len(images)}, {len(bmaps)}, {len(z_mm)}, {len(range_mm)}")
    names = [s.name for s in BlockStatus]
    if len(STATUS_COLORS) < len(names):
        raise RuntimeError(f"STATUS_COLORS has {len(STATUS_COLORS)} colours for {len(names)} statuses")
    cmap_status = ListedColormap(list(STATUS_COLORS[: len(names)]))
    k = len(images)
    fig, ax = plt.subplots(3, k, figsize=(3.4 * k, 10.4), squeeze=False)
    parts, im = [], None
    for j, (img, bm, z, r) in enumerate(zip(images, bmaps, z_mm, range_mm)):
        in_win = bm.block_mask(window)
        ax[0, j].imshow(img)
        ax[0, j].set_title(f"Z = {z:+.0f} mm, R = {r:.0f} mm")
        im = ax[1, j].imshow(bm.to_image(), cmap="gray", vmin=0, vmax=vmax_px)
        ax[1, j].set_title(f"window median σ = {np.nanmedian(bm.sigma[in_win & bm.valid]):.2f} px")
        h, w = img.shape[:2]
        codes = np.repeat(np.repeat(bm.status, bm.block, 0), bm.block, 1)[:h, :w]
        ax[2, j].imshow(codes, cmap=cmap_status, vmin=-0.5, vmax=len(names) - 0.5,
                        interpolation="nearest")
        counts = [f"{n.lower()} {c}" for n, c in bm.reasons().items()]
        ax[2, j].set_title("\n".join(", ".join(counts[i:i + 2]) for i in range(0, len(counts), 2)), fontsize=7)
        for a in ax[:, j]:
            a.set_xticks([]), a.set_yticks([])
            a.grid(False)
        ii, jj = np.indices(bm.sigma.shape)
        parts.append(pd.DataFrame({
            "z_mm": float(z), "range_mm": float(r), "block_row": ii.ravel(), "block_col": jj.ravel(),
            "sigma_px": bm.sigma.ravel(), "status": [BlockStatus(int(c)).name for c in bm.status.ravel()],
            "level": bm.level.ravel().astype(int), "in_window": in_win.ravel()}))
    fig.subplots_adjust(bottom=0.1, hspace=0.45, right=0.9)
    pos = ax[1, -1].get_position()  # the colour bar beside the middle row, never over a panel
    fig.colorbar(im, cax=fig.add_axes([0.92, pos.y0, 0.012, pos.height]), label="blur σ (px)")
    fig.legend(handles=[Patch(color=cmap_status(i), label=n) for i, n in enumerate(names)],
               loc="lower center", ncol=4, fontsize=8, title="block status (bottom row)")
    return fig, pd.concat(parts, ignore_index=True)


def fig12_real_blur_vs_range(blur: pd.DataFrame, model: pd.DataFrame | None = None,
                             focus_mm: float | None = None, model_label: str = "model"):
    """Window mean (left) and median (right) blur vs range for each sequence, across focus.

    Parameters
    ----------
    blur : pandas.DataFrame
        ``sequence``, ``z_mm``, ``range_mm``, ``blur_mean``, ``blur_median``, ``blur_std``,
        ``n_valid_blocks``, ``defocus_per_mm`` (one row per frame).
    model : pandas.DataFrame, optional
        ``range_mm`` and ``blur_px``: a model curve drawn dashed on both panels.
    focus_mm : float, optional
        Focus distance R_f (mm), drawn as a vertical line.
    model_label : str
        Legend of the model curve.

    Returns
    -------
    fig, data : the rows of ``blur`` with ``blur_mean_px``, ``blur_median_px``, ``blur_std_px``.
    """
    cols = ["sequence", "z_mm", "range_mm", "blur_mean", "blur_median", "blur_std", "n_valid_blocks",
            "defocus_per_mm"]
    _require(blur, cols, "blur")
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for seq, g in blur.groupby("sequence", sort=False):
        for a, stat in zip(ax, ("blur_mean", "blur_median")):
            a.plot(g["range_mm"], g[stat], ".-", ms=3, lw=0.8, label=str(seq))
    for a, stat in zip(ax, ("mean", "median")):
        if model is not None:
            _require(model, ["range_mm", "blur_px"], "model")
            a.plot(model["range_mm"], model["blur_px"], "k--", lw=1, label=model_label)
        if focus_mm is not None:
            a.axvline(focus_mm, color="grey", lw=0.8)
            a.annotate("focus R_f", (focus_mm, 0.97), xycoords=("data", "axes fraction"),
                       xytext=(3, 0), textcoords="offset points", color="grey", va="top")
        a.set_title(f"window {stat} of block σ")
        a.legend(fontsize=8)
    for a in ax:
        a.set_xlabel("range R (mm), approach from left to right")
        if not a.xaxis_inverted():
            a.invert_xaxis()  # sharey only: each panel's own x axis, range decreasing as in the approach
    ax[0].set_ylabel("blur σ (px)")
    fig.tight_layout()
    data = blur[cols].rename(columns={"blur_mean": "blur_mean_px", "blur_median": "blur_median_px",
                                      "blur_std": "blur_std_px"}).reset_index(drop=True)
    return fig, data


def fig13_real_looming(loom: pd.DataFrame, ylim=(-0.1, 0.3)):
    """Looming vs range, one panel per looming form: raw (first sequence), MA and Kalman, truth.

    Parameters
    ----------
    loom : pandas.DataFrame
        ``form`` (panel title), ``sequence``, ``offset_px``, ``range_mm``, ``looming_true``,
        ``looming_raw``, ``looming_ma``, ``looming_kalman`` (1/frame), one row per frame,
        as :func:`blurlib.analysis.experiment.looming_table` gives them.
    ylim : (float, float)
        Looming axis limits (1/frame).

    Returns
    -------
    fig, data : those columns of ``loom``.
    """
    cols = ["form", "sequence", "offset_px", "range_mm", "looming_true", "looming_raw", "looming_ma",
            "looming_kalman"]
    _require(loom, cols, "loom")
    forms = list(dict.fromkeys(loom["form"]))
    fig, ax = plt.subplots(1, len(forms), figsize=(6.5 * len(forms), 4.8), sharey=True, squeeze=False)
    for a, form in zip(ax[0], forms):
        part = loom[loom["form"] == form]
        for i, (seq, g) in enumerate(part.groupby("sequence", sort=False)):
            if i == 0:
                a.plot(g["range_mm"], g["looming_raw"], ".", ms=3, color="0.6", label=f"raw {seq}")
                truth = g
            a.plot(g["range_mm"], g["looming_ma"], "-", lw=1.2, label=f"MA {seq}")
            a.plot(g["range_mm"], g["looming_kalman"], ":", lw=1.2, label=f"Kalman {seq}")
        a.plot(truth["range_mm"], truth["looming_true"], "k-", lw=2, label="true looming")
        a.set_title(str(form))
        a.set_xlabel("range (mm)")
        a.set_ylim(*ylim)
        if not a.xaxis_inverted():
            a.invert_xaxis()
        a.legend(fontsize=7, ncol=2)
    ax[0, 0].set_ylabel("looming (1/frame)")
    fig.tight_layout()
    return fig, loom[cols].reset_index(drop=True)


def fig14_real_range_from_blur(ranges: pd.DataFrame, title: str = "", calibration: str | None = None):
    """Range from blur against the true range (left) and its relative error (right).

    Parameters
    ----------
    ranges : pandas.DataFrame
        ``sequence``, ``range_mm`` (true, mm), ``range_est_mm`` (from blur, mm), ``rel_error``,
        ``blur_mean`` (px), one row per frame.
    title : str
        Figure title (e.g. the calibration line).
    calibration : str, optional
        The sequence the line was fitted on, marked in the legend.

    Returns
    -------
    fig, data : those columns, ``range_mm`` renamed ``range_true_mm`` and ``blur_mean`` renamed
        ``blur_mean_px``.
    """
    cols = ["sequence", "range_mm", "range_est_mm", "rel_error", "blur_mean"]
    _require(ranges, cols, "ranges")
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    for seq, g in ranges.groupby("sequence", sort=False):
        tag = " (calibration)" if seq == calibration else ""
        ax[0].plot(g["range_mm"], g["range_est_mm"], ".", ms=4, label=f"{seq}{tag}")
        ax[1].plot(g["range_mm"], g["rel_error"], ".-", ms=3, lw=0.7, label=str(seq))
    hi = float(np.nanmax(ranges["range_mm"])) * 1.1
    ax[0].plot([0, hi], [0, hi], "k--", lw=0.8)
    ax[0].set_xlabel("true range (mm)"), ax[0].set_ylabel("range from blur (mm)")
    ax[1].axhline(0, color="k", lw=0.8)
    ax[1].set_xlabel("true range (mm)"), ax[1].set_ylabel("relative range error (R_blur − R) / R\n(estimate − true)")
    for a in ax:
        a.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    data = ranges[cols].rename(columns={"range_mm": "range_true_mm", "blur_mean": "blur_mean_px"})
    return fig, data.reset_index(drop=True)


# --- extensions: other looming cues, closed loop (notebooks 08 and 09) ---------------------------
def fig16_looming_cues(table: pd.DataFrame, lenses, test: int = 1,
                       forms=("blur_paper", "blur_finite", "scale", "area")):
    """Smoothed looming of each cue vs range, one panel per lens (``cues.compare_cues``)."""
    _require(table, ["lens", "test", "frame", "range_mm", "looming_true", *forms], "table", rows=True)
    fig, axes = plt.subplots(1, len(lenses), figsize=(4.2 * len(lenses), 3.6), sharey=True, squeeze=False)
    for ax, lens in zip(axes[0], lenses):
        d = table[(table["lens"] == lens) & (table["test"] == test)]
        ax.plot(d["range_mm"], d["looming_true"], "k-", lw=2, label="true 20/R")
        for f in forms:
            ax.plot(d["range_mm"], d[f], ".-", ms=3, label=f)
        ax.set(title=lens, xlabel="range (mm)", ylim=(-0.02, 0.3))
        ax.invert_xaxis()
    axes[0][0].set_ylabel("looming (1/frame), MA 15 centred")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    keys = ["lens", "test", "frame", "range_mm", "looming_true"]
    return fig, table[keys + list(forms)].reset_index(drop=True)


def fig17_closed_loop(logs: pd.DataFrame, stops: pd.DataFrame, lenses, ma_window: int,
                      speed_mm: float, r_min_mm: float):
    """Online (trailing-MA) looming of each cue during the closed-loop drives, stops circled."""
    _require(logs, ["lens", "ma_window", "cue", "range_mm", "looming_true", "looming_ma"], "logs",
             rows=True)
    _require(stops, ["lens", "ma_window", "cue", "stopped", "stop_range_mm"], "stops")
    fig, axes = plt.subplots(1, len(lenses), figsize=(4.2 * len(lenses), 3.6), sharey=True, squeeze=False)
    for ax, lens in zip(axes[0], lenses):
        d = logs[(logs["lens"] == lens) & (logs["ma_window"] == ma_window)]
        full = d[d["cue"] == d.groupby("cue").size().idxmax()]
        ax.plot(full["range_mm"], full["looming_true"], "k-", lw=2, label="true 20/R")
        ax.axhline(speed_mm / r_min_mm, color="0.4", ls="--", lw=1, label="v / R_min")
        for cue, g in d.groupby("cue", sort=False):
            line, = ax.plot(g["range_mm"], g["looming_ma"], ".-", ms=3, label=cue)
            s = stops[(stops["lens"] == lens) & (stops["ma_window"] == ma_window) & (stops["cue"] == cue)]
            if len(s) and bool(s["stopped"].iloc[0]):
                ax.plot(s["stop_range_mm"].iloc[0], g["looming_ma"].iloc[-1], "o", ms=9, mfc="none",
                        color=line.get_color())
        ax.axvline(r_min_mm, color="0.7", lw=1)
        ax.set(title=f"{lens}, trailing MA {ma_window}", xlabel="range (mm)", ylim=(-0.02, 0.2))
        ax.invert_xaxis()
    axes[0][0].set_ylabel("looming (1/frame)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    return fig, logs.reset_index(drop=True)


# --- your own camera (notebook 11) -----------------------------------------------------------------
def fig21_own_camera(blur: pd.DataFrame, model: pd.DataFrame, history: pd.DataFrame, r_min_mm: float):
    """A camera's calibration and its online looming: what notebook 11 shows a user.

    Parameters
    ----------
    blur : pandas.DataFrame
        Per-frame blur, columns ``sequence`` (e.g. calibration / test), ``range_mm``,
        ``blur_mean`` (px) (:func:`blurlib.analysis.experiment.sequence_blur` rows).
    model : pandas.DataFrame
        The fitted blur-range model, columns ``range_mm``, ``blur_px``
        (:meth:`blurlib.analysis.calibrate.QuadratureCalibration.blur_at` on a grid).
    history : pandas.DataFrame
        :meth:`blurlib.LoomingMonitor.history` with ``range_mm`` and ``looming_true`` added.
    r_min_mm : float
        The warning's minimum safe range (mm), drawn as a line.

    Returns
    -------
    fig, data : the looming rows (``range_mm``, ``looming_true``, ``looming_raw``,
        ``looming``, ``warning``) with the blur rows (``sequence``, ``range_mm``,
        ``blur_mean``) stacked under them, ``panel`` saying which.
    """
    _require(blur, ["sequence", "range_mm", "blur_mean"], "blur", rows=True)
    _require(model, ["range_mm", "blur_px"], "model", rows=True)
    _require(history, ["range_mm", "looming_true", "looming_raw", "looming", "warning"], "history",
             rows=True)
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    for seq, g in blur.groupby("sequence", sort=False):
        ax[0].plot(g["range_mm"], g["blur_mean"], ".", ms=4, label=str(seq))
    ax[0].plot(model["range_mm"], model["blur_px"], "k--", lw=1, label="fitted lens model")
    ax[0].set_xlabel("range R (mm)")
    ax[0].set_ylabel("window mean blur σ (px)")
    ax[0].set_title("calibration: σ² = σ0² + (K |1/R − 1/R_f|)²")
    ax[0].legend(fontsize=8)
    h = history
    ax[1].plot(h["range_mm"], h["looming_true"], "k-", lw=1.2, label="true looming")
    ax[1].plot(h["range_mm"], h["looming_raw"], ".", ms=3, color="0.6", label="raw (corrected form)")
    ax[1].plot(h["range_mm"], h["looming"], "-", lw=1.5, label="trailing moving average")
    warn = h[h["warning"].astype(bool)]
    if len(warn):
        first = warn.iloc[0]
        ax[1].axvline(first["range_mm"], color="tab:red", lw=1,
                      label=f"warning fires at {first['range_mm']:.0f} mm")
    ax[1].axvline(r_min_mm, color="tab:red", ls=":", lw=1, label=f"R_min = {r_min_mm:g} mm")
    ax[1].invert_xaxis()
    _approach_axis(ax[1], "looming (1/frame)", "online looming and the warning (LoomingMonitor)")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    loom = h[["range_mm", "looming_true", "looming_raw", "looming", "warning"]].assign(panel="looming")
    data = pd.concat([loom, blur[["sequence", "range_mm", "blur_mean"]].assign(panel="blur")],
                     ignore_index=True)
    return fig, data


# --- teaching: the defocus explorer (notebook 10) and the approach animation --------------------
#: Top of the estimator's measuring range (px) for the disc the explorer renders and measures,
#: drawn as a guide: :data:`blurlib.estimate.MAX_SIGMA_PX` (docs/theory.md, "Notation and units").
ESTIMATOR_TOP_PX = MAX_SIGMA_PX["disc"]
_FORM_COLORS = {"true": "black", "paper": "#d1495b", "finite": "#1f4e9c"}


def _ray_panel(ax, view) -> None:
    """Schematic thin-lens ray diagram of a state (not to scale), with its real numbers."""
    o, st = view.optics, view.state
    f, s, sf = st.focal_length_mm, float(st.range_mm), float(st.focus_mm)
    half = 0.5 * min(1.6, max(0.12, 2.8 / st.f_number))  # drawn aperture: 1 at f/2.8
    x_obj = -min(9.0, max(0.4, 4.0 * s / sf))            # focus plane at -4, linear in s
    x_img = min(6.0, 1.0 + (sf - f) / (s - f))           # F at 1, sensor at 2: stretched image side
    ax.axhline(0, color="grey", lw=0.6)
    ax.add_patch(Ellipse((0, 0), 0.22, 2 * half * 1.1, fc="#cde3f5", ec="#1f4e9c", lw=1.2))
    ax.plot([-4, -4], [-0.95, 0.95], color="grey", ls="--", lw=1)
    ax.text(-4, 1.0, f"focus plane\n$s_f$ = {sf:g} mm", ha="center", va="bottom", fontsize=7)
    ax.plot([2, 2], [-0.95, 0.95], color="black", lw=2)
    ax.text(2, 1.0, f"sensor\n$v_f$ = {o['sensor_mm']:.2f} mm", ha="center", va="bottom", fontsize=7)
    for y in (half, -half):
        ax.plot([-4, 0, 2], [0, y, 0], color="grey", lw=0.7)
        x_end = max(x_img, 2.0)  # rays meet at the image, then spread on to the sensor if beyond
        ax.plot([x_obj, 0, x_end], [0, y, y * (1 - x_end / x_img)], color="#d1495b", lw=1.1)
    ax.plot([x_obj], [0], "o", color="#d1495b", ms=4)
    ax.text(x_obj, -0.12, f"target\ns = {s:g} mm", ha="center", va="top", fontsize=7, color="#d1495b")
    c_half = half * abs(x_img - 2.0) / x_img
    ax.plot([2, 2], [-c_half, c_half], color="#d1495b", lw=4, solid_capstyle="butt")
    ax.text(2.15, -0.55, f"blur circle c = {1000 * o['blur_circle_mm']:.1f} µm\n"
                         f"= {o['blur_circle_px']:.2f} px", fontsize=7, color="#d1495b", va="top")
    ax.text(0, -half * 1.15 - 0.05, f"f = {f:g} mm, f/{st.f_number:g}\nA = {o['aperture_mm']:.2f} mm",
            ha="center", va="top", fontsize=7)
    ax.set_xlim(-9.6, 6.4)
    ax.set_ylim(-1.35, 1.45)
    ax.axis("off")
    where = {"near": "nearer than focus", "far": "beyond focus", "focus": "in focus"}[o["side"]]
    ax.set_title(f"thin lens (not to scale; image side stretched): target {where}")


def _coc_panel(ax, view) -> None:
    """The blur circle on the sensor's pixel grid, to scale, with the Gaussian model sigma."""

    o = view.optics
    c, sig = o["blur_circle_px"], o["sigma_px"]
    half = max(3.0, 0.7 * c)
    step = 1 if half <= 12 else (5 if half <= 60 else 20)
    for k in np.arange(-np.ceil(half), np.ceil(half) + 1, step):
        ax.axvline(k - 0.5, color="0.85", lw=0.5)
        ax.axhline(k - 0.5, color="0.85", lw=0.5)
    ax.add_patch(Circle((0, 0), max(c / 2, 1e-3), fc="#f3c4c9", ec="#d1495b", lw=1.2,
                        label=f"disc c = {c:.2f} px"))
    ax.add_patch(Circle((0, 0), sig, fill=False, ec="#1f4e9c", ls="--", lw=1.2,
                        label=f"Gaussian σ = {sig:.2f} px"))
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.grid(False)
    ax.set_xticks([]), ax.set_yticks([])
    grid = "1 px" if step == 1 else f"{step} px"
    ax.set_title(f"circle of confusion (grid {grid})")
    ax.legend(loc="upper right", fontsize=6)


def fig20_defocus_explorer(view):
    """The defocus explorer: ray diagram, blur circle, frame, blur map, blur and looming vs range.

    Parameters
    ----------
    view : blurlib.teaching.DefocusView
        From :func:`blurlib.teaching.explore`.

    Returns
    -------
    fig, data : data is ``view.table()``: the model curves along the approach and one row for
        the current range (``current`` True) with the measured window blur.
    """
    o, st, cur = view.optics, view.state, view.curves
    fig = plt.figure(figsize=(13, 7.6))
    gs = fig.add_gridspec(2, 4, height_ratios=[1, 1.05], hspace=0.35, wspace=0.28)
    a_ray, a_coc = fig.add_subplot(gs[0, :2]), fig.add_subplot(gs[0, 2])
    a_img, a_map = fig.add_subplot(gs[0, 3]), fig.add_subplot(gs[1, 3])
    a_blur, a_loom = fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1:3])
    _ray_panel(a_ray, view)
    _coc_panel(a_coc, view)

    img, bm = view.frame.image, view.bmap

    x0, y0, x1, y1 = central_window(img.shape, st.window)
    a_img.imshow(img, cmap="gray", vmin=0, vmax=255)
    a_img.set_title(f"rendered frame, true σ = {view.frame.sigma_total_px:.2f} px", fontsize=9)
    cmap = plt.get_cmap("gray").with_extremes(bad="#e07a5f")
    im = a_map.imshow(np.ma.masked_invalid(bm.to_image()), cmap=cmap, interpolation="nearest",
                      vmin=0, vmax=max(1.0, 1.5 * o["sigma_px"]))
    fig.colorbar(im, ax=a_map, fraction=0.035, label="σ (px)")
    m = view.measured
    a_map.set_title(f"blur map: window mean {m.mean:.2f} px\n({m.n_valid} of {m.n_blocks} blocks valid)"
                    if m.n_valid else "blur map: no valid block\nin the window", fontsize=9)
    for a in (a_img, a_map):
        a.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="#ffb000", lw=1.2))
        a.set_xticks([]), a.set_yticks([])
        a.grid(False)

    a_blur.axvspan(max(o["dof_near_mm"], cur["range_mm"].min()),
                   min(o["dof_far_mm"], cur["range_mm"].max()), color="#2a9d5c", alpha=0.15,
                   label="depth of field (c ≤ 1 px)")
    a_blur.plot(cur["range_mm"], cur["sigma_px"], color="#1f4e9c", lw=1.4, label="model σ (thin lens + floor)")
    a_blur.axhline(ESTIMATOR_TOP_PX, color="0.4", ls=":", lw=1, label=f"estimator's range ends (σ_max = {ESTIMATOR_TOP_PX:.0f} px, disc)")
    a_blur.axvline(st.focus_mm, color="grey", ls="--", lw=0.8)
    a_blur.plot([st.range_mm], [o["sigma_px"]], "o", color="#1f4e9c", ms=6)
    if np.isfinite(m.mean):
        a_blur.plot([st.range_mm], [m.mean], "x", color="#d1495b", ms=8, mew=2, label="measured (window mean)")
    a_blur.set_yscale("log")
    a_blur.set_ylim(0.2, max(50.0, 1.2 * float(cur["sigma_px"].max())))
    _approach_axis(a_blur, "blur σ (px)", "blur vs range")
    a_blur.legend(fontsize=6, loc="upper left")

    lmax = float(np.nanmax(cur["looming_true"]))
    a_loom.plot(cur["range_mm"], cur["looming_true"], color=_FORM_COLORS["true"], lw=2.2,
                label=f"true looming v/R (v = {st.speed_mm:g} mm/frame)")
    a_loom.plot(cur["range_mm"], cur["looming_paper"], color=_FORM_COLORS["paper"], lw=1.3,
                label="paper's form dc / c")
    a_loom.plot(cur["range_mm"], cur["looming_finite"], color=_FORM_COLORS["finite"], lw=1.3, ls="--",
                label="finite-focus form dc / (c ± c_∞)")
    a_loom.axvline(st.focus_mm, color="grey", ls="--", lw=0.8)
    a_loom.axvline(st.range_mm, color="#ffb000", lw=1.2)
    for key in ("true", "paper", "finite"):
        a_loom.plot([st.range_mm], [o[f"looming_{key}"]], "o", color=_FORM_COLORS[key], ms=5)
    a_loom.set_ylim(-0.5 * lmax, 2.0 * lmax)
    _approach_axis(a_loom, "looming (1/frame)", f"looming from blur; now: true {o['looming_true']:.3f}, "
                   f"paper {o['looming_paper']:.3f}, finite {o['looming_finite']:.3f}")
    a_loom.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"f = {st.focal_length_mm:g} mm, f/{st.f_number:g}, focused at {st.focus_mm:g} mm, "
                 f"target at {st.range_mm:g} mm", fontsize=12)
    return fig, view.table()


def defocus_explorer(focal_length_mm: float = 25.0, f_number: float = 2.8, focus_mm: float = 1000.0,
                     range_mm: float = 700.0, **state):
    """The explorer figure for slider values: :func:`blurlib.teaching.explore`, then :func:`fig20_defocus_explorer`.

    Parameters
    ----------
    focal_length_mm, f_number, focus_mm, range_mm : float
        The sliders (mm, dimensionless, mm, mm).
    **state
        Other fields of :class:`blurlib.teaching.DefocusState` (render size, speed, seed...).

    Returns
    -------
    fig, data : as :func:`fig20_defocus_explorer`.
    """

    return fig20_defocus_explorer(teaching.explore(focal_length_mm=focal_length_mm, f_number=f_number,
                                          focus_mm=focus_mm, range_mm=range_mm, **state))


def _gif_writer(fps: float, colors: int, hold_last_s: float):
    """A PillowWriter that quantises every frame to ``colors`` colours and holds the last one.

    Median-cut quantisation without dithering is deterministic, so the same frames give the
    same bytes; fewer colours and no dither noise also make the GIF much smaller.
    """

    class _Writer(PillowWriter):
        def finish(self):
            frames = [im.convert("RGB").quantize(colors=colors, method=Image.Quantize.MEDIANCUT,
                                                 dither=Image.Dither.NONE) for im in self._frames]
            step = int(round(1000 / self.fps))
            durations = [step] * len(frames)
            durations[-1] = max(step, int(round(1000 * hold_last_s)))
            frames[0].save(self.outfile, save_all=True, append_images=frames[1:], duration=durations,
                           loop=0, optimize=False)

    return _Writer(fps=fps)


def approach_animation(movie, out_path, *, fps: float = 4.0, dpi: int = 90, colors: int = 64,
                       hold_last_s: float = 2.0, ylim=None):
    """Write a GIF of an approach: the frame, its blur map and the looming trace filling in.

    Each animation frame shows one camera frame of ``movie`` (the central window drawn), its
    blur map, and below the looming so far against range: raw ``dr / (r + c_f)`` (grey dots),
    the trailing moving average a robot runs (blue), the true looming (black) and the
    threshold ``v / R_min`` (dashed). From the first frame where the moving average exceeds
    the threshold the panel says so in red and marks that frame.

    Parameters
    ----------
    movie : blurlib.teaching.ApproachMovie
        From :func:`blurlib.teaching.approach_movie`.
    out_path : str or os.PathLike
        The ``.gif`` to write (its folder is created).
    fps : float
        Animation frames per second (> 0). Default 4.
    dpi : int
        Resolution; the figure is 8 x 4.8 inches, so 90 dpi gives 720 x 432 px. Default 90.
    colors : int
        Colours per GIF frame, 2-256 (median cut, no dither). Default 64.
    hold_last_s : float
        How long the last frame stays (s). Default 2.
    ylim : (float, float), optional
        Looming axis limits (1/frame); default from the true looming and the threshold.

    Returns
    -------
    pathlib.Path
        The GIF. Deterministic: the same movie gives the same bytes.
    """

    if not (isinstance(fps, (int, float)) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    if isinstance(colors, bool) or not isinstance(colors, int) or not 2 <= colors <= 256:
        raise ValueError(f"colors must be an integer between 2 and 256, got {colors!r}")
    out = Path(out_path)
    if out.suffix.lower() != ".gif":
        raise ValueError(f"out_path must end in .gif, got {str(out_path)!r}")
    out.parent.mkdir(parents=True, exist_ok=True)

    tab = movie.table
    r = tab["range_mm"].to_numpy(float)
    thr = movie.threshold
    if ylim is None:
        top = max(float(np.nanmax(tab["looming_true"])), thr) * 1.9
        ylim = (-0.2 * top, top)
    vmax = float(np.nanmax([np.nanmax(b.sigma) if np.isfinite(b.sigma).any() else 0.0
                            for b in movie.bmaps] + [1.0]))
    vmax = min(vmax, ESTIMATOR_TOP_PX)

    with plt.rc_context({"figure.dpi": dpi, "savefig.bbox": None, "font.size": 8, "axes.titlesize": 9}):
        fig = plt.figure(figsize=(8, 4.8))
        gs = fig.add_gridspec(2, 2, height_ratios=[1.15, 1], hspace=0.32, wspace=0.1,
                              left=0.08, right=0.97, top=0.87, bottom=0.1)
        a_img, a_map, a_loom = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, :])
        img0, bm0 = movie.images[0], movie.bmaps[0]
        x0, y0, x1, y1 = central_window(np.asarray(img0).shape[:2], movie.window)
        h_img = a_img.imshow(img0, cmap="gray", vmin=0, vmax=255)
        cmap = plt.get_cmap("magma").with_extremes(bad="#3a3a3a")
        h_map = a_map.imshow(np.ma.masked_invalid(bm0.to_image()), cmap=cmap, vmin=0, vmax=vmax,
                             interpolation="nearest")
        fig.colorbar(h_map, ax=a_map, fraction=0.035, pad=0.02)
        for a in (a_img, a_map):
            a.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="#ffb000", lw=1.2))
            a.set_xticks([]), a.set_yticks([])
            a.grid(False)
        a_map.set_title("blur map, σ in px (grey: no estimate)")
        a_loom.plot(r, tab["looming_true"], color="black", lw=1.6, label="true looming v/R")
        a_loom.axhline(thr, color="#d1495b", ls="--", lw=1, label=f"warning: v / R_min (R_min = {movie.r_min_mm:g} mm)")
        a_loom.axvline(movie.r_min_mm, color="0.55", ls=":", lw=1, label="R_min: where an ideal warning fires")
        h_raw, = a_loom.plot([], [], ".", color="0.6", ms=3, label="raw looming from blur")
        h_ma, = a_loom.plot([], [], "-", color="#1f4e9c", lw=1.8, label=f"trailing MA {movie.ma_window}")
        h_now, = a_loom.plot([], [], "o", color="#1f4e9c", ms=5)
        h_warn = a_loom.axvline(np.nan, color="#d1495b", lw=1.5)
        a_loom.set_xlim(r.max() + 10, r.min() - 10)
        a_loom.set_ylim(*ylim)
        a_loom.set_xlabel("range to target (mm)")
        a_loom.set_ylabel("looming (1/frame)")
        a_loom.legend(loc="upper left", fontsize=7, ncol=2)
        title = fig.suptitle("", fontsize=10, y=0.985)
        form = "dr / r" if movie.offset_px == 0 else f"dr / (r + {movie.offset_px:.2f} px)"

        def draw(j):
            k = movie.shown[j]
            h_img.set_data(movie.images[j])
            h_map.set_data(np.ma.masked_invalid(movie.bmaps[j].to_image()))
            upto = tab.iloc[: k + 1]
            h_raw.set_data(upto["range_mm"], upto["looming_raw"])
            h_ma.set_data(upto["range_mm"], upto["looming_ma"])
            h_now.set_data([r[k]], [tab["looming_ma"].iloc[k]])
            blur = tab["blur_mean"].iloc[k]
            a_img.set_title(f"frame {k}: range {r[k]:.0f} mm, window blur "
                            + (f"{blur:.2f} px" if np.isfinite(blur) else "n/a"))
            fired = 0 <= movie.first_warning <= k
            if fired:
                rw = r[movie.first_warning]
                h_warn.set_xdata([rw, rw])
                title.set_text(f"WARNING since {rw:.0f} mm: looming {form} > v / R_min")
                title.set_color("#d1495b")
            else:
                h_warn.set_xdata([np.nan, np.nan])
                title.set_text(f"{movie.name}: approaching at {movie.speed_mm:g} mm/frame, looming {form}")
                title.set_color("black")
            return h_img, h_map, h_raw, h_ma, h_now, h_warn, title

        anim = FuncAnimation(fig, draw, frames=len(movie.shown), blit=False)
        anim.save(out, writer=_gif_writer(fps, colors, hold_last_s), dpi=dpi)
        plt.close(fig)
    return out


def write_approach_animation(data="data/synthetic", out="figures/approach_8mm.gif", *, lens: str = "8mm",
                             test: int = 1, calibrate_test: int = 2, r_min_mm: float = 400.0,
                             ma_window: int = 15, every: int = 2, cache="build/cache"):
    """The approach GIF that ``make figures`` writes (``blurlib dev animate``), with its table.

    Measures the rendered approach ``<data>/<lens>/test<test>`` (``make data``; the measured
    table is :func:`blurlib.analysis.experiment.paper_results`, cached in ``cache``), calibrates
    the finite-focus offset c_f (px) on another test of the same lens
    (:func:`blurlib.analysis.calibrate.calibrate_focus_offset`; ``calibrate_test=0``: the
    paper's form, c_f = 0), and writes :func:`approach_animation` of
    :func:`blurlib.teaching.approach_movie` to ``out`` with a CSV of the plotted table beside it.

    Returns
    -------
    (pathlib.Path, blurlib.teaching.ApproachMovie, float)
        The GIF written, the movie drawn and the offset c_f used (px).

    Raises
    ------
    ValueError
        ``data`` holds no run of ``lens`` and ``test`` (or of ``calibrate_test``).
    """
    config = experiment.PAPER
    results = experiment.paper_results(config, data, cache=cache)
    run = results[(results["lens"] == lens) & (results["test"] == test)].reset_index(drop=True)
    if run.empty:
        raise ValueError(f"no run lens={lens!r} test={test} in data {str(data)!r} (make data renders them)")
    offset = 0.0
    if calibrate_test:
        cal = results[(results["lens"] == lens) & (results["test"] == calibrate_test)]
        if cal.empty:
            raise ValueError(f"calibrate_test={calibrate_test}: no run of lens {lens!r} with that test in "
                             f"{str(data)!r} to calibrate on (0 uses the paper's form)")
        offset = float(calibrate.calibrate_focus_offset(cal)["offset"].iloc[0])
    seq = load_synthetic(data, lens=lens, test=test)
    movie = teaching.approach_movie(seq, r_min_mm=r_min_mm, offset_px=offset, ma_window=ma_window,
                                    every=every, window=config.window, blur=run)
    path = approach_animation(movie, out)
    movie.table.to_csv(path.with_suffix(".csv"), index=False, float_format="%.6g")
    return path, movie, offset


# --- the studies of lines and texture (notebooks 11 and 13; blurlib.analysis.coverage measures) ---
def plot_texture_approach(approaches, *, ma_window: int = 15):
    """Figure: per approach (rows of :func:`texture_approach`, one per lens), the blur of each
    setting against the truth, and its moving-average looming against the true looming.

    Returns
    -------
    (matplotlib.figure.Figure, pandas.DataFrame)
        The figure and its data: one row per (lens, setting, frame) with ``blur_mean``,
        ``sigma_total_px``, ``looming_ma``, ``looming_true`` (``v / R``) and
        ``looming_true_blur_ma`` (the moving-average looming of the true blur: what a perfect
        blur estimator gives, dashed).
    """


    fig, axes = plt.subplots(len(approaches), 2, figsize=(11, 3.4 * len(approaches)), squeeze=False,
                             constrained_layout=True)
    data = []
    for (axb, axl), df in zip(axes, approaches):
        lens, tex = df["lens"].iloc[0], df["texture"].iloc[0]
        first = df[df["setting"] == df["setting"].iloc[0]].sort_values("frame")
        axb.plot(first["range_mm"], first["sigma_total_px"], "k-", lw=2, label="truth")
        for label, g in df.groupby("setting", sort=False):
            lt = experiment.looming_table(g.sort_values("frame").reset_index(drop=True), ma_window=ma_window)
            b = lt["blur_mean"].where(lt["blur_valid"])
            axb.plot(lt["range_mm"], b, "o-", ms=3, label=f"{label} ({100 * lt['blur_valid'].mean():.0f} % frames)")
            axl.plot(lt["range_mm"], lt["looming_ma"], "-", label=label)
            lt["looming_true_blur_ma"] = moving_average(looming(lt["sigma_total_px"].to_numpy(float)), ma_window, mode="centred")
            data.append(lt[["lens", "setting", "frame", "range_mm", "blur_mean", "sigma_total_px",
                            "looming_ma", "looming_true", "looming_true_blur_ma"]])
        axl.plot(first["range_mm"], data[-1]["looming_true"], "k-", lw=2, label="true (v / R)")
        axl.plot(first["range_mm"], data[-1]["looming_true_blur_ma"], "k--", lw=1.5, label="true blur's")
        axb.set(xlabel="range (mm)", ylabel="blur sigma (px)", title=f"{tex}, {lens} lens: blur",
                xlim=(first["range_mm"].max(), first["range_mm"].min()))
        axl.set(xlabel="range (mm)", ylabel="looming (1/frame)",
                title=f"looming, moving average {ma_window}", xlim=axb.get_xlim())
        axb.legend(fontsize=8)
        axl.legend(fontsize=8)
    return fig, pd.concat(data, ignore_index=True)


def plot_blur_map_pair(frame, table: pd.DataFrame, after: str = "after (step + line)"):
    """Figure: the frame, its blur map before and after the line model (or the texture model:
    ``after`` is the third panel's title), and the models used."""

    ny, nx = int(table["row"].max()) + 1, int(table["col"].max()) + 1
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.6), constrained_layout=True)
    axes[0].imshow(frame.image, cmap="gray", vmin=0, vmax=255)
    axes[0].set_title(f"frame, true blur {frame.sigma_total_px:.2f} px")
    vmax = 2.0 * frame.sigma_total_px
    for ax, col, title in ((axes[1], "sigma_before", "before (step)"),
                           (axes[2], "sigma_after", after)):
        im = ax.imshow(table[col].to_numpy().reshape(ny, nx), vmin=0, vmax=vmax, cmap="viridis")
        fin = np.isfinite(table[col]).mean()
        ax.set_title(f"{title}: {100 * fin:.0f} % blocks")
    fig.colorbar(im, ax=axes[1:3], label="blur sigma (px)", shrink=0.8)
    codes = {"NONE": 0, "STEP": 1, "LINE": 2, "GRATING": 3, "TEXTURE": 4}
    m = table["model"].map(codes).to_numpy().reshape(ny, nx)
    cmap = ListedColormap(["#dddddd", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"])
    axes[3].imshow(m, cmap=cmap, vmin=-0.5, vmax=4.5)
    if (table["model"] == "TEXTURE").any():
        axes[3].set_title("model: grey none, blue step, orange line,\ngreen grating, red texture")
    else:
        axes[3].set_title("model: grey none, blue step,\norange line, green grating")
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
        ax.grid(False)
    return fig


def plot_coverage(table: pd.DataFrame):
    """Figure: % finite and median error against sigma per input, before (dashed) and after."""

    t = table[table["model"].isin(["all", "patch"])]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for i, (inp, g) in enumerate(t.groupby("input")):
        c = f"C{i}"
        for tag, ls in (("before", "--"), ("after", "-")):
            h = g[g["lines"] == tag].sort_values("sigma")
            axes[0].plot(h["sigma"], 100 * h["finite"], ls, color=c, marker="o",
                         label=f"{inp} ({tag})")
            axes[1].plot(h["sigma"], 100 * h["err"], ls, color=c, marker="o")
    axes[0].axhline(80, color="k", lw=0.8, ls=":")
    axes[1].axhline(10, color="k", lw=0.8, ls=":")
    axes[1].axhline(15, color="grey", lw=0.8, ls=":")
    axes[0].set(xlabel="true blur sigma (px)", ylabel="blocks / patches with an estimate (%)", ylim=(0, 105))
    axes[1].set(xlabel="true blur sigma (px)", ylabel="median relative error (%)", yscale="log")
    axes[0].legend(fontsize=7, ncol=2)
    return fig


def plot_scene(df: pd.DataFrame):
    """Figure: each patch's estimate against the true blur over a :func:`texture_rows` sweep,
    one panel per scene and PSF: the patches (thin), their median (bold), the truth (dashed)
    and the truth with the scene's own blur in quadrature (dotted, ``floor_px`` of
    :func:`scene_summary`).

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`texture_rows`.

    Returns
    -------
    matplotlib.figure.Figure
    """

    _, by_scene = coverage.scene_summary(df)
    groups = list(df.groupby(["texture", "psf"]))
    fig, axes = plt.subplots(1, len(groups), figsize=(4.2 * len(groups), 3.8), squeeze=False,
                             constrained_layout=True)
    for ax, ((tex, psf), g) in zip(axes[0], groups):
        for _, p in g.groupby("patch"):
            p = p.sort_values("truth")
            ax.plot(p["truth"], p["est"], color="0.7", lw=0.7)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            med = g.groupby("truth")["est"].median()
        ax.plot(med.index, med.to_numpy(), "o-", color="C0", lw=2, label="median patch")
        t = np.linspace(0.0, float(g["truth"].max()), 100)
        ax.plot(t, t, "k--", lw=1, label="truth")
        r = by_scene[(by_scene["texture"] == tex) & (by_scene["psf"] == psf)].iloc[0]
        if math.isfinite(r.floor_px):
            ax.plot(t, np.sqrt(t**2 + r.floor_px**2), "k:", lw=1,
                    label=f"truth and the scene's own {r.floor_px:.2f} px")
        rho = f"rho {r.rho_median:.2f}" if math.isfinite(r.rho_median) else "no rho"
        ax.set(xlabel="true blur sigma (px)", ylabel="patch estimate (px)", xlim=(0, None), ylim=(0, None),
               title=f"{tex}, {psf}: {100 * r.finite:.0f} % finite, {rho}")
        ax.legend(fontsize=7)
    return fig
