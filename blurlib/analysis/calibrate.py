"""Calibration of blur against range: defocus, side of focus, the blur-vs-1/R line, c_f.

Thin lens (docs/theory.md, "Thin lens and the circle of confusion" and "Looming"): a target at range R seen through a lens focused at
R_f has a blur-circle diameter proportional to the defocus ``|1/R - 1/R_f|``. Nearer than
focus the blur is therefore a straight line in ``1/R``::

    blur = K / R + b,        b = -K / R_f (plus the estimator's in-focus floor),

and ``c_f = -b`` is the finite-focus offset of the looming ``L = dc / (c + c_f)``. This module
fits that line (:func:`fit_blur_vs_inverse_range`, a :class:`BlurRangeCalibration` that also
inverts it: range from blur), splits a sweep that crosses focus into its near and far side
(:func:`select_side`), ranks blur against defocus per side (:func:`spearman_by_side`) and
recomputes a run's looming with the fitted offset (:func:`calibrate_focus_offset`,
:func:`corrected_results`).

The in-focus floor adds to the defocus in quadrature, not linearly, so the line misfits near
focus. :func:`fit_blur_quadrature` fits ``sigma^2 = sigma0^2 + (K |1/R - 1/R_f|)^2`` instead
(a :class:`QuadratureCalibration` that predicts the blur, inverts it for range on a given
side of focus, NaN with a reason where it cannot, and gives the corrected looming
``L = dc / (c + c_f)`` on the defocus part ``c = sqrt(sigma^2 - sigma0^2)``);
:func:`calibrate_quadrature` and :func:`quadrature_results` do it per run of the experiment
(docs/theory.md, "The corrected form"). The line fits stay for comparison.

The fits use the known ranges of the frames: they are a calibration, not part of the
estimator (which never sees the ground truth).

References
----------
The looming cue and the paper's form ``L = dr / r``: "Monocular Vision, Optical Blur and
Visual Looming as a Basis for Mobile Robot Obstacle Avoidance".
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .._checks import _abbrev, _choice, _number, _positive, _series
from .experiment import looming_table
from ..simulate.optics import paper_camera
from ..simulate.optics import Camera, blur_constant_mm2
from ..collision.looming import looming as _looming
from ..collision.monitor import STATISTICS, LoomingMonitor
from ..estimate.models import _check_psf
from ..estimate.psf_measure import MeasuredPSF, measure_psf, psf_from_dict
from ..estimate.psf_tables import load_tables, save_tables
from ..io.datasets import read_image

__all__ = [
    "BlurRangeCalibration",
    "defocus",
    "select_side",
    "fit_blur_vs_inverse_range",
    "spearman_by_side",
    "focus_from_both_sides",
    "thin_lens_blur",
    "calibrate_focus_offset",
    "corrected_results",
    "QuadratureCalibration",
    "ROBUST_SCALE",
    "CalibrationWarning",
    "RANGE_REASONS",
    "fit_blur_quadrature",
    "calibrate_quadrature",
    "quadrature_results",
    "paper_form_bias",
    "corrected_looming_table",
    "frame_set",
    "range_from_blur_test",
    "range_error_summary",
    "LensCalibration",
    "CALIBRATION_VERSION",
    "CALIBRATION_VERSIONS_READ",
    "FRAME_RULES",
    "FIT_CHOICES",
    "blur_column",
    "calibrate_lens",
    "load_calibration",
    "measure_frames",
    "range_table",
]

SIDES = ("near", "far")


def defocus(range_mm, focus_mm):
    """Thin-lens defocus ``|1/R - 1/R_f|`` (1/mm).

    The blur-circle diameter of a thin lens is proportional to it (docs/theory.md, "Thin lens and the circle of confusion").

    Parameters
    ----------
    range_mm : float or array_like
        Range R of the target (mm), positive; NaN passes through as NaN.
    focus_mm : float
        Focus distance R_f (mm), positive; ``inf`` for a lens focused at infinity.

    Returns
    -------
    float or numpy.ndarray
        ``|1/R - 1/R_f|`` (1/mm), a float for a scalar ``range_mm``.

    Examples
    --------
    >>> round(defocus(50.0, 100.0), 12)
    0.01
    >>> defocus([25.0, 100.0, 200.0], 100.0).round(12).tolist()
    [0.03, 0.0, 0.005]
    """
    r = _series("range_mm", range_mm, allow_scalar=True)
    f = _positive("focus_mm", focus_mm, allow_inf=True)
    if np.any(r[np.isfinite(r)] <= 0) or np.any(np.isinf(r)):
        raise ValueError(f"range_mm must be positive finite ranges (mm), got {_abbrev(range_mm)}")
    d = np.abs(1.0 / r - 1.0 / f)
    return float(d) if d.ndim == 0 else d


def _interval(name: str, value) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a pair (lo, hi) of numbers, got {_abbrev(value)}") from None
    lo = _number(name, lo, "a pair (lo, hi) of numbers")
    hi = _number(name, hi, "a pair (lo, hi) of numbers")
    if not (lo <= hi):
        raise ValueError(f"{name} must be a pair (lo, hi) with lo <= hi, got {_abbrev(value)}")
    return lo, hi


def select_side(table: pd.DataFrame, side: str, *, near, far, column: str = "z_mm") -> pd.DataFrame:
    """The rows of ``table`` on one side of focus: ``lo <= table[column] <= hi``.

    A sweep that crosses focus gives the same blur at two ranges, one each side of R_f, so
    calibration and looming use one side only; the intervals are given explicitly (they are
    a property of the data set, not something the blur can tell).

    Parameters
    ----------
    table : pandas.DataFrame
        One row per frame, with ``column``.
    side : {"near", "far"}
        Which interval to keep.
    near, far : (float, float)
        Inclusive intervals ``(lo, hi)`` of ``column`` (its units, e.g. mm of machine Z).
    column : str
        The column the intervals refer to (default ``"z_mm"``; ``"range_mm"`` also works).

    Returns
    -------
    pandas.DataFrame
        The selected rows in their original order, index reset.

    Examples
    --------
    >>> t = pd.DataFrame({"z_mm": [10.0, -50.0, -60.0, -70.0]})
    >>> select_side(t, "near", near=(-95, -52), far=(-48, 20))["z_mm"].tolist()
    [-60.0, -70.0]
    """
    if not isinstance(table, pd.DataFrame):
        raise TypeError(f"table must be a pandas.DataFrame, got {type(table).__name__}")
    if side not in SIDES:
        raise ValueError(f"side must be 'near' or 'far', got {_abbrev(side)}")
    intervals = {"near": _interval("near", near), "far": _interval("far", far)}
    if column not in table.columns:
        raise ValueError(f"column must name a column of table, got {column!r} "
                         f"(columns {list(table.columns)})")
    lo, hi = intervals[side]
    v = table[column].to_numpy(float)
    return table.loc[(v >= lo) & (v <= hi)].reset_index(drop=True)


@dataclass(frozen=True)
class BlurRangeCalibration:
    """The straight line ``blur = slope_px_mm / R + intercept_px`` fitted nearer than focus.

    Attributes
    ----------
    slope_px_mm : float
        K (px mm): blur per unit of inverse range.
    intercept_px : float
        b (px): the blur the line gives at infinite range; ``-K / R_f`` for an ideal thin
        lens plus whatever in-focus floor the estimator adds.
    n_frames : int
        Number of finite (range, blur) pairs the line was fitted to. NaN slope and
        intercept when fewer than two distinct ranges were available.
    """

    slope_px_mm: float
    intercept_px: float
    n_frames: int

    @property
    def focus_offset_px(self) -> float:
        """c_f = -b (px): the finite-focus offset of ``L = dc / (c + c_f)`` (docs/theory.md, "Looming")."""
        return -self.intercept_px

    @property
    def implied_focus_mm(self) -> float:
        """R_f = K / c_f (mm) implied by the line; NaN unless c_f > 0."""
        c_f = self.focus_offset_px
        return self.slope_px_mm / c_f if c_f > 0 else math.nan

    def blur_at(self, range_mm):
        """The fitted blur ``K / R + b`` (px) at ``range_mm`` (mm)."""
        r = _series("range_mm", range_mm, allow_scalar=True)
        out = self.slope_px_mm / r + self.intercept_px
        return float(out) if out.ndim == 0 else out

    def range_from_blur(self, blur):
        """Invert the line: ``R = K / (blur - b)`` (mm), NaN where ``blur <= b`` or NaN.

        Parameters
        ----------
        blur : float or array_like
            Window blur (px), the statistic the line was fitted to.

        Returns
        -------
        float or numpy.ndarray
            Range (mm).
        """
        g = _series("blur", blur, allow_scalar=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(g > self.intercept_px, self.slope_px_mm / (g - self.intercept_px), np.nan)
        return float(r) if r.ndim == 0 else r

    def relative_range_error(self, range_mm, blur):
        """``(R_from_blur - R) / R`` per frame (dimensionless), NaN where not invertible.

        Parameters
        ----------
        range_mm : array_like
            True range (mm).
        blur : array_like
            Window blur (px), same length.
        """
        r = _series("range_mm", range_mm, allow_scalar=True)
        g = _series("blur", blur, allow_scalar=True)
        if r.shape != g.shape:
            raise ValueError(f"range_mm and blur must have the same length, got {r.shape} and {g.shape}")
        return (self.range_from_blur(g) - r) / r


def fit_blur_vs_inverse_range(range_mm, blur) -> BlurRangeCalibration:
    """Least-squares line ``blur = K / R + b`` over the finite (range, blur) pairs.

    Nearer than focus the thin-lens blur is ``K |1/R - 1/R_f| = K/R - K/R_f`` (docs/theory.md, "Looming": ``c + c_f`` proportional to ``1/s``), a straight line in ``x = 1/R``. Pairs where
    either value is NaN are left out.

    Parameters
    ----------
    range_mm : array_like
        Range of each frame (mm), positive.
    blur : array_like
        Window blur of each frame (px), same length; NaN for frames without an estimate.

    Returns
    -------
    BlurRangeCalibration
        ``slope_px_mm`` K, ``intercept_px`` b, ``n_frames``; NaN K and b when fewer than
        two distinct finite ranges remain.

    Examples
    --------
    >>> r = np.array([20.0, 25.0, 40.0, 50.0])
    >>> cal = fit_blur_vs_inverse_range(r, 100.0 / r - 1.5)
    >>> round(cal.slope_px_mm, 9), round(cal.intercept_px, 9), cal.n_frames
    (100.0, -1.5, 4)
    >>> round(cal.range_from_blur(2.5), 9)
    25.0
    """
    r = _series("range_mm", range_mm)
    g = _series("blur", blur)
    if r.shape != g.shape:
        raise ValueError(f"range_mm and blur must have the same length, got {r.size} and {g.size}")
    if np.any(r[np.isfinite(r)] <= 0):
        raise ValueError(f"range_mm must be positive ranges (mm), got {_abbrev(range_mm)}")
    ok = np.isfinite(r) & np.isfinite(g)
    x, y = 1.0 / r[ok], g[ok]
    n = int(ok.sum())
    if n < 2:
        return BlurRangeCalibration(math.nan, math.nan, n)
    dx = x - x.mean()
    sxx = float(dx @ dx)
    if sxx == 0.0:
        return BlurRangeCalibration(math.nan, math.nan, n)
    slope = float(dx @ (y - y.mean())) / sxx
    return BlurRangeCalibration(slope, float(y.mean() - slope * x.mean()), n)


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation (average ranks for ties) of two finite arrays."""
    ra = pd.Series(a).rank().to_numpy()
    rb = pd.Series(b).rank().to_numpy()
    if ra.std() == 0 or rb.std() == 0:
        return math.nan
    return float(np.corrcoef(ra, rb)[0, 1])


def spearman_by_side(table: pd.DataFrame, focus_mm: float, *, near, far, column: str = "z_mm",
                     stats=("blur_mean", "blur_median")) -> pd.DataFrame:
    """Spearman rho between each blur statistic and the defocus ``|1/R - 1/R_f|``, per side.

    On both sides of focus the thin-lens blur grows with the defocus, so rho near 1 on each
    side means the blur ranks the frames the way the optics says.

    Parameters
    ----------
    table : pandas.DataFrame
        One row per frame: ``range_mm`` (mm), ``column`` and the ``stats`` columns (px).
    focus_mm : float
        Focus distance R_f (mm).
    near, far, column
        As in :func:`select_side`.
    stats : sequence of str
        Blur columns to rank (default the window mean and median).

    Returns
    -------
    pandas.DataFrame
        One row per side x stat: ``side``, ``stat``, ``rho``, ``n_valid`` (frames with a
        finite blur), ``n_frames``; rho is NaN with fewer than 3 valid frames.
    """
    rows = []
    for side in SIDES:
        part = select_side(table, side, near=near, far=far, column=column)
        d = defocus(part["range_mm"].to_numpy(float), focus_mm)
        for stat in stats:
            if stat not in part.columns:
                raise ValueError(f"stats must name columns of table, got {stat!r}")
            b = part[stat].to_numpy(float)
            ok = np.isfinite(b) & np.isfinite(d)
            rho = _spearman(b[ok], d[ok]) if ok.sum() > 2 else math.nan
            rows.append({"side": side, "stat": stat, "rho": rho, "n_valid": int(ok.sum()),
                         "n_frames": len(part)})
    return pd.DataFrame(rows)


def _require(results, columns, name="results"):
    if not isinstance(results, pd.DataFrame):
        raise TypeError(f"{name} must be a pandas.DataFrame, got {type(results).__name__}")
    missing = [c for c in columns if c not in results.columns]
    if missing:
        raise ValueError(f"{name} must have columns {missing}, got columns {list(results.columns)}")


def calibrate_focus_offset(results: pd.DataFrame) -> pd.DataFrame:
    """Per run, the blur offset c_f from a straight-line fit of blur against 1/range.

    Nearer than focus, ``c + c_f = K / s`` (docs/theory.md, "Looming"): the least-squares line
    ``blur_mean = slope / range_mm + intercept`` (:func:`fit_blur_vs_inverse_range`) over
    the valid frames (``blur_valid``) of each lens x test gives ``offset = -intercept`` (px)
    and ``slope`` (px mm).

    Parameters
    ----------
    results : pandas.DataFrame
        Tidy per-frame table (:func:`blurlib.analysis.experiment.paper_results`): ``lens``, ``test``,
        ``range_mm`` (mm), ``blur_mean`` (px), ``blur_valid``.

    Returns
    -------
    pandas.DataFrame
        ``lens``, ``test``, ``offset`` (px), ``slope`` (px mm), ``n_frames``.
    """
    _require(results, ["lens", "test", "range_mm", "blur_mean", "blur_valid"])
    rows = []
    for (lens, test), g in results.groupby(["lens", "test"], sort=False):
        blur = g["blur_mean"].where(g["blur_valid"].astype(bool)).to_numpy(float)
        cal = fit_blur_vs_inverse_range(g["range_mm"].to_numpy(float), blur)
        rows.append({"lens": lens, "test": int(test), "offset": cal.focus_offset_px,
                     "slope": cal.slope_px_mm, "n_frames": cal.n_frames})
    return pd.DataFrame(rows)


_BLUR_COLUMNS = ["frame", "range_mm", "blur_mean", "blur_std", "blur_median", "n_valid_blocks",
                 "n_window_blocks", "n_beyond_range"]


def corrected_results(results: pd.DataFrame, offsets: pd.DataFrame, *, ma_window: int = 15,
                      ma_mode: str = "centred", focus_mm: float | None = 1000.0) -> pd.DataFrame:
    """The looming columns recomputed with the finite-focus offset, ``L = dc / (c + c_f)``.

    Calls :func:`blurlib.analysis.experiment.looming_table` per run with ``offset`` from ``offsets``
    (:func:`calibrate_focus_offset`).

    Parameters
    ----------
    results : pandas.DataFrame
        Tidy per-frame table (:func:`blurlib.analysis.experiment.paper_results`).
    offsets : pandas.DataFrame
        ``lens``, ``test``, ``offset`` (px), one row per run of ``results``.
    ma_window : int
        Moving-average window (frames).
    ma_mode : str
        Moving-average mode (:func:`blurlib.collision.filters.moving_average`).
    focus_mm : float, optional
        Focus distance R_f (mm) of the focus-referenced truth (the paper's 1 m;
        :func:`blurlib.analysis.experiment.looming_table`).

    Returns
    -------
    pandas.DataFrame
        Same rows and columns as ``results``, looming and error columns replaced.
    """
    _require(results, ["lens", "test"] + _BLUR_COLUMNS)
    _require(offsets, ["lens", "test", "offset"], "offsets")
    off = {(r.lens, int(r.test)): float(r.offset) for r in offsets.itertuples()}
    parts = []
    for (lens, test), g in results.groupby(["lens", "test"], sort=False):
        if (lens, int(test)) not in off:
            raise ValueError(f"offsets must have a row for every run of results, "
                             f"got none for lens {lens!r} test {int(test)}")
        tab = looming_table(g[_BLUR_COLUMNS].reset_index(drop=True), ma_window=ma_window,
                                        ma_mode=ma_mode, offset=off[(lens, int(test))],
                                        focus_mm=focus_mm)
        out = g.reset_index(drop=True).copy()
        for col in tab.columns.difference(_BLUR_COLUMNS):
            out[col] = tab[col].to_numpy()
        parts.append(out)
    return pd.concat(parts, ignore_index=True)


def focus_from_both_sides(near: BlurRangeCalibration, far: BlurRangeCalibration) -> dict:
    """Focus distance and in-focus floor from the blur-vs-1/R lines fitted on each side.

    With the thin lens and an additive floor b_0, nearer than focus ``blur = K/R - K/R_f + b_0``
    and beyond focus ``blur = -K/R + K/R_f + b_0``: the two slopes are ``+K`` and ``-K`` and
    the intercepts ``b_0 -/+ K/R_f``. So ``K = (K_near - K_far) / 2``,
    ``b_0 = (b_near + b_far) / 2`` and ``R_f = K / ((b_far - b_near) / 2)``.

    Parameters
    ----------
    near, far : BlurRangeCalibration
        :func:`fit_blur_vs_inverse_range` on the near side and on the far side.

    Returns
    -------
    dict
        ``slope_px_mm`` (K, px mm), ``slope_asymmetry`` ((K_near + K_far) / K, 0 for a
        symmetric lens), ``floor_px`` (b_0, px) and ``focus_mm`` (R_f, mm; NaN unless the
        intercepts straddle the floor).

    Examples
    --------
    >>> n = BlurRangeCalibration(100.0, -1.5, 10)   # 100/R - 100/50 + 0.5
    >>> f = BlurRangeCalibration(-100.0, 2.5, 10)   # -100/R + 100/50 + 0.5
    >>> {k: round(v, 9) for k, v in focus_from_both_sides(n, f).items()}
    {'slope_px_mm': 100.0, 'slope_asymmetry': 0.0, 'floor_px': 0.5, 'focus_mm': 50.0}
    """
    for name, cal in (("near", near), ("far", far)):
        if not isinstance(cal, BlurRangeCalibration):
            raise TypeError(f"{name} must be a BlurRangeCalibration, got {type(cal).__name__}")
    k = 0.5 * (near.slope_px_mm - far.slope_px_mm)
    half_gap = 0.5 * (far.intercept_px - near.intercept_px)
    return {"slope_px_mm": k,
            "slope_asymmetry": (near.slope_px_mm + far.slope_px_mm) / k if k else math.nan,
            "floor_px": 0.5 * (near.intercept_px + far.intercept_px),
            "focus_mm": k / half_gap if half_gap > 0 and k > 0 else math.nan}


def thin_lens_blur(range_mm, slope_px_mm: float, focus_mm: float, floor_px: float = 0.0):
    """Model blur ``K |1/R - 1/R_f| + f0`` (px), on both sides of focus.

    Parameters
    ----------
    range_mm : float or array_like
        Range R (mm), positive.
    slope_px_mm : float
        K (px mm), e.g. ``focus_from_both_sides(...)["slope_px_mm"]``.
    focus_mm : float
        R_f (mm).
    floor_px : float
        Additive in-focus floor f0 (px).

    Examples
    --------
    >>> round(thin_lens_blur(50.0, 100.0, 100.0, 0.5), 12)
    1.5
    """
    k = _number("slope_px_mm", slope_px_mm, "a number (px mm)")
    f0 = _number("floor_px", floor_px, "a number (px)")
    return k * defocus(range_mm, focus_mm) + f0


# --- the in-focus floor in quadrature ------------------------------------------------------------
#: Why :meth:`QuadratureCalibration.range_from_blur` gives NaN for a frame (``"ok"`` otherwise).
RANGE_REASONS = {
    "ok": "inverted",
    "nan_blur": "the blur is NaN (no estimate for this frame)",
    "at_floor": "blur <= sigma0: the defocus part is zero or imaginary, so the range is "
                "anywhere within the depth of field",
    "beyond_infinity": "far side: the defocus part is at least c_f = K / R_f, more than an "
                       "object at infinity shows, outside the thin-lens model",
    "no_fit": "the calibration has no finite constants (too few frames)",
}


def _defocus_part(g: np.ndarray, floor_px: float) -> np.ndarray:
    """``sqrt(max(g^2 - floor^2, 0))``, NaN where ``g`` is NaN."""
    with np.errstate(invalid="ignore"):
        c = np.sqrt(np.maximum(g**2 - floor_px**2, 0.0))
    return np.where(np.isnan(g), np.nan, c)


class CalibrationWarning(UserWarning):
    """A blur could not be turned into a range (NaN returned); the message gives the reason."""


def _side(side) -> str:
    if side not in SIDES:
        raise ValueError(f"side must be 'near' or 'far', got {_abbrev(side)}")
    return side


@dataclass(frozen=True)
class QuadratureCalibration:
    """Blur against range with the in-focus floor in quadrature: ``sigma^2 = sigma0^2 + (K d)^2``.

    ``d = |1/R - 1/R_f|`` is the thin-lens defocus (:func:`defocus`). The defocus blur of a
    thin lens is ``K d`` (px) on both sides of focus, and an in-focus floor ``sigma0`` (the
    lens's own blur, the pixel's area, the estimator's resolution) adds to it in quadrature,
    because the variances of convolved kernels add (docs/theory.md, "The corrected form").
    Fitted by :func:`fit_blur_quadrature`.

    Attributes
    ----------
    slope_px_mm : float
        K (px mm): defocus blur per unit of defocus.
    focus_mm : float
        R_f (mm): the focus distance, fitted or given; ``inf`` for a lens focused at infinity.
    floor_px : float
        sigma0 (px): the in-focus floor, >= 0.
    focus_fitted : bool
        True when R_f was fitted, False when it was given.
    n_frames : int
        Number of finite (range, blur) pairs the model was fitted to.
    residuals_px : tuple of float
        Measured minus fitted blur (px) per input pair, NaN for the pairs left out.
    status : str
        ``"ok"``, or why the constants are NaN (``"too few frames"``, ``"no defocus"``).

    Examples
    --------
    >>> cal = QuadratureCalibration(100.0, 50.0, 0.6, True, 3, (0.0, 0.0, 0.0))
    >>> round(cal.blur_at(25.0), 9)        # sqrt(0.6^2 + (100 * (1/25 - 1/50))^2)
    2.088061302
    >>> round(cal.defocus_px(2.088061302), 6), round(cal.focus_offset_px, 9)
    (2.0, 2.0)
    >>> g = float(cal.blur_at(100.0))       # beyond focus: c = 100 * (1/50 - 1/100) = 1 px
    >>> round(cal.range_from_blur(g, "far"), 6), round(cal.range_from_blur(g, "near"), 6)
    (100.0, 33.333333)
    """

    slope_px_mm: float
    focus_mm: float
    floor_px: float
    focus_fitted: bool
    n_frames: int
    residuals_px: tuple = field(default=(), repr=False)
    status: str = "ok"

    @property
    def focus_offset_px(self) -> float:
        """c_f = K / R_f (px): the defocus blur an object at infinity shows (0 if R_f is inf)."""
        return self.slope_px_mm / self.focus_mm

    @property
    def rms_residual_px(self) -> float:
        """Root-mean-square residual (px) over the fitted pairs; NaN without any."""
        r = np.asarray(self.residuals_px, float)
        r = r[np.isfinite(r)]
        return float(np.sqrt(np.mean(r**2))) if r.size else math.nan

    def blur_at(self, range_mm):
        """The model blur ``sqrt(sigma0^2 + (K |1/R - 1/R_f|)^2)`` (px) at ``range_mm`` (mm)."""
        d = defocus(range_mm, self.focus_mm)
        out = np.sqrt(self.floor_px**2 + (self.slope_px_mm * np.asarray(d)) ** 2)
        return float(out) if np.ndim(out) == 0 else out

    def defocus_px(self, blur):
        """The defocus part ``c = sqrt(max(sigma^2 - sigma0^2, 0))`` (px) of a measured blur.

        Parameters
        ----------
        blur : float or array_like
            Measured blur sigma (px), the statistic the model was fitted to; NaN stays NaN.

        Returns
        -------
        float or numpy.ndarray
            c (px), 0 where ``blur <= sigma0``.
        """
        c = _defocus_part(_series("blur", blur, allow_scalar=True), self.floor_px)
        return float(c) if c.ndim == 0 else c

    def range_reasons(self, blur, side: str = "near"):
        """Per blur value, the key of :data:`RANGE_REASONS`: ``"ok"`` or why the range is NaN.

        Parameters
        ----------
        blur : float or array_like
            Measured blur sigma (px).
        side : {"near", "far"}
            The side of focus the target is known to be on (blur cannot tell).

        Returns
        -------
        str or numpy.ndarray of str
        """
        _side(side)
        g = _series("blur", blur, allow_scalar=True)
        out = np.full(g.shape, "ok", dtype=object)
        if not (math.isfinite(self.slope_px_mm) and math.isfinite(self.floor_px)
                and self.slope_px_mm > 0 and self.focus_mm > 0):
            out[...] = "no_fit"
        else:
            with np.errstate(invalid="ignore"):
                out[g <= self.floor_px] = "at_floor"
                if side == "far":
                    c = np.sqrt(np.maximum(g**2 - self.floor_px**2, 0.0))
                    out[(g > self.floor_px) & (c >= self.focus_offset_px)] = "beyond_infinity"
            out[np.isnan(g)] = "nan_blur"
        return str(out.item()) if out.ndim == 0 else out.astype(str)

    def range_from_blur(self, blur, side: str = "near", *, warn: bool = True):
        """Invert the model for range on a given side of focus (mm).

        Near side: ``1/R = 1/R_f + c/K``; far side: ``1/R = 1/R_f - c/K``, with ``c`` the
        defocus part (:meth:`defocus_px`). NaN, with a :class:`CalibrationWarning` that counts
        the cases, where the blur is NaN, at or below the floor (no defocus to read: the
        target is somewhere in the depth of field) or, on the far side, larger than an
        object at infinity would show (:meth:`range_reasons`, :data:`RANGE_REASONS`).

        Parameters
        ----------
        blur : float or array_like
            Measured blur sigma (px).
        side : {"near", "far"}
            The side of focus the target is on.
        warn : bool
            Emit the :class:`CalibrationWarning` for values other than NaN blur (default True).

        Returns
        -------
        float or numpy.ndarray
            Range (mm).
        """
        reasons = np.atleast_1d(self.range_reasons(blur, side))
        g = np.atleast_1d(_series("blur", blur, allow_scalar=True))
        c = np.atleast_1d(self.defocus_px(g))
        sign = 1.0 if side == "near" else -1.0
        ok = reasons == "ok"
        r = np.full(g.shape, np.nan)
        with np.errstate(divide="ignore"):
            r[ok] = 1.0 / (1.0 / self.focus_mm + sign * c[ok] / self.slope_px_mm)
        bad = {k: int(np.sum(reasons == k)) for k in ("at_floor", "beyond_infinity", "no_fit")}
        if warn and any(bad.values()):
            text = "; ".join(f"{n} value(s): {RANGE_REASONS[k]}" for k, n in bad.items() if n)
            warnings.warn(f"range_from_blur gave NaN for {text}", CalibrationWarning, stacklevel=2)
        return float(r[0]) if np.ndim(blur) == 0 else r

    def relative_range_error(self, range_mm, blur, side: str = "near"):
        """``(R_from_blur - R) / R`` per frame (dimensionless), NaN where not invertible.

        Parameters
        ----------
        range_mm : array_like
            True range (mm).
        blur : array_like
            Measured blur sigma (px), same length.
        side : {"near", "far"}
            The side of focus of the frames.
        """
        r = _series("range_mm", range_mm, allow_scalar=True)
        g = _series("blur", blur, allow_scalar=True)
        if r.shape != g.shape:
            raise ValueError(f"range_mm and blur must have the same length, got {r.shape} and {g.shape}")
        return (self.range_from_blur(g, side, warn=False) - r) / r

    @classmethod
    def from_camera(cls, camera, *, pixel_area: bool = True) -> "QuadratureCalibration":
        """The model a thin-lens camera obeys exactly: K, R_f and sigma0 from its optics.

        ``K = k A f s_f / ((s_f - f) 2 p)`` px mm (``k`` the camera's ``psf_factor``; 0.5 for
        the moment-matched disc), ``R_f`` its focus and ``sigma0`` its in-focus floor, with
        the pixel's area (a box of variance 1/12 px^2) added in quadrature when
        ``pixel_area`` (what :func:`blurlib.simulate.camera.render` draws and an estimator sees).

        Parameters
        ----------
        camera : blurlib.simulate.optics.Camera
        pixel_area : bool
            Include the pixel's area in the floor (default True).

        Examples
        --------
        >>> from blurlib.simulate.optics import paper_camera
        >>> cal = QuadratureCalibration.from_camera(paper_camera("25mm"))
        >>> round(cal.slope_px_mm, 1), cal.focus_mm, round(cal.floor_px, 4)
        (7734.4, 1000.0, 0.4933)
        """

        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a blurlib.simulate.optics.Camera, got {type(camera).__name__}")
        k = camera.psf_factor * blur_constant_mm2(camera) / (2 * camera.pixel_pitch_mm)
        floor = math.sqrt(camera.sigma0_px**2 + (1.0 / 12.0 if pixel_area else 0.0))
        return cls(float(k), float(camera.focus_mm), floor, False, 0)

    def paper_form_ratio(self, range_mm):
        """``L_b / L``: the paper's ``dsigma / sigma`` over the true looming, continuous form.

        For a blur that obeys the model nearer than focus, ``L_b / L = c (c + c_f) / sigma^2
        = R_f / (R_f - R) * c^2 / (c^2 + sigma0^2)``: the finite focus's overestimate times the
        floor's underestimate (docs/theory.md, "The corrected form"). NaN beyond focus.

        Parameters
        ----------
        range_mm : float or array_like
            Range (mm), nearer than R_f.

        Examples
        --------
        >>> cal = QuadratureCalibration(100.0, 50.0, 0.0, False, 0)
        >>> round(cal.paper_form_ratio(25.0), 12)           # no floor: R_f / (R_f - R) = 2
        2.0
        """
        r = _series("range_mm", range_mm, allow_scalar=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            c = self.slope_px_mm * (1.0 / r - 1.0 / self.focus_mm)
            out = np.where(c > 0, c * (c + self.focus_offset_px) / (c**2 + self.floor_px**2), np.nan)
        return float(out) if out.ndim == 0 else out

    def looming(self, blur, dt: float = 1.0, side: str = "near"):
        """Corrected looming from a blur series: ``L = dc / (c + c_f)`` (near side).

        ``c`` is the defocus part of each blur (:meth:`defocus_px`) and ``c_f = K / R_f``
        (:attr:`focus_offset_px`); nearer than focus ``c + c_f = K / R``, so the discrete
        :func:`blurlib.collision.looming.looming` of ``c + c_f`` equals the true looming exactly. On the
        far side ``c_f - c = K / R`` and the looming is ``-dc / (c_f - c)``. See
        docs/theory.md, "The corrected form".

        Parameters
        ----------
        blur : array_like, shape (n,)
            Measured blur sigma per frame (px), NaN for a dropped frame.
        dt : float
            Time per frame.
        side : {"near", "far"}
            The side of focus of the whole series.

        Returns
        -------
        numpy.ndarray
            Looming (1/time unit); ``L[0]`` is NaN.
        """

        _side(side)
        c = np.atleast_1d(self.defocus_px(_series("blur", blur)))
        if side == "near":
            return _looming(c, dt, offset=self.focus_offset_px)
        return _looming(-c, dt, offset=self.focus_offset_px)


def _sigma_model(p, x):
    k, xf, s0 = p
    return np.sqrt(s0**2 + (k * (x - xf)) ** 2)


#: Soft-L1 scale of the robust fit: a relative blur error of 5 %, the accuracy the estimator is
#: specified to (issue 11's targets), so frames well beyond it count linearly, not squared.
ROBUST_SCALE = 0.05


def fit_blur_quadrature(range_mm, blur, *, focus_mm=None, relative: bool = True,
                        robust: bool = True) -> QuadratureCalibration:
    """Fit ``sigma^2 = sigma0^2 + (K |1/R - 1/R_f|)^2`` to measured blur (K, R_f, sigma0).

    The thin-lens defocus blur ``K |1/R - 1/R_f|`` with an in-focus floor that adds in
    quadrature (docs/theory.md, "The corrected form"). In ``x = 1/R`` the squared blur is a
    quadratic, ``K^2 x^2 - 2 K^2 x_f x + K^2 x_f^2 + sigma0^2``: a linear least-squares fit
    of ``sigma^2`` on ``(x^2, x, 1)`` (or on ``(d^2, 1)`` when R_f is given) starts a
    nonlinear least-squares fit of ``sigma`` itself (:func:`scipy.optimize.least_squares`
    with K >= 0, 1/R_f >= 0, sigma0 >= 0).

    By default the residuals are relative, ``(model - sigma) / sigma``, because a blur
    estimator errs in proportion to the blur (its accuracy is a relative error), and the loss
    is robust (soft L1 with scale :data:`ROBUST_SCALE`; 0.1 px for residuals in px), because
    it fails in heavy-tailed
    ways (a block that reads a thin line, blur beyond its range read low): a few such frames
    must not bend a calibration. ``relative=False, robust=False`` is ordinary least squares
    in px. Frames on both sides of focus may be mixed (the model is symmetric in the
    defocus); a fit on one side needs frames near enough to focus to see the floor.

    Parameters
    ----------
    range_mm : array_like
        Range of each frame (mm), positive.
    blur : array_like
        Measured blur sigma of each frame (px), same length; NaN for frames without one (and,
        with ``relative``, a blur of 0 is left out too).
    focus_mm : float, optional
        R_f (mm) when it is known (``inf`` for a lens focused at infinity); fitted otherwise.
    relative : bool
        Relative residuals (default) or residuals in px.
    robust : bool
        Soft-L1 loss (default) or least squares.

    Returns
    -------
    QuadratureCalibration
        ``residuals_px`` are measured minus fitted blur in px whatever the options. NaN
        constants and a ``status`` saying why when fewer pairs than free constants (3, or 2
        with R_f given) or fewer distinct ranges remain, or when the blur does not grow with
        the defocus (``"no defocus"``).

    Examples
    --------
    >>> r = np.array([20.0, 25.0, 30.0, 40.0, 50.0, 70.0, 100.0])
    >>> cal = fit_blur_quadrature(r, np.sqrt(0.5**2 + (100.0 * defocus(r, 40.0))**2))
    >>> round(cal.slope_px_mm, 6), round(cal.focus_mm, 6), round(cal.floor_px, 6)
    (100.0, 40.0, 0.5)
    """
    from scipy.optimize import least_squares

    r = _series("range_mm", range_mm)
    g = _series("blur", blur)
    if r.shape != g.shape:
        raise ValueError(f"range_mm and blur must have the same length, got {r.size} and {g.size}")
    if np.any(r[np.isfinite(r)] <= 0) or np.any(np.isinf(r)):
        raise ValueError(f"range_mm must be positive finite ranges (mm), got {_abbrev(range_mm)}")
    if np.any(g[np.isfinite(g)] < 0) or np.any(np.isinf(g)):
        raise ValueError(f"blur must be finite blur sigmas >= 0 (px) or NaN, got {_abbrev(blur)}")
    for name, flag in (("relative", relative), ("robust", robust)):
        if not isinstance(flag, (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, got {_abbrev(flag)}")
    given = focus_mm is not None
    xf_given = 1.0 / _positive("focus_mm", focus_mm, allow_inf=True) if given else None
    ok = np.isfinite(r) & np.isfinite(g) & ((g > 0) if relative else True)
    x, y = 1.0 / r[ok], g[ok]
    n = int(ok.sum())
    n_free = 2 if given else 3

    def result(k, xf, s0, status, fitted_y=None):
        res = np.full(r.shape, np.nan)
        if fitted_y is not None:
            res[ok] = y - fitted_y
        rf = math.inf if xf == 0 else (1.0 / xf if math.isfinite(xf) else math.nan)
        return QuadratureCalibration(float(k), float(rf) if not given else float(focus_mm), float(s0),
                                     not given, n, tuple(float(v) for v in res), status)

    if n < n_free or np.unique(x).size < n_free:
        return result(math.nan, math.nan if not given else xf_given, math.nan, "too few frames")
    y2 = y**2
    w = 1.0 / y2 if relative else np.ones_like(y)  # relative error of sigma^2: twice that of sigma
    scale = y if relative else np.ones_like(y)
    opts = {"x_scale": "jac", "xtol": 1e-15, "ftol": 1e-15, "gtol": 1e-15,
            "loss": "soft_l1" if robust else "linear", "f_scale": ROBUST_SCALE if relative else 0.1}  # px
    if given:
        d2 = (x - xf_given) ** 2
        A = np.column_stack([d2, np.ones_like(d2)])
        a, c0 = np.linalg.lstsq(A * w[:, None], y2 * w, rcond=None)[0]
        if not a > 0:
            return result(math.nan, xf_given, math.nan, "no defocus")
        p0 = np.array([math.sqrt(a), math.sqrt(max(c0, 0.0))])
        sol = least_squares(lambda p: (_sigma_model((p[0], xf_given, p[1]), x) - y) / scale, p0,
                            bounds=([0.0, 0.0], [np.inf, np.inf]), **opts)
        k, s0 = sol.x
        return result(k, xf_given, s0, "ok", _sigma_model((k, xf_given, s0), x))
    A = np.column_stack([x**2, x, np.ones_like(x)])
    a, b, c0 = np.linalg.lstsq(A * w[:, None], y2 * w, rcond=None)[0]
    if not a > 0:
        return result(math.nan, math.nan, math.nan, "no defocus")
    xf0 = max(-b / (2 * a), 0.0)
    s00 = math.sqrt(max(c0 - b * b / (4 * a), 0.0))
    p0 = np.array([math.sqrt(a), xf0, s00])
    sol = least_squares(lambda p: (_sigma_model(p, x) - y) / scale, p0,
                        bounds=([0.0, 0.0, 0.0], [np.inf, np.inf, np.inf]), **opts)
    k, xf, s0 = sol.x
    return result(k, xf, s0, "ok", _sigma_model((k, xf, s0), x))


def calibrate_quadrature(results: pd.DataFrame, *, focus: str = "fit") -> pd.DataFrame:
    """Per run, the quadrature model ``sigma^2 = sigma0^2 + (K |1/R - 1/R_f|)^2`` of its blur.

    :func:`fit_blur_quadrature` of ``blur_mean`` against ``range_mm`` over the valid frames
    (``blur_valid``) of each lens x test: a calibration that uses the known ranges of the run.

    Parameters
    ----------
    results : pandas.DataFrame
        Tidy per-frame table (:func:`blurlib.analysis.experiment.paper_results`): ``lens``, ``test``,
        ``range_mm`` (mm), ``blur_mean`` (px), ``blur_valid``, and ``focus_mm`` (mm) when
        ``focus="hand"``.
    focus : {"fit", "hand"}
        Fit R_f (default) or take it from the ``focus_mm`` column (the hand focus, which a
        robot's operator knows).

    Returns
    -------
    pandas.DataFrame
        ``lens``, ``test``, ``slope`` (K, px mm), ``focus_mm`` (R_f, mm), ``floor_px``
        (sigma0, px), ``offset`` (c_f = K / R_f, px), ``rms_residual_px``, ``n_frames``,
        ``status``.
    """
    if focus not in ("fit", "hand"):
        raise ValueError(f"focus must be 'fit' or 'hand', got {_abbrev(focus)}")
    _require(results, ["lens", "test", "range_mm", "blur_mean", "blur_valid"]
             + (["focus_mm"] if focus == "hand" else []))
    rows = []
    for (lens, test), g in results.groupby(["lens", "test"], sort=False):
        blur = g["blur_mean"].where(g["blur_valid"].astype(bool)).to_numpy(float)
        rf = float(g["focus_mm"].iloc[0]) if focus == "hand" else None
        cal = fit_blur_quadrature(g["range_mm"].to_numpy(float), blur, focus_mm=rf)
        rows.append({"lens": lens, "test": int(test), "slope": cal.slope_px_mm, "focus_mm": cal.focus_mm,
                     "floor_px": cal.floor_px, "offset": cal.focus_offset_px,
                     "rms_residual_px": cal.rms_residual_px, "n_frames": cal.n_frames,
                     "status": cal.status})
    return pd.DataFrame(rows)


def quadrature_results(results: pd.DataFrame, fits: pd.DataFrame, *, ma_window: int = 15,
                       ma_mode: str = "centred", focus_mm: float | None = 1000.0) -> pd.DataFrame:
    """The looming columns recomputed with the corrected form ``L = dc / (c + c_f)``.

    Per run, ``c = sqrt(max(blur_mean^2 - sigma0^2, 0))`` is the defocus part of the blur and
    ``c_f = K / R_f`` (``fits``, from :func:`calibrate_quadrature`); the looming of ``c``
    with offset ``c_f`` (:func:`blurlib.analysis.experiment.looming_table`) is exact for a thin lens
    nearer than focus with a floor in quadrature (docs/theory.md, "The corrected form").

    Parameters
    ----------
    results : pandas.DataFrame
        Tidy per-frame table (:func:`blurlib.analysis.experiment.paper_results`).
    fits : pandas.DataFrame
        ``lens``, ``test``, ``floor_px`` (px), ``offset`` (px), one row per run of ``results``.
    ma_window, ma_mode, focus_mm
        As in :func:`corrected_results`.

    Returns
    -------
    pandas.DataFrame
        Same rows and columns as ``results`` (``blur_mean`` unchanged), plus ``defocus_px``
        (c, px); the looming and error columns replaced. A run whose fit has NaN constants
        gets NaN looming.
    """
    _require(results, ["lens", "test"] + _BLUR_COLUMNS)
    _require(fits, ["lens", "test", "floor_px", "offset"], "fits")
    consts = {(r.lens, int(r.test)): (float(r.floor_px), float(r.offset)) for r in fits.itertuples()}
    parts = []
    for (lens, test), g in results.groupby(["lens", "test"], sort=False):
        if (lens, int(test)) not in consts:
            raise ValueError(f"fits must have a row for every run of results, "
                             f"got none for lens {lens!r} test {int(test)}")
        s0, cf = consts[(lens, int(test))]
        tab = _corrected_looming(g[_BLUR_COLUMNS].reset_index(drop=True), s0, cf, "near",
                                 ma_window=ma_window, ma_mode=ma_mode, focus_mm=focus_mm)
        out = g.reset_index(drop=True).copy()
        for col in tab.columns.difference(_BLUR_COLUMNS):
            out[col] = tab[col].to_numpy()
        parts.append(out)
    return pd.concat(parts, ignore_index=True)


def _corrected_looming(blur: pd.DataFrame, floor_px: float, offset_px: float, side: str, **kw) -> pd.DataFrame:
    """looming_table of the defocus part with offset c_f (near) or of -c (far); blur_mean kept."""
    tab = blur.copy()
    if math.isfinite(floor_px) and math.isfinite(offset_px):
        c = _defocus_part(tab["blur_mean"].to_numpy(float), floor_px)
    else:
        c, offset_px = np.full(len(tab), np.nan), 0.0
    tab["blur_mean"] = c if side == "near" else -c
    out = looming_table(tab, offset=offset_px, **kw)
    out["blur_mean"] = blur["blur_mean"].to_numpy()
    out["defocus_px"] = c
    return out


def corrected_looming_table(blur: pd.DataFrame, calibration: QuadratureCalibration, *, side: str = "near",
                            **kwargs) -> pd.DataFrame:
    """:func:`blurlib.analysis.experiment.looming_table` with the corrected form ``L = dc / (c + c_f)``.

    The defocus part ``c`` of each frame's ``blur_mean`` and ``c_f`` come from
    ``calibration`` (:meth:`QuadratureCalibration.looming` for a whole table); beyond focus
    the form is ``-dc / (c_f - c)``.

    Parameters
    ----------
    blur : pandas.DataFrame
        A per-frame table of :func:`blurlib.analysis.experiment.sequence_blur`, in approach order, all
        on one side of focus.
    calibration : QuadratureCalibration
        The fitted model (:func:`fit_blur_quadrature`).
    side : {"near", "far"}
        The side of focus of the frames.
    **kwargs
        Passed to :func:`blurlib.analysis.experiment.looming_table` (``ma_window``, ``ma_mode``, ...).

    Returns
    -------
    pandas.DataFrame
        The looming table, ``blur_mean`` as measured, plus ``defocus_px`` (c, px).
    """
    if not isinstance(calibration, QuadratureCalibration):
        raise TypeError(f"calibration must be a QuadratureCalibration, got {type(calibration).__name__}")
    if not isinstance(blur, pd.DataFrame):
        raise TypeError(f"blur must be a pandas.DataFrame from sequence_blur, got {type(blur).__name__}")
    if "offset" in kwargs:
        raise TypeError("corrected_looming_table takes c_f from the calibration, not an offset argument")
    return _corrected_looming(blur, calibration.floor_px, calibration.focus_offset_px, _side(side), **kwargs)


def frame_set(table: pd.DataFrame, *, sequence=None, parity=None, column: str = "z_mm") -> pd.DataFrame:
    """One set of frames for a calibration/test split: a sequence and/or the parity of a position.

    Calibrating on one set and testing on another (other exposures, at positions the
    calibration never saw) measures how well a calibration carries over; e.g. the fpd-xp005
    sample: ``sequence="img1", parity="even"`` (calibration), ``sequence="img2",
    parity="odd"`` (test).

    Parameters
    ----------
    table : pandas.DataFrame
        One row per frame, with a ``sequence`` column when ``sequence`` is given and
        ``column`` when ``parity`` is.
    sequence : str or sequence of str, optional
        Keep these values of ``table["sequence"]`` (None: all).
    parity : {"even", "odd", "all", None}
        Keep rows whose ``column`` is an even or odd integer (mm); None or "all": all.
    column : str
        The position column (default ``"z_mm"``).

    Returns
    -------
    pandas.DataFrame
        The selected rows in their order, index reset.

    Examples
    --------
    >>> t = pd.DataFrame({"sequence": ["img1", "img1", "img2"], "z_mm": [-52.0, -53.0, -53.0]})
    >>> frame_set(t, sequence="img1", parity="even")["z_mm"].tolist()
    [-52.0]
    """
    if not isinstance(table, pd.DataFrame):
        raise TypeError(f"table must be a pandas.DataFrame, got {type(table).__name__}")
    keep = np.ones(len(table), bool)
    if sequence is not None:
        if "sequence" not in table.columns:
            raise ValueError(f"sequence needs a 'sequence' column in table, got columns {list(table.columns)}")
        names = [sequence] if isinstance(sequence, str) else list(sequence)
        unknown = sorted(set(names) - set(table["sequence"]))
        if unknown:
            raise ValueError(f"sequence must name sequences of table ({sorted(set(table['sequence']))}), "
                             f"got {unknown}")
        keep &= table["sequence"].isin(names).to_numpy()
    if parity not in (None, "all", "even", "odd"):
        raise ValueError(f"parity must be 'even', 'odd', 'all' or None, got {_abbrev(parity)}")
    if parity in ("even", "odd"):
        if column not in table.columns:
            raise ValueError(f"column must name a column of table, got {column!r}")
        v = table[column].to_numpy(float)
        integer = np.isfinite(v) & (v == np.round(v))
        even = integer & (np.mod(np.round(v), 2) == 0)
        keep &= even if parity == "even" else (integer & ~even)
    return table.loc[keep].reset_index(drop=True)


def range_from_blur_test(calibration_frames: pd.DataFrame, test_frames: pd.DataFrame, *, side: str = "near",
                         stat: str = "blur_mean", focus_mm=None):
    """Calibrate range from blur on one set of frames, invert it on another.

    Fits :func:`fit_blur_quadrature` to ``calibration_frames`` (``range_mm`` against
    ``stat``), then inverts ``test_frames`` on ``side`` of focus
    (:meth:`QuadratureCalibration.range_from_blur`).

    Parameters
    ----------
    calibration_frames, test_frames : pandas.DataFrame
        One row per frame with ``range_mm`` (mm) and ``stat`` (px), on ``side`` of focus
        (e.g. :func:`select_side` then :func:`frame_set`).
    side : {"near", "far"}
        The side of focus of the test frames.
    stat : str
        The blur column (default the window mean).
    focus_mm : float, optional
        R_f (mm) if known; fitted otherwise.

    Returns
    -------
    calibration : QuadratureCalibration
    ranges : pandas.DataFrame
        ``test_frames`` plus ``range_est_mm`` (mm), ``rel_error`` ((R_est - R) / R) and
        ``reason`` (:data:`RANGE_REASONS` key).
    """
    _side(side)
    for name, t in (("calibration_frames", calibration_frames), ("test_frames", test_frames)):
        _require(t, ["range_mm", stat], name)
    cal = fit_blur_quadrature(calibration_frames["range_mm"].to_numpy(float),
                              calibration_frames[stat].to_numpy(float), focus_mm=focus_mm)
    g = test_frames[stat].to_numpy(float)
    r = test_frames["range_mm"].to_numpy(float)
    out = test_frames.reset_index(drop=True).copy()
    out["range_est_mm"] = cal.range_from_blur(g, side, warn=False)
    out["rel_error"] = (out["range_est_mm"] - r) / r
    out["reason"] = cal.range_reasons(g, side)
    return cal, out


def range_error_summary(ranges: pd.DataFrame, by: str = "sequence") -> pd.DataFrame:
    """Median and 90th percentile of ``|rel_error|`` per ``by`` group (:func:`range_from_blur_test`).

    Returns
    -------
    pandas.DataFrame
        Index ``by``: ``median_abs_rel_error``, ``p90_abs_rel_error`` (over the inverted
        frames), ``n_inverted``, ``n_frames``.
    """
    _require(ranges, [by, "rel_error"], "ranges")
    e = ranges["rel_error"].abs()
    return e.groupby(ranges[by], sort=False).agg(
        median_abs_rel_error="median", p90_abs_rel_error=lambda x: x.quantile(0.9),
        n_inverted="count", n_frames="size")


def paper_form_bias(lenses, ranges_mm, *, focus_mm: float = 1000.0, max_blur_px: float = 30.0) -> pd.DataFrame:
    """Thin-lens answer to "does a longer lens need calibration?": the paper's form over the truth.

    For each lens preset focused at ``focus_mm``, the exact model of
    :meth:`QuadratureCalibration.from_camera` (disc moment-matched, floor with the pixel's
    area) gives the blur sigma and ``L_b / L = R_f/(R_f - R) * c^2/(c^2 + sigma0^2)``
    (:meth:`QuadratureCalibration.paper_form_ratio`) at each range, and the range at which the
    blur reaches ``max_blur_px`` (where an estimator measuring to that sigma stops).

    Parameters
    ----------
    lenses : sequence of str
        Presets of :func:`blurlib.simulate.optics.paper_camera` (e.g. ``("25mm", "50mm")``).
    ranges_mm : array_like
        Ranges (mm), nearer than focus.
    focus_mm : float
        Focus distance (mm). Default 1000 (the paper's hand focus).
    max_blur_px : float
        Largest measurable sigma (px). Default 30.

    Returns
    -------
    pandas.DataFrame
        One row per lens and range: ``lens``, ``range_mm``, ``sigma_px``, ``defocus_px`` (c),
        ``finite_focus_factor`` (R_f/(R_f - R)), ``floor_factor`` (c^2/(c^2 + sigma0^2)),
        ``paper_ratio`` (their product, L_b / L), and the lens constants ``slope_px_mm`` (K),
        ``offset_px`` (c_f), ``floor_px`` (sigma0), ``max_range_mm`` (where sigma reaches
        ``max_blur_px``).

    Examples
    --------
    >>> t = paper_form_bias(["25mm", "50mm"], [900.0], focus_mm=1000.0)
    >>> t["finite_focus_factor"].round(6).tolist()     # the same for every lens: 1000 / 100
    [10.0, 10.0]
    """

    r = _series("ranges_mm", ranges_mm)
    top = _positive("max_blur_px", max_blur_px)
    rows = []
    for lens in lenses:
        cal = QuadratureCalibration.from_camera(paper_camera(lens, focus_mm))
        sigma = cal.blur_at(r)
        c = cal.defocus_px(sigma)
        with np.errstate(divide="ignore", invalid="ignore"):
            ff = np.where(r < cal.focus_mm, cal.focus_mm / (cal.focus_mm - r), np.nan)
        rows.append(pd.DataFrame({
            "lens": lens, "range_mm": r, "sigma_px": sigma, "defocus_px": c,
            "finite_focus_factor": ff, "floor_factor": c**2 / (c**2 + cal.floor_px**2),
            "paper_ratio": cal.paper_form_ratio(r), "slope_px_mm": cal.slope_px_mm,
            "offset_px": cal.focus_offset_px, "floor_px": cal.floor_px,
            "max_range_mm": cal.range_from_blur(top, "near", warn=False)}))
    return pd.concat(rows, ignore_index=True)


# --- a lens calibration kept on disk (issue 28) ---------------------------------------------------
#: Version of the calibration file :meth:`LensCalibration.save` writes. Version 2 added
#: ``frame_rules["statistic"]``; a version-1 file (without it) reads as ``"mean"``. Version 3
#: added ``lens["fitted_on"]``; an older file reads as ``"both"``.
CALIBRATION_VERSION = 3
#: The calibration file versions :func:`load_calibration` reads.
CALIBRATION_VERSIONS_READ = (1, 2, 3)
#: The per-frame rules of ``blurlib loom`` (and :func:`blurlib.analysis.experiment.looming_table`):
#: the window, the validity rules and the window statistic (``"mean"``, the paper's, or
#: ``"median"``: :class:`blurlib.LoomingMonitor`'s ``statistic``).
FRAME_RULES = {"window": 0.5, "min_valid_blocks": 3, "max_beyond_fraction": 0.5, "statistic": "mean"}


def blur_column(rules=None) -> str:
    """The name of the blur column a table measured with ``rules`` holds: ``"blur_mean"``
    (the default statistic) or ``"blur_median"`` (``rules["statistic"] == "median"``)."""
    stat = (rules or {}).get("statistic", "mean")
    return f"blur_{_choice('statistic', stat, STATISTICS)}"


@dataclass(frozen=True)
class LensCalibration:
    """A camera's calibration: its measured PSF, K, R_f and sigma0, and how to measure a frame.

    What ``blurlib calibrate`` writes and ``blurlib loom --calibration`` / ``blurlib range``
    read (:meth:`save`, :func:`load_calibration`); built by :func:`calibrate_lens`.

    Attributes
    ----------
    psf : blurlib.estimate.psf_measure.MeasuredPSF or str
        The PSF model the blur is measured with (a measured one, or a built-in name).
    lens : QuadratureCalibration
        ``sigma^2 = sigma0^2 + (K |1/R - 1/R_f|)^2`` fitted on the calibration frames.
    rules : dict
        ``window``, ``min_valid_blocks``, ``max_beyond_fraction`` and ``statistic`` (the
        window's mean or median blur, the one the lens was fitted to) of each frame's blur
        (:data:`FRAME_RULES`).
    settings : dict
        Other estimator settings (``noise``, ...), JSON-plain values only.
    holdout : dict
        The held-out test: ``rule``, ``side``, ``n_frames``, ``median_abs_rel_error``,
        ``p90_abs_rel_error`` (of range from blur on the held-out frames of that side).
    source : str
        Where the frames came from.
    fitted_on : {"both", "near", "far"}
        The calibration frames ``lens`` was fitted to: both sides of focus, or the near or far
        side alone (:data:`FIT_CHOICES`; a file of version 1 or 2 reads as ``"both"``).
    """

    psf: object
    lens: QuadratureCalibration
    rules: dict = field(default_factory=lambda: dict(FRAME_RULES))
    settings: dict = field(default_factory=dict)
    holdout: dict = field(default_factory=dict)
    source: str = ""
    fitted_on: str = "both"

    @property
    def statistic(self) -> str:
        """The window statistic the calibration was fitted with (``"mean"`` or ``"median"``)."""
        return self.rules.get("statistic", "mean")

    def monitor(self, speed, r_min, **kwargs):
        """A :class:`blurlib.LoomingMonitor` with this PSF, the corrected form (``offset``
        ``c_f = K / R_f`` and ``floor`` sigma0; the near side of focus) and the frame rules
        (its window statistic among them; ``statistic=`` in ``kwargs`` overrides it)."""
        kw = dict(self.rules, psf=self.psf, offset=self.lens.focus_offset_px, floor=self.lens.floor_px,
                  **self.settings)
        kw.update(kwargs)
        return LoomingMonitor(speed, r_min, **kw)

    def to_dict(self, tables: str | None = None) -> dict:
        """The JSON-ready dict :meth:`save` writes (``tables``: the PSF tables' file name)."""
        psf = self.psf.to_dict() if isinstance(self.psf, MeasuredPSF) else str(self.psf)
        lens = {"slope_px_mm": self.lens.slope_px_mm, "focus_mm": self.lens.focus_mm,
                "floor_px": self.lens.floor_px, "focus_offset_px": self.lens.focus_offset_px,
                "focus_fitted": self.lens.focus_fitted, "n_frames": self.lens.n_frames,
                "rms_residual_px": self.lens.rms_residual_px, "status": self.lens.status,
                "fitted_on": self.fitted_on}
        return {"format": "blurlib-calibration", "version": CALIBRATION_VERSION,
                "model": "sigma^2 = floor_px^2 + (slope_px_mm * |1/R - 1/focus_mm|)^2; sigma the window's "
                         f"{self.statistic} blur (px; frame_rules.statistic) under psf, R the range (mm)",
                "source": self.source, "psf": psf, "psf_tables": tables, "lens": lens,
                "frame_rules": dict(self.rules, statistic=self.statistic), "settings": dict(self.settings), "holdout": dict(self.holdout)}

    def save(self, path) -> Path:
        """Write the calibration to ``path`` (JSON) and a measured PSF's tables beside it
        (``<stem>.psf-tables.npz``, built now if they are not yet); returns ``path``."""
        path = Path(path)
        tables = None
        if isinstance(self.psf, MeasuredPSF):
            tables = path.with_suffix("").name + ".psf-tables.npz"
            save_tables(self.psf, path.parent / tables)
        path.write_text(json.dumps(self.to_dict(tables), indent=1, allow_nan=True) + "\n")
        return path


def load_calibration(path) -> LensCalibration:
    """Read a calibration written by :meth:`LensCalibration.save` (and its PSF tables)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"calibration file not found: {str(path)!r} (write one with 'blurlib calibrate')")
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"calibration file {str(path)!r} is not JSON: {exc}") from None
    if not isinstance(d, dict) or d.get("format") != "blurlib-calibration":
        raise ValueError(f"{str(path)!r} is not a blurlib calibration (format 'blurlib-calibration')")
    if d.get("version") not in CALIBRATION_VERSIONS_READ:
        raise ValueError(f"calibration {str(path)!r} is version {d.get('version')!r}; this blurlib reads "
                         f"versions {', '.join(map(str, CALIBRATION_VERSIONS_READ))}")
    try:
        psf = psf_from_dict(d["psf"]) if isinstance(d["psf"], dict) else _check_psf(d["psf"]).name
        ln = d["lens"]
        lens = QuadratureCalibration(float(ln["slope_px_mm"]), float(ln["focus_mm"]), float(ln["floor_px"]),
                                     bool(ln["focus_fitted"]), int(ln["n_frames"]), (), str(ln["status"]))
        rules = {k: d["frame_rules"][k] for k in FRAME_RULES if k != "statistic"}
        rules["statistic"] = d["frame_rules"].get("statistic", "mean")  # version 1: the mean
        fitted_on = str(ln.get("fitted_on", "both"))  # versions 1 and 2: both sides
    except (KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"calibration {str(path)!r} is missing a field or has a wrong one: {exc!r}") from None
    if rules["statistic"] not in STATISTICS:
        raise ValueError(f"calibration {str(path)!r} has frame_rules.statistic {rules['statistic']!r}; "
                         f"expected one of {STATISTICS}")
    if fitted_on not in ("both", "near", "far"):
        raise ValueError(f"calibration {str(path)!r} has lens.fitted_on {fitted_on!r}; expected 'both', 'near' or 'far'")
    if isinstance(psf, MeasuredPSF) and d.get("psf_tables"):
        tp = path.parent / d["psf_tables"]
        if tp.is_file():
            load_tables(psf, tp)  # else built at first use
    return LensCalibration(psf, lens, rules, dict(d.get("settings") or {}), dict(d.get("holdout") or {}),
                           str(d.get("source", "")), fitted_on)


def measure_frames(frames, psf="gaussian", *, rules=None, labels=None, **settings) -> pd.DataFrame:
    """Each frame's blur as ``blurlib loom`` measures it (:meth:`LoomingMonitor.measure`).

    Parameters
    ----------
    frames : sequence
        Arrays or file paths; a frame that cannot be read is a NaN row with its reason.
    psf : str or PSFModel
    rules : dict, optional
        :data:`FRAME_RULES` (the default) or another ``window`` / ``min_valid_blocks`` /
        ``max_beyond_fraction`` / ``statistic``.
    labels : sequence of str, optional
        A name per frame (the ``file`` column).
    **settings
        Estimator settings (:func:`blurlib.estimate.blur_map`).

    Returns
    -------
    pandas.DataFrame
        ``frame``, ``file``, ``blur_mean`` (px; ``blur_median`` with ``rules["statistic"] ==
        "median"``, :func:`blur_column`), ``n_valid_blocks``, ``n_window_blocks``,
        ``n_beyond_range``, ``reason``.
    """
    col = blur_column(rules)
    mon = LoomingMonitor(1.0, 1.0, psf=psf, on_error="nan", history=0, **dict(rules or FRAME_RULES), **settings)
    rows = []
    for i, f in enumerate(frames):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            s = mon.update(f)
        rows.append({"frame": i, "file": str(labels[i]) if labels is not None else str(i), col: s.blur,
                     "n_valid_blocks": s.n_valid_blocks, "n_window_blocks": s.n_window_blocks,
                     "n_beyond_range": s.n_beyond_range, "reason": s.reason})
    return pd.DataFrame(rows)


def range_table(blur: pd.DataFrame, calibration: LensCalibration, side: str = "near") -> pd.DataFrame:
    """Range from blur per frame: ``frame``, ``blur_mean``, ``range_from_blur_mm`` and ``reason``.

    ``blur`` is :func:`measure_frames`'s table, measured with the calibration's rules: its
    blur column is ``blur_median`` for a calibration fitted on the window median
    (:func:`blur_column`), and so is the output's. ``reason`` is the frame's own (why it has no
    blur) or the text of :data:`RANGE_REASONS` where the calibration cannot invert it (inside
    the depth of field, past the far limit), empty where a range is given.
    """
    if not isinstance(calibration, LensCalibration):
        raise TypeError(f"calibration must be a LensCalibration, got {type(calibration).__name__}")
    col = blur_column(calibration.rules)
    _require(blur, ["frame", col], "blur")
    g = blur[col].to_numpy(float)
    keys = np.atleast_1d(calibration.lens.range_reasons(g, _side(side)))
    own = blur["reason"].fillna("").astype(str).to_numpy() if "reason" in blur else np.full(len(g), "")
    out = blur[[c for c in ("frame", "file") if c in blur]].copy()
    out[col] = g
    out["range_from_blur_mm"] = calibration.lens.range_from_blur(g, side, warn=False) if len(g) else []
    out["reason"] = [o if k == "nan_blur" and o else ("" if k == "ok" else RANGE_REASONS[k]) for k, o in zip(keys, own)]
    return out


#: What :func:`calibrate_lens` fits K, R_f and sigma0 to: ``"side"``, the calibration frames on
#: the side of focus the calibration is for, or ``"both"`` sides together.
FIT_CHOICES = ("side", "both")
#: Calibration frames a side fit needs: twice the constants it fits (K, R_f, sigma0), so that
#: the fit is over-determined (with as many frames as constants it passes through them
#: whatever their errors).
MIN_SIDE_FRAMES = 6


def _fit_lens(r, g, side: str, fit: str) -> tuple[QuadratureCalibration, str, np.ndarray]:
    """K, R_f and sigma0 fitted to ranges ``r`` (mm, NaN: not a calibration frame) and blur
    ``g`` (px), on both sides of focus or on ``side`` alone; returns the fit, the side it was
    fitted on (``"both"``, ``"near"``, ``"far"``) and the frames it used.

    The side fit finds the focus with a fit to both sides, then fits again to the frames
    nearer (or farther) than it. The thin lens's blur is symmetric in the defocus, a real
    lens's is not: its PSF, and so the estimator's reading of it, differs on the two sides
    of focus, and a fit to both bends each side's curve toward the other's. Both sides are
    used instead, with a :class:`CalibrationWarning`, where the side holds fewer than
    :data:`MIN_SIDE_FRAMES` frames, or where its fit moves the focus past calibration frames
    that are outside the fit's depth of field (``K |1/R - 1/R_f| > sigma0``): then the side
    alone does not follow the thin-lens model, and its fit would send those frames' range
    to the wrong side.
    """
    both = fit_blur_quadrature(r, g)
    used = np.isfinite(r)
    if fit == "both" or both.status != "ok":
        return both, "both", used
    on = used & ((r < both.focus_mm) if side == "near" else (r > both.focus_mm))
    lens = fit_blur_quadrature(np.where(on, r, np.nan), np.where(on, g, np.nan))
    why = ""
    if lens.n_frames < MIN_SIDE_FRAMES:
        why = (f"holds {lens.n_frames} calibration frames with a blur, too few for a fit "
               f"({MIN_SIDE_FRAMES} needed)")
    elif lens.status != "ok":
        why = f"gives no fit alone (status {lens.status!r})"
    else:
        # the side fit may move the focus, but only across frames inside its depth of field
        # (defocus blur below the floor, where blur cannot tell the sides): a focus that moves
        # past calibration frames that the side fit's own K and sigma0 put outside it (blur
        # that tells the sides apart) means this side alone does not follow the thin-lens model
        moved = used & (on != ((r < lens.focus_mm) if side == "near" else (r > lens.focus_mm)))
        if np.any(lens.slope_px_mm * defocus(r[moved], lens.focus_mm) > lens.floor_px):
            why = (f"fitted alone, moves the focus to {lens.focus_mm:.1f} mm, past calibration frames "
                   "outside its depth of field")
    if why:
        warnings.warn(f"calibrate_lens: the {side} side of focus (R {'<' if side == 'near' else '>'} "
                      f"{both.focus_mm:.1f} mm) {why}; K, R_f and sigma0 are fitted to both sides",
                      CalibrationWarning, stacklevel=3)
        return both, "both", used
    return lens, side, on


def _relative_rms(lens: QuadratureCalibration, r, g) -> float:
    """RMS relative residual of ``lens`` over the frames with a range and a blur; inf where
    there is none or where the lens has no fit (``status`` not ``"ok"``)."""
    if lens.status != "ok":
        return math.inf
    ok = np.isfinite(r) & np.isfinite(g) & (g > 0)
    return float(np.sqrt(np.mean(((lens.blur_at(r[ok]) - g[ok]) / g[ok]) ** 2))) if ok.any() else math.inf


def calibrate_lens(frames, range_mm, *, psf="auto", holdout: str = "alternate", side: str = "near",
                   fit: str = "side", labels=None, source: str = "", rules=None, **settings):
    """Calibrate a camera from frames of known range: PSF, K, R_f and sigma0, a held-out test.

    The route of ``blurlib calibrate`` (docs/own-camera.md, "Calibrate"):

    1. frames are split: with ``holdout="alternate"`` every second frame (the 2nd, 4th, ...)
       is held out, the others calibrate (``"none"``: all calibrate, no test);
    2. the PSF is measured on the calibration frames
       (:func:`blurlib.estimate.psf_measure.measure_psf`; ``psf`` may instead name a built-in
       model or be a :class:`~blurlib.estimate.PSFModel`); with ``psf="auto"`` (default) the
       measured model, the Gaussian and the disc are each measured and fitted (steps 3-4) and
       the one whose calibration-frame blur follows the thin-lens model best (smallest rms
       relative residual; the held-out frames play no part) is kept, recorded in
       ``holdout["psf_choice"]``;
    3. every frame's blur is measured as ``blurlib loom`` does (:func:`measure_frames`);
    4. :func:`fit_blur_quadrature` fits K, R_f and sigma0 on the calibration frames: with
       ``fit="side"`` (default) those on ``side`` of the focus that a first fit to both sides
       finds, with ``"both"`` both sides together (step 2's choice compares each model's
       residual on the frames its own fit used). The thin-lens model is symmetric in the
       defocus and a real lens is not, so a fit to both sides bends the side the camera
       inverts (docs/own-camera.md, "One side of focus");
    5. range from blur is inverted on the held-out frames on ``side`` of the fitted focus
       (nearer than R_f for ``"near"``) and compared with their ranges.

    Parameters
    ----------
    frames : sequence
        Arrays or paths, in any order.
    range_mm : array_like
        Each frame's range (mm).
    psf : "auto", "measure", str or PSFModel
    holdout : {"alternate", "none"}
    side : {"near", "far"}
        The side of focus the held-out test (and the range of ``blurlib range``) is for.
    fit : {"side", "both"}
        Fit the lens to the calibration frames on ``side`` of focus (default) or to both sides
        (:data:`FIT_CHOICES`); recorded as ``fitted_on``.
    labels : sequence of str, optional
    source : str
        Recorded in the calibration.
    rules : dict, optional
        :data:`FRAME_RULES` by default (its ``statistic``, the window's mean or median blur,
        is the one the lens is fitted to and recorded).
    **settings
        Estimator settings (``noise``, ``defects``, ...).

    Returns
    -------
    calibration : LensCalibration
    table : pandas.DataFrame
        :func:`measure_frames`'s table with ``range_mm``, ``role`` (``"calibration"`` or
        ``"held out"``), ``range_from_blur_mm``, ``rel_error`` and the range ``reason``.
    """
    frames = list(frames)
    r = _series("range_mm", range_mm)
    if r.size != len(frames):
        raise ValueError(f"range_mm must give one range per frame, got {r.size} for {len(frames)} frames")
    if holdout not in ("alternate", "none"):
        raise ValueError(f"holdout must be 'alternate' or 'none', got {_abbrev(holdout)}")
    _side(side)
    if fit not in FIT_CHOICES:
        raise ValueError(f"fit must be one of {FIT_CHOICES}, got {_abbrev(fit)}")
    held = (np.arange(len(frames)) % 2 == 1) if holdout == "alternate" else np.zeros(len(frames), bool)
    if isinstance(psf, str) and psf in ("measure", "auto"):
        measured = measure_psf([f if isinstance(f, np.ndarray) else read_image(f)
                                for f, h in zip(frames, held) if not h], **settings)
        candidates = [measured] + (["gaussian", "disc"] if psf == "auto" else [])
    else:
        _check_psf(psf)
        candidates = [psf]
    rules = dict(rules) if rules is not None else dict(FRAME_RULES)
    col = blur_column(rules)
    rc = np.where(held, np.nan, r)
    choice = {}
    best = None  # the kept candidate's score; a failed fit (inf) is kept only if none fits
    for cand in candidates:
        tab = measure_frames(frames, cand, rules=rules, labels=labels, **settings)
        gc = np.where(held, np.nan, tab[col].to_numpy(float))
        with warnings.catch_warnings(record=True) as said:  # only the kept model's are the user's
            warnings.simplefilter("always", CalibrationWarning)
            cand_lens, cand_on, used = _fit_lens(rc, gc, side, fit)
        score = _relative_rms(cand_lens, np.where(used, rc, np.nan), gc)
        choice[getattr(cand, "name", cand)] = score
        if best is None or score <= best:
            psf, table, lens, fitted_on, kept_said, best = cand, tab, cand_lens, cand_on, said, score
    for w in kept_said:
        warnings.warn(w.message, w.category, stacklevel=2)
    table.insert(2, "range_mm", r)
    table.insert(3, "role", np.where(held, "held out", "calibration"))
    cal = LensCalibration(psf, lens, rules,
                          {k: v for k, v in settings.items() if isinstance(v, (int, float, str, bool))},
                          {}, str(source), fitted_on)
    rt = range_table(table, cal, side)
    table["range_from_blur_mm"] = rt["range_from_blur_mm"].to_numpy()
    table["rel_error"] = (table["range_from_blur_mm"] - r) / r
    table["range_reason"] = rt["reason"].to_numpy()
    on_side = (r < lens.focus_mm) if side == "near" else (r > lens.focus_mm)
    test = table["rel_error"].abs()[held & on_side]
    cal = dataclasses.replace(cal, holdout={
        "rule": holdout, "side": side, "n_frames": int(test.size), "n_inverted": int(test.count()),
        "psf_choice": {k: float(v) for k, v in choice.items()},
        "median_abs_rel_error": float(test.median()) if test.count() else math.nan,
        "p90_abs_rel_error": float(test.quantile(0.9)) if test.count() else math.nan})
    return cal, table
