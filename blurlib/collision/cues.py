"""Looming cues other than blur, measured from the image alone: the projected texture scale.

A texture printed on the obstacle is imaged at the lateral magnification ``m = f / (s - f)``
(:func:`blurlib.simulate.optics.magnification`), so any length measured in the image, here the
spacing of the checkerboard's edge lines (the side of a square, ``X m / p`` pixels for a
square of ``X`` mm and a pixel pitch ``p`` mm), grows as ``1 / (s - f)``; its square, the
projected area of a square, as ``1 / (s - f)**2``. Either gives looming with no
calibration: :func:`blurlib.collision.looming.looming` with ``power=1`` on the scale, ``power=2`` on
the area (the exact discrete forms agree to rounding), or Sahin & Gaudiano's first-order
``L = Ȧ / (2A)`` [1]_ on the area.

Note that the cue is exact for the range measured from the lens's front focal point,
``s - f``: against the looming of ``s`` it overestimates by ``s / (s - f)`` (1.14 for the
25 mm lens at 200 mm, 1.02 for the 4.3 mm lens). And it needs at least two edge lines per
axis in the window: a lens whose square outgrows the window (the 25 mm lens nearer than
about 600 mm in the central half of a 640 x 480 frame) has no scale cue there (NaN).

Texture density (Raviv & Joarder [2]_) is, for this target, the reciprocal of the scale and
carries the same information; it is not computed separately.

References
----------
.. [1] P. Sahin and P. Gaudiano, "Visual looming as a range-sensing cue for mobile robot
       obstacle avoidance", Proc. Int. Symp. Computational Intelligence in Robotics and
       Automation, 1998, doi:10.1109/CIRA.1998.680461.
.. [2] D. Raviv and K. Joarder, "The visual looming navigation cue: a unified approach",
       Computer Vision and Image Understanding 79(3), 2000, doi:10.1006/cviu.2000.0868.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .._checks import _abbrev, _int, _number
from .filters import moving_average
from .looming import looming, true_looming
from ..io.datasets import ImageSequence
from ..io.datasets import load_synthetic

__all__ = ["projected_scale", "edge_line_positions", "sequence_cues", "cue_looming_table", "synthetic_cues",
           "compare_cues", "cue_errors", "COMPARED_FORMS"]


def _image(image) -> np.ndarray:
    if image is None or isinstance(image, (str, bytes)):
        raise TypeError(f"image must be a 2-D numeric array (grey, px), got {_abbrev(image)}")
    arr = np.asarray(image)
    if arr.dtype.kind not in "uif":
        raise TypeError(f"image must be a 2-D numeric array (grey, px), got dtype {arr.dtype}")
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        arr = arr[..., :3].mean(axis=2)
    if arr.ndim != 2:
        raise ValueError(f"image must be a 2-D array (grey) or (H, W, 3), got shape {arr.shape}")
    if min(arr.shape) < 8:
        raise ValueError(f"image must be at least 8 x 8 px, got shape {arr.shape}")
    return arr.astype(np.float64, copy=False)


def _window(window, shape) -> tuple[int, int, int, int]:
    h, w = shape
    if isinstance(window, tuple) and len(window) == 4:
        x0, y0, x1, y1 = (int(v) for v in window)
        if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h and x1 - x0 >= 8 and y1 - y0 >= 8):
            raise ValueError(f"window must be a rectangle (x0, y0, x1, y1) of at least 8 x 8 px "
                             f"inside the {w} x {h} image, got {window!r}")
        return x0, y0, x1, y1
    f = _number("window", window, "a fraction in (0, 1] or a tuple (x0, y0, x1, y1) in px")
    if not (0 < f <= 1):
        raise ValueError(f"window must be a fraction in (0, 1] or (x0, y0, x1, y1), got {window!r}")
    ww, hh = max(8, int(round(w * f))), max(8, int(round(h * f)))
    x0, y0 = (w - ww) // 2, (h - hh) // 2
    return x0, y0, x0 + ww, y0 + hh


def edge_line_positions(profile, rel_threshold: float = 0.3, min_snr: float = 20.0, *,
                        return_widths: bool = False):
    """Sub-pixel positions (px) of the peaks of an edge-strength profile.

    Each run of samples above ``rel_threshold`` times the profile's peak height (above its
    median, the no-edge baseline) is one line; its position is the centroid of the profile
    minus half the run's maximum, over the run. Runs touching either end are cut by the
    window and dropped.

    Parameters
    ----------
    profile : array_like, shape (n,)
        Edge strength per column (or row), e.g. the summed absolute gradient; sample ``i``
        sits at position ``i`` px.
    rel_threshold : float
        Fraction of the peak height, in (0, 1), that separates lines from background.
    min_snr : float
        The highest peak must exceed this many times the profile's noise (robust standard
        deviation of its sample-to-sample differences over sqrt 2), else no line is
        reported: an edge blurred over tens of pixels is a low, noisy hump whose noise
        would split into false lines.

    return_widths : bool
        Also return each line's run width (px).

    Returns
    -------
    numpy.ndarray or (numpy.ndarray, numpy.ndarray)
        Line positions (px), increasing; empty if none (and their widths, px).
    """
    p = np.asarray(profile, float)
    if p.ndim != 1:
        raise ValueError(f"profile must be 1-D, got shape {p.shape}")
    thr = _number("rel_threshold", rel_threshold, "a fraction in (0, 1)")
    if not (0 < thr < 1):
        raise ValueError(f"rel_threshold must be a fraction in (0, 1), got {rel_threshold!r}")
    p = p - np.median(p)
    top = p.max(initial=0.0)
    noise = 1.4826 * np.median(np.abs(np.diff(p))) / np.sqrt(2.0) if p.size > 2 else 0.0
    if not top > 0 or top < min_snr * noise:
        return (np.empty(0), np.empty(0)) if return_widths else np.empty(0)
    above = p > thr * top
    edges = np.diff(np.concatenate([[0], above.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    keep = (starts > 0) & (stops < p.size)
    starts, stops = starts[keep], stops[keep]
    if starts.size == 0:
        return (np.empty(0), np.empty(0)) if return_widths else np.empty(0)
    pos, width = _runs(p, starts, stops)
    if return_widths:
        return pos, width
    return pos


def _runs(p, starts, stops):
    x = np.arange(p.size, dtype=float)
    out = np.empty(starts.size)
    for i, (a, b) in enumerate(zip(starts, stops)):  # a few dozen lines at most
        seg = p[a:b]
        w = np.clip(seg - 0.5 * seg.max(), 0.0, None)
        out[i] = np.dot(w, x[a:b]) / w.sum()
    return out, (stops - starts).astype(float)


def _spacing(lines, min_lines: int) -> tuple[float, int]:
    """Least-squares spacing (px) of lines on a regular grid, allowing missed lines.

    NaN unless the lines sit on a regular grid (residual < 10 % of the spacing) and are
    narrow against it (every run narrower than half the spacing: a hump blurred over tens
    of pixels that the threshold split in two is not two lines)."""
    pos, width = lines
    if pos.size < min_lines or pos.size < 2:
        return np.nan, int(pos.size)
    d = np.diff(pos)
    t0 = np.median(d)
    if not t0 > 0:
        return np.nan, int(pos.size)
    k = np.rint((pos - pos[0]) / t0)
    if np.unique(k).size != k.size:
        return np.nan, int(pos.size)
    kc = k - k.mean()
    t = float(np.dot(kc, pos - pos.mean()) / np.dot(kc, kc))
    resid = pos - pos.mean() - t * kc
    if np.max(np.abs(resid)) > 0.1 * t or np.max(width) > 0.5 * t:
        return np.nan, int(pos.size)
    return t, int(pos.size)


def projected_scale(image, window=0.5, *, min_lines: int = 2, rel_threshold: float = 0.3,
                    details: bool = False):
    """Projected size of a grid texture (px): the spacing of its edge lines, sub-pixel.

    The absolute horizontal (vertical) gradient is summed down the columns (along the rows)
    of the window, giving a profile whose peaks are the texture's vertical (horizontal)
    edge lines (:func:`edge_line_positions`, centroids to a fraction of a pixel whatever
    the blur, since a symmetric PSF keeps a blurred edge's peak symmetric). A least-squares
    line through the positions against their grid index gives the spacing per axis; the two
    axes are averaged, weighted by their number of gaps. For the checkerboard this is the
    side of a square, ``X m / p`` (px), which grows as ``1 / (s - f)``.

    Parameters
    ----------
    image : array_like, shape (H, W) or (H, W, 3)
        Grey (or RGB, averaged) image, any numeric dtype (DN).
    window : float or (x0, y0, x1, y1)
        The central fraction of each side (default 0.5, the paper's window) or a rectangle
        (px).
    min_lines : int
        Lines needed per axis for that axis to count (>= 2).
    rel_threshold : float
        See :func:`edge_line_positions`.
    details : bool
        Also return a dict with ``scale_x_px``, ``scale_y_px``, ``n_lines_x``, ``n_lines_y``.

    Returns
    -------
    float or (float, dict)
        The spacing (px); NaN if neither axis has ``min_lines`` lines (the texture is
        coarser than the window, or there is no texture).

    Raises
    ------
    TypeError
        ``image`` is not a numeric array, ``window`` is neither a number nor a 4-tuple,
        ``min_lines`` is not an int.
    ValueError
        ``image`` is not 2-D (or H x W x 3) or smaller than 8 x 8, ``window`` is not in
        (0, 1] or not inside the image, ``min_lines < 2``.

    Examples
    --------
    >>> from blurlib.simulate.camera import Checkerboard, render
    >>> from blurlib.simulate.optics import paper_camera, magnification
    >>> cam = paper_camera("8mm")
    >>> img = render(cam, Checkerboard(), 600.0, seed=0).image
    >>> expected = 30.0 * magnification(cam.lens, 600.0) / cam.pixel_pitch_mm
    >>> abs(projected_scale(img) / expected - 1) < 0.01
    True
    """
    img = _image(image)
    min_lines = _int("min_lines", min_lines, 2)
    x0, y0, x1, y1 = _window(window, img.shape)
    sub = img[y0:y1, x0:x1]
    gx = np.abs(np.diff(sub, axis=1)).sum(axis=0)  # at x0 + i + 0.5
    gy = np.abs(np.diff(sub, axis=0)).sum(axis=1)
    tx, nx = _spacing(edge_line_positions(gx, rel_threshold, return_widths=True), min_lines)
    ty, ny = _spacing(edge_line_positions(gy, rel_threshold, return_widths=True), min_lines)
    wx = nx - 1 if np.isfinite(tx) else 0
    wy = ny - 1 if np.isfinite(ty) else 0
    scale = (wx * np.nan_to_num(tx) + wy * np.nan_to_num(ty)) / (wx + wy) if wx + wy else np.nan
    scale = float(scale)
    if details:
        return scale, {"scale_x_px": tx, "scale_y_px": ty, "n_lines_x": nx, "n_lines_y": ny}
    return scale


def sequence_cues(sequence, window=0.5, **kwargs) -> pd.DataFrame:
    """Per-frame image cues of a sequence: projected scale and area, one row per frame.

    Parameters
    ----------
    sequence : blurlib.io.datasets.ImageSequence or sequence of 2-D arrays
        Frames in approach order; an ``ImageSequence`` also gives ``range_mm``.
    window : float or (x0, y0, x1, y1)
        Measurement window (:func:`projected_scale`). Default the central half.
    **kwargs
        Passed to :func:`projected_scale` (``min_lines``, ``rel_threshold``).

    Returns
    -------
    pandas.DataFrame
        ``frame``, ``range_mm`` (mm; NaN if unknown), ``scale_px`` (px), ``area_px2``
        (``scale_px**2``, px²), ``scale_x_px``, ``scale_y_px``, ``n_lines_x``, ``n_lines_y``.
    """

    if isinstance(sequence, ImageSequence):
        frames, rng = sequence.frames, sequence.range_mm
    elif isinstance(sequence, (list, tuple)):
        frames, rng = sequence, None
    else:
        raise TypeError(f"sequence must be a blurlib.io.datasets.ImageSequence or a list of images, "
                        f"got {type(sequence).__name__}")
    rows = []
    for i in range(len(frames)):
        s, d = projected_scale(frames[i], window, details=True, **kwargs)
        rows.append({"frame": i, "scale_px": s, "area_px2": s * s, **d})
    df = pd.DataFrame(rows, columns=["frame", "scale_px", "area_px2", "scale_x_px", "scale_y_px",
                                     "n_lines_x", "n_lines_y"])
    n = len(df)
    df.insert(1, "range_mm", np.full(n, np.nan) if rng is None else np.asarray(rng, float))
    return df


def cue_looming_table(cues: pd.DataFrame, *, dt: float = 1.0, ma_window: int = 15,
                      ma_mode: str = "centred") -> pd.DataFrame:
    """Looming from the projected-scale and area cues, with errors against true looming.

    Parameters
    ----------
    cues : pandas.DataFrame
        From :func:`sequence_cues`: ``range_mm`` (mm), ``scale_px``, ``area_px2``.
    dt : float
        Time per frame (default 1: looming per frame).
    ma_window, ma_mode
        Moving average (:func:`blurlib.collision.filters.moving_average`); ``"centred"`` as the paper
        smoothed offline, ``"trailing"`` for what a robot can run.

    Returns
    -------
    pandas.DataFrame
        The input plus ``looming_scale_raw`` / ``_ma`` (``power=1`` on the scale, equal to
        ``power=2`` on the area), ``looming_area_raw`` / ``_ma`` (Sahin & Gaudiano's
        first-order ``ΔA / (2A)``), and where the range is known ``looming_true`` and
        ``error_scale_ma``, ``error_area_ma`` (estimate minus true, 1/frame).
    """
    if not isinstance(cues, pd.DataFrame):
        raise TypeError(f"cues must be a pandas.DataFrame from sequence_cues, got {type(cues).__name__}")
    missing = [c for c in ("range_mm", "scale_px", "area_px2") if c not in cues]
    if missing:
        raise ValueError(f"cues is missing the columns {missing} (expected sequence_cues's table), "
                         f"got columns {list(cues.columns)}")
    df = cues.copy()
    df["looming_scale_raw"] = looming(df["scale_px"].to_numpy(float), dt, power=1)
    df["looming_area_raw"] = 0.5 * looming(df["area_px2"].to_numpy(float), dt, power=1)
    for c in ("scale", "area"):
        df[f"looming_{c}_ma"] = moving_average(df[f"looming_{c}_raw"].to_numpy(), ma_window, mode=ma_mode)
    rng = df["range_mm"].to_numpy(float)
    if rng.size and np.all(np.isfinite(rng)):
        df["looming_true"] = true_looming(rng, dt)
        for c in ("scale", "area"):
            df[f"error_{c}_ma"] = df[f"looming_{c}_ma"] - df["looming_true"]
    return df


def synthetic_cues(data_root="data/synthetic", lenses=("25mm", "8mm", "4.3mm"), tests=(1, 2), *,
                   window=1.0, ma_window: int = 15, ma_mode: str = "centred") -> pd.DataFrame:
    """The projected-scale cue and its looming on the ``make data`` sequences, one tidy table.

    Parameters
    ----------
    data_root : str or os.PathLike
        Root of the rendered sequences (:func:`blurlib.io.datasets.load_synthetic`).
    lenses : sequence of str
        Lens names.
    tests : sequence of int
        Test runs per lens.
    window : float or (x0, y0, x1, y1)
        Measurement window (:func:`projected_scale`); default the whole frame.
    ma_window, ma_mode
        Moving average (:func:`cue_looming_table`).

    Returns
    -------
    pandas.DataFrame
        ``lens``, ``test`` and the columns of :func:`cue_looming_table`, one row per frame.
    """

    parts = []
    for lens in lenses:
        for test in tests:
            seq = load_synthetic(data_root, lens, int(test))
            tab = cue_looming_table(sequence_cues(seq, window), ma_window=ma_window, ma_mode=ma_mode)
            tab.insert(0, "lens", lens)
            tab.insert(1, "test", int(test))
            parts.append(tab)
    return pd.concat(parts, ignore_index=True)


#: The looming forms compared in :func:`compare_cues` (columns of its table).
COMPARED_FORMS = ("blur_paper", "blur_finite", "scale", "area")


def compare_cues(results: pd.DataFrame, finite: pd.DataFrame, scale: pd.DataFrame) -> pd.DataFrame:
    """One table of the smoothed looming of every cue, per frame, side by side.

    Parameters
    ----------
    results : pandas.DataFrame
        :func:`blurlib.analysis.experiment.paper_results` (blur looming in the paper's form).
    finite : pandas.DataFrame
        :func:`blurlib.analysis.calibrate.corrected_results` (blur looming with the focus offset).
    scale : pandas.DataFrame
        :func:`synthetic_cues` (projected-scale and area looming).

    Returns
    -------
    pandas.DataFrame
        ``lens``, ``test``, ``frame``, ``range_mm``, ``looming_true`` and the moving-average
        looming (1/frame) of each form in :data:`COMPARED_FORMS`. A form is NaN on frames
        whose own cue was not measured (a blur not valid, no scale), although the moving
        average would bridge such gaps: each form is judged only where it saw something.
    """
    for name, df, cols in (("results", results, ["range_mm", "blur_valid", "looming_true", "looming_ma"]),
                           ("finite", finite, ["looming_ma"]),
                           ("scale", scale, ["scale_px", "looming_scale_ma", "looming_area_ma"])):
        if not isinstance(df, pd.DataFrame):
            raise TypeError(f"{name} must be a pandas DataFrame, got {type(df).__name__}")
        missing = [c for c in ["lens", "test", "frame"] + cols if c not in df]
        if missing:
            raise ValueError(f"{name} is missing the columns {missing}")
    keys = ["lens", "test", "frame"]
    table = (results[keys + ["range_mm", "blur_valid", "looming_true", "looming_ma"]]
             .rename(columns={"looming_ma": "blur_paper"})
             .merge(finite[keys + ["looming_ma"]].rename(columns={"looming_ma": "blur_finite"}), on=keys)
             .merge(scale[keys + ["scale_px", "looming_scale_ma", "looming_area_ma"]]
                    .rename(columns={"looming_scale_ma": "scale", "looming_area_ma": "area"}), on=keys))
    valid = table["blur_valid"].astype(bool)
    table.loc[~valid, ["blur_paper", "blur_finite"]] = np.nan
    table.loc[table["scale_px"].isna(), ["scale", "area"]] = np.nan
    return table


def cue_errors(table: pd.DataFrame, forms=COMPARED_FORMS) -> pd.DataFrame:
    """Mean |looming - true| (1/frame) and coverage (fraction of frames with a value) per
    lens and form of a :func:`compare_cues` table; index (lens, cue)."""
    missing = [c for c in ["lens", "looming_true", *forms] if c not in table]
    if missing:
        raise ValueError(f"table is missing the columns {missing} (expected compare_cues' table)")
    long = table.melt(id_vars=["lens", "looming_true"], value_vars=list(forms), var_name="cue", value_name="L")
    long["abs_error"] = (long["L"] - long["looming_true"]).abs()
    return long.groupby(["lens", "cue"]).agg(mae=("abs_error", "mean"),
                                             coverage=("L", lambda s: s.notna().mean()))
