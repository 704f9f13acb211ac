"""The line model: blur of bars and gratings, whose edges have an opposite edge within reach.

The step model of the re-blur estimator needs an edge alone within reach of its coarsest
scale. The other side of a thin line (a bar of width ``w``) or the next bar of a grating
lowers the coarse derivative more than the fine one, so the step model reads such an edge as
a large blur; the estimator used to drop it (``AMBIGUOUS``). The line model measures it.

A bar of width ``w`` blurred by ``sigma`` is two opposite steps ``w`` apart. At the edge
pixel the estimator reads the same three derivative peaks ``p0, p1, p2`` as for a step (the
same filters, pre-smoothing, sub-pixel log-quadratic reading) and forms the same ratio
``r = (p0 - p1) / (p1 - p2)``; it also reads the spacing ``d`` (px, along the profile's axis)
from the edge to the nearest opposite-signed edge pixel of the middle scale, both at their
sub-pixel peak positions. ``(d, r)`` is a function of ``(sigma, w)``, and for each sigma
``d`` grows with ``w`` (from about twice the middle scale's total blur at ``w -> 0``, a
blurred line, to ``w`` for a wide bar), so ``r`` at a measured ``d`` determines sigma.

The table is built by measuring: :func:`line_table` runs this very measurement on noiseless
sampled profiles of the PSF's bar (or of a square-wave grating of half-period ``w``, whose
edges have an opposite neighbour on *both* sides) over a grid of sigma, ``w`` and sub-pixel
phases, and tabulates ``r`` against ``(sigma, d)``. Like the step model's table it is in the
plane's pixels, so it serves every pyramid level; an oblique structure's profile along the
axis is a bar of ``w / cos`` and the same orientation correction as for steps applies.

Where no model fits (opposite neighbours at unequal spacings on the two sides, as at a
junction of structures or irregular texture; a ratio outside the table) the block stays
``AMBIGUOUS``; where the opposite edge is nearer than the finest measurement can resolve
(texture finer than the sampling carries) it is ``TOO_FINE``. Measurements and what remains:
docs/lines_and_texture.md.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.ndimage import correlate1d
from scipy.special import erf

from ..derivatives import ALONG_EDGE, _diff_noise, _edge_offset, _kernels, _peak
from ..edges import LINE_RATIO, LinePixels
from .. import pooling

#: Sigma grid of the line tables (plane px).
TABLE_SIGMAS = np.geomspace(0.2, 12.0, 44)
#: Bar-width grid of the line tables (plane px).
TABLE_WIDTHS = np.geomspace(0.05, 24.0, 64)
#: Sub-pixel phases averaged per (sigma, w).
TABLE_PHASES = 4
#: Spacing grid (plane px) at which r is tabulated per sigma.
TABLE_D = np.geomspace(0.8, 24.0, 128)
#: A table column is used up to the blur where r stops falling by at least this slope
#: (-d ln r / d ln s0, s0 the finest measurement's total blur): beyond, the structure is finer than the blur and r no longer
#: tells the blur (a blurred grating tends to a sinusoid, whose ratio is blur-independent).
MIN_SLOPE = 0.1
#: Two-sided neighbours count as a grating when their spacings agree within this ratio.
GRATING_TOL = 1.15
#: A ratio up to this fraction below a column's end (the blurred-line limit) reads as that end.
END_TOL = 0.05
#: The finer level the line model adds to the Gaussian's default levels (sigma_a, sigma_b; px,
#: pre-smoothing sigma_a / 2): at the finest default level (2, 4) a grating of half-period
#: 3-6 px under a blur of 0.5-2 px is nearly a sinusoid and reads nothing, or reads high
#: (docs/lines_and_texture.md, "A finer level for the line model").
FINE_LEVEL = (1.0, 2.0)
#: The finer level counts only with its line and grating readings (its step readings are the
#: default levels' business) and only where they are precise: predicted relative std at most
#: this (on near-sinusoids, which it cannot read, it predicts 0.2 or more).
FINE_MAX_EPS = 0.10
#: A grating reading in the last part of its table column, above this fraction of the blur
#: where the column ends (where the ratio has almost stopped falling, MIN_SLOPE), is no
#: reading (TOO_FINE): a near-sinusoid, whose ratio no longer depends on the blur, is read
#: there (a grating of half-period 4 px under 1.5 px of blur read 1.2-1.3 px at the finer
#: level; infeasible cells of texture_table.py read 0.4-15 % of their blocks).
GRATING_CUT_FRAC = 0.9
#: Where a ratio fits both a wide bar and a thin line (a fold of the table), the two blurs
#: must agree within this (log) for an estimate; otherwise no model fits uniquely (NaN).
FOLD_TOL = math.log(1.1)
#: The opposite neighbour is searched this far beyond the ambiguity reach (plane px).
SEARCH_EXTRA = 3

#: Models: the kinds of structure, with their names as used in BlurMap.model.
BAR, GRATING = 0, 1


def _bar_profile(x, sigma, w):
    """A bright bar of unit height, centred at 0, blurred by a Gaussian (x, w, sigma in px)."""
    s = math.sqrt(2.0) * sigma
    return 0.5 * (erf((x + w / 2) / s) - erf((x - w / 2) / s))


def _grating_profile(x, sigma, w, reach=None):
    """A square wave of half-period w with an up-edge at -w/2, Gaussian-blurred.

    Exact within ``reach`` px of 0 (the edges beyond ``reach + 6 sigma`` are left out: the
    measurement looks only near the centre).
    """
    s = math.sqrt(2.0) * sigma
    if reach is None:
        reach = 24.0 + 2.0 * w
    span = reach + 6.0 * sigma
    k0 = -int(math.ceil(span / w)) - 1
    k0 -= k0 % 2  # start on an up-edge
    k1 = int(math.ceil(span / w)) + 1
    out = np.zeros_like(x)
    for k in range(k0, k1 + 1):
        sign = 1.0 if k % 2 == 0 else -1.0
        out += sign * 0.5 * (1.0 + erf((x - (-w / 2 + k * w)) / s))
    return out


def _model_size(model, sigma: float):
    """The size of ``model`` whose moment-matched sigma is ``sigma`` (px), by interpolation in
    log sigma over its tabulated sizes; None outside them."""
    sig = model.sigmas()
    if not (sig[0] <= sigma <= sig[-1]):
        return None
    return float(np.interp(math.log(sigma), np.log(sig), np.asarray(model.sizes, float)))


_MODEL_PROFILES: dict = {}


def model_profiles(model):
    """``(bar, grating)`` profile functions ``(x, sigma, w)`` of a :class:`.models.PSFModel`.

    Drawn from the model's straight edge ``E = model.profile(size, 0)`` (pixel aperture
    included, as the step tables are): a bar is ``E(x + w/2) - E(x - w/2)``, a grating the
    alternating sum of such edges. NaN where ``sigma`` is outside the model's sizes. None for
    the analytic Gaussian (the closed-form :func:`_bar_profile`, :func:`_grating_profile`).
    One pair per model object, so the cached tables are built once per model.
    """
    if model is None or getattr(model, "analytic", False):
        return None, None
    if id(model) in _MODEL_PROFILES:
        return _MODEL_PROFILES[id(model)][1]

    def edge(sigma):
        size = _model_size(model, sigma)
        return None if size is None else model.profile(size, 0.0)

    def bar_p(x, sigma, w):
        e = edge(sigma)
        if e is None:
            return np.full(np.shape(x), np.nan)
        return e(x + w / 2) - e(x - w / 2)

    def grating_p(x, sigma, w, reach=None):
        e = edge(sigma)
        if e is None:
            return np.full(np.shape(x), np.nan)
        if reach is None:
            reach = 24.0 + 2.0 * w
        span = reach + 8.0 * sigma
        k0 = -int(math.ceil(span / w)) - 1
        k0 -= k0 % 2
        k1 = int(math.ceil(span / w)) + 1
        out = np.zeros(np.shape(x))
        for k in range(k0, k1 + 1):
            out += (1.0 if k % 2 == 0 else -1.0) * e(x - (-w / 2 + k * w))
        return out

    _MODEL_PROFILES[id(model)] = (model, (bar_p, grating_p))  # the model kept alive with its id
    return bar_p, grating_p


def _local_max(a):
    """Non-maximum suppression along axis 1 as the estimator does it (>= left, > right)."""
    m = np.zeros(a.shape, bool)
    c = a[:, 1:-1]
    m[:, 1:-1] = (c >= a[:, :-2]) & (c > a[:, 2:])
    return m


def _offset(l_m, l_0, l_p):
    curv = l_m - 2.0 * l_0 + l_p
    ok = curv < -1e-9
    d = np.where(ok, (l_m - l_p) / (2.0 * np.where(ok, curv, -1.0)), 0.0)
    return np.clip(d, -0.5, 0.5)


def _logs(g, rows, cols):
    tiny = 1e-12
    a = np.abs(g)
    return (np.log(np.maximum(a[rows, cols - 1], tiny)), np.log(np.maximum(a[rows, cols], tiny)),
            np.log(np.maximum(a[rows, cols + 1], tiny)))


def _peak_at(g, rows, cols, delta):
    lm, l0, lp = _logs(g, rows, cols)
    return np.exp(l0 + 0.5 * delta * (lp - lm) + 0.5 * delta * delta * (lp - 2.0 * l0 + lm))


def _measure_profiles(prof, scales, x_edge, kernels, two_sided):
    """The estimator's measurement on rows of ``prof`` at the up-edge near ``x_edge`` (index).

    Returns num, den (the ratio's parts) and d (spacing to the nearest opposite edge pixel of
    the middle scale, mean of both sides when ``two_sided``), NaN where a peak is missing.
    """
    g = [correlate1d(prof, kernels(t)[1].astype(np.float64), axis=1, mode="reflect") for t in scales]
    a1 = np.abs(g[1])
    nms = _local_max(a1) & (a1 > 1e-6 * a1.max(axis=1, keepdims=True))
    n, N = prof.shape
    cols = np.arange(N)[None, :]
    pos = nms & (g[1] > 0)
    neg = nms & (g[1] < 0)
    # the up-edge's peak: the positive maximum nearest x_edge
    dist = np.where(pos, np.abs(cols - x_edge[:, None]), np.inf)
    c0 = np.argmin(dist, axis=1)
    ok = np.isfinite(dist[np.arange(n), c0]) & (c0 > 0) & (c0 < N - 1)
    rows = np.arange(n)
    c0 = np.clip(c0, 1, N - 2)
    delta = _offset(*_logs(g[1], rows, c0))
    p = [_peak_at(gt, rows, c0, delta) for gt in g]
    num, den = p[0] - p[1], p[1] - p[2]
    # nearest negative maxima to the right and to the left
    right = np.where(neg & (cols > c0[:, None]), cols - c0[:, None], np.inf).min(axis=1)
    left = np.where(neg & (cols < c0[:, None]), c0[:, None] - cols, np.inf).min(axis=1)
    out = []
    for k, sgn in ((right, 1), (left, -1)):
        fin = np.isfinite(k)
        kk = np.where(fin, k, 1).astype(int)
        cn = np.clip(c0 + sgn * kk, 1, N - 2)
        dn = _offset(*_logs(g[1], rows, cn))
        out.append(np.where(fin, kk + sgn * (dn - delta), np.nan))
    d_right, d_left = out
    d = 0.5 * (d_right + d_left) if two_sided else d_right
    # a structure whose middle-scale peak is below 1e-3 of the unit step's has vanished in
    # the blur (a fine grating): nothing is measured there
    bad = ~ok | ~np.isfinite(d) | ~(num > 0) | ~(den > 0) | ~(p[1] > 1e-3 / (2.5 * scales[1]))
    return np.where(bad, np.nan, num), np.where(bad, np.nan, den), np.where(bad, np.nan, d)


def _model_of(profile):
    """The PSFModel whose :func:`model_profiles` ``profile`` is, or None."""
    for model, profs in _MODEL_PROFILES.values():
        if profile is not None and any(profile is p for p in profs):
            return model
    return None


@lru_cache(maxsize=32)
def line_table(scales: tuple, kind: int = BAR, profile=None):
    """Ratio table of the line model at ``scales``: shipped (the disc's, see
    :func:`save_line_tables`) or measured now by :func:`build_line_table`."""
    model = _model_of(profile)
    if model is not None:
        shipped = _shipped(model, tuple(float(t) for t in scales), kind)
        if shipped is not None:
            return shipped
    return build_line_table(scales, kind, profile)


def build_line_table(scales: tuple, kind: int = BAR, profile=None):
    """Ratio table of the line model at ``scales`` = (t0, t1, t2) (plane px), by measuring.

    Parameters
    ----------
    scales : (float, float, float)
        The level's total derivative scales on its plane (px).
    kind : {BAR, GRATING}
        An isolated bar (neighbour on one side) or a 50 % square-wave grating (both sides).
    profile : callable, optional
        ``profile(x, sigma, w)``: the noiseless blurred structure of the PSF model sampled at
        ``x`` (px); default the Gaussian bar / grating. A PSF model of the estimator (issue
        11's ``psf=``) passes its own.

    Returns
    -------
    sigmas : numpy.ndarray
        :data:`TABLE_SIGMAS` (px).
    r_of_d : numpy.ndarray
        ``(len(sigmas), len(TABLE_D))``: the measured ratio at each sigma and spacing
        :data:`TABLE_D`, NaN where that spacing does not occur at that sigma.
    d_start, r_start : numpy.ndarray
        Per sigma, the smallest spacing measured (the narrowest structure: for a bar the
        blurred-line limit) and its ratio: the end of each spacing's column, where sigma is
        largest for that spacing.
    """
    if profile is None:
        profile = _bar_profile if kind == BAR else _grating_profile
    t2 = scales[2]
    N = int(2 * math.ceil(4.0 * t2 + 6.0 * TABLE_SIGMAS.max() + 2 * TABLE_WIDTHS.max()) + 32)
    x = np.arange(N, dtype=float) - N // 2
    phases = (np.arange(TABLE_PHASES) + 0.5) / TABLE_PHASES
    # a grating finer than a pixel aliases; its edges are not resolved by any level
    widths = TABLE_WIDTHS if kind == BAR else TABLE_WIDTHS[(TABLE_WIDTHS >= 1.0) & (TABLE_WIDTHS <= 16.0)]
    r_of_d = np.full((TABLE_SIGMAS.size, TABLE_D.size), np.nan)
    d_start = np.full(TABLE_SIGMAS.size, np.nan)
    r_start = np.full(TABLE_SIGMAS.size, np.nan)
    for i, s in enumerate(TABLE_SIGMAS):
        prof, xe, ws = [], [], []
        for w in widths:
            for ph in phases:
                prof.append(profile(x - ph, s, w))
                xe.append(N // 2 + ph - w / 2)
                ws.append(w)
        prof = np.asarray(prof)
        if not np.isfinite(prof).all():
            continue  # sigma outside the PSF model's sizes
        num, den, d = _measure_profiles(prof, scales, np.asarray(xe), _kernels, kind == GRATING)
        num = num.reshape(widths.size, TABLE_PHASES)
        den = den.reshape(widths.size, TABLE_PHASES)
        d = d.reshape(widths.size, TABLE_PHASES)
        # the spacing must be the structure's: at least w for a bar (the peaks repel), w for
        # a grating (symmetric); otherwise the peaks found were not the structure's edges
        lo, hi = (0.8, np.inf) if kind == BAR else (0.8, 1.25)
        good = np.isfinite(num).all(axis=1)
        with np.errstate(invalid="ignore"):
            good &= np.all((d >= lo * widths[:, None]) & (d <= hi * widths[:, None]), axis=1)
        with np.errstate(invalid="ignore"):
            r_w = num.sum(axis=1) / den.sum(axis=1)
            d_w = d.mean(axis=1)
        r_w, d_w = r_w[good], d_w[good]
        if d_w.size < 2:
            continue
        # keep the part where d increases with w (the tabulated relation d -> r)
        keep = np.ones(d_w.size, bool)
        dmax = -np.inf
        for k in range(d_w.size):
            if d_w[k] <= dmax:
                keep[k] = False
            else:
                dmax = d_w[k]
        r_w, d_w = r_w[keep], d_w[keep]
        d_start[i], r_start[i] = d_w[0], r_w[0]
        # a node within 1e-9 of the measured spacings counts as inside: the widest structure's
        # spacing lands on TABLE_D's last node, and which side of it is the CPU's last bit
        inside = (TABLE_D >= d_w[0] * (1 - 1e-9)) & (TABLE_D <= d_w[-1] * (1 + 1e-9))
        r_of_d[i, inside] = np.interp(np.log(TABLE_D[inside]), np.log(d_w), r_w)
    # each spacing's column: keep sigmas from the smallest while r falls steeply enough
    # (slope against the log of the finest measurement's total blur sqrt(sigma^2 + t0^2):
    # against sigma itself every ratio flattens as sigma -> 0, where t0 dominates)
    ls = 0.5 * np.log(TABLE_SIGMAS**2 + scales[0] ** 2)
    r_raw = r_of_d.copy()  # before the cut: where the ratio turns back up, a second solution
    for k in range(TABLE_D.size):
        c = r_of_d[:, k]
        ok = np.nonzero(np.isfinite(c))[0]
        if ok.size < 2:
            r_of_d[:, k] = np.nan
            continue
        stop = ok.size
        for q in range(ok.size - 1):
            i0, i1 = ok[q], ok[q + 1]
            slope = -(math.log(max(c[i1], 1e-12)) - math.log(max(c[i0], 1e-12))) / (ls[i1] - ls[i0])
            if not (c[i1] > 0 and slope >= MIN_SLOPE) or i1 != i0 + 1:
                stop = q + 1
                break
        r_of_d[ok[stop:], k] = np.nan
    return TABLE_SIGMAS.copy(), r_of_d, d_start, r_start, r_raw


def invert_line(r, d, scales, kind: int = BAR, profile=None, end_tol: float | None = None):
    """Blur (plane px) of a line structure from its measured ratio ``r`` and spacing ``d``.

    At the spacing ``d`` the table's ratio falls monotonically with sigma; ``r`` is inverted
    along it (linear interpolation in log sigma). NaN where ``d`` or ``r`` is outside the
    table (no model fits). ``end_tol``: a bar's ratio up to this fraction below its column's
    end (the blurred-line limit, where the spacing alone fixes sigma) reads as that end.

    Returns
    -------
    sigma : numpy.ndarray
        Blur along the profile's axis (plane px), NaN where no model fits.
    too_fine : numpy.ndarray of bool
        The spacing is below what any tabulated blur produces (finer than the sampling), or
        the ratio says more blur than a structure of that spacing still shows.

    Notes
    -----
    The stages: :func:`_table_columns` (the table's ratio against log sigma at each spacing),
    :func:`_column_ends` (where each column's blurred-line limit lies) and, per reading,
    :func:`_invert_column`.
    """
    if end_tol is None:
        end_tol = END_TOL
    sig, tab, d_start, r_start, raw = line_table(tuple(float(t) for t in scales), kind, profile)
    r = np.atleast_1d(np.asarray(r, float))
    d = np.atleast_1d(np.asarray(d, float))
    out = np.full(r.shape, np.nan)
    fin = np.isfinite(r) & np.isfinite(d) & (d > 0)
    dd = np.log(d[fin])
    col, col_raw = _table_columns(tab, dd), _table_columns(raw, dd)
    smallest = np.nanmin(d_start)
    too_fine = np.zeros(r.shape, bool)
    too_fine[fin] = d[fin] < smallest
    rf = r[fin]
    res = np.full(rf.shape, np.nan)
    lsig = np.log(sig)
    end_ls, end_r = _column_ends(d_start, r_start, lsig, kind, dd)
    fine_idx = np.zeros(rf.size, bool)
    for k in range(rf.size):
        res[k], fine_idx[k] = _invert_column(col[k], col_raw[k], rf[k], end_ls[k], end_r[k], lsig, kind,
                                             end_tol)
    out[fin] = res
    too_fine[np.flatnonzero(fin)[fine_idx]] = True
    return out, too_fine


def _table_columns(table: np.ndarray, dd: np.ndarray) -> np.ndarray:
    """The table's ratio at each reading's spacing: ``(len(dd), sigmas)``, each sigma's row
    (over :data:`TABLE_D`) interpolated in log spacing at ``dd`` (log plane px); NaN outside
    the row's finite span."""
    ld = np.log(TABLE_D)
    out = np.full((dd.size, table.shape[0]), np.nan)
    for i in range(table.shape[0]):
        row = table[i]
        ok = np.isfinite(row)
        if ok.sum() < 2:
            continue
        lo, hi = ld[ok][0], ld[ok][-1]
        v = np.interp(dd, ld[ok], row[ok])
        v[(dd < lo) | (dd > hi)] = np.nan
        out[:, i] = v
    return out


def _column_ends(d_start: np.ndarray, r_start: np.ndarray, lsig: np.ndarray, kind: int,
                 dd: np.ndarray) -> tuple:
    """Where each reading's column ends: a bar column ends where its spacing is the narrowest
    bar's at that sigma (between two grid sigmas), interpolated from the rows' starts
    (``d_start`` in plane px, ``r_start`` the ratio there) at ``dd`` (log plane px).

    Returns
    -------
    (end_ls, end_r)
        The end's log sigma (plane px) and its ratio per reading; NaN for a grating (its
        spacing is its period's half at any sigma) or outside the starts' span.
    """
    st = np.isfinite(d_start) & (kind == BAR)
    inc = st.copy()
    inc[st] = np.concatenate([[True], np.diff(d_start[st]) > 0])
    lds, lss, rs = np.log(d_start[inc]), lsig[inc], r_start[inc]
    if lds.size >= 2:
        return (np.interp(dd, lds, lss, left=np.nan, right=np.nan),
                np.interp(dd, lds, rs, left=np.nan, right=np.nan))
    end = np.full(dd.size, np.nan)
    return end, end


def _invert_column(c: np.ndarray, c_raw: np.ndarray, r: float, end_ls: float, end_r: float,
                   lsig: np.ndarray, kind: int, end_tol: float) -> tuple:
    """One reading's ratio ``r`` inverted along its column ``c`` (the ratio at each of
    ``lsig``, the table's log sigmas; ``c_raw`` the column before its cut at
    :data:`MIN_SLOPE`), closed at its end ``(end_ls, end_r)`` (:func:`_column_ends`).

    Returns
    -------
    (sigma, too_fine)
        The blur (plane px; NaN where no model fits uniquely: the ratio outside the column,
        or a second solution beyond a fold more than :data:`FOLD_TOL` away) and whether the
        ratio says more blur than the structure still shows.
    """
    ok = np.isfinite(c)
    if ok.sum() < 1:
        return math.nan, False
    cs, ls, fold = _close_column(c[ok], lsig[ok], r, end_ls, end_r, end_tol)
    if cs.size < 2:
        return math.nan, False
    # r falls with sigma: find the bracketing pair (first crossing from above)
    above = cs >= r
    idx = np.nonzero(above[:-1] & ~above[1:])[0]
    if idx.size == 0:
        # Near the blurred-line limit the spacing alone fixes sigma (d ~ the middle scale's
        # profile width) and r folds over slightly with w: a ratio a little below the
        # column's end is that end (within END_TOL).
        if np.isfinite(end_ls) and ls[-1] == end_ls and r >= cs[-1] * (1.0 - end_tol):
            return math.exp(end_ls), False
        # else, below the end: more blur than a structure of this spacing still shows (a
        # grating tends to a sinusoid, whose ratio no longer depends on the blur)
        return math.nan, bool(r < cs[-1])
    j = idx[0]
    t = (cs[j] - r) / (cs[j] - cs[j + 1])
    res = math.exp(ls[j] + t * (ls[j + 1] - ls[j]))
    if kind == GRATING and res > GRATING_CUT_FRAC * math.exp(ls[-1]):
        return math.nan, True
    fold = _raw_fold(c_raw, lsig, cs[-1], ls[-1], r, fold)
    if fold is not None and abs(fold - math.log(res)) > FOLD_TOL:
        return math.nan, False  # two structures fit, a wide sharp bar and a thin blurred line
    return res, False


def _close_column(cs: np.ndarray, ls: np.ndarray, r: float, end_ls: float, end_r: float,
                  end_tol: float) -> tuple:
    """A column's ratios ``cs`` at log sigmas ``ls`` closed by its end point.

    Where the column's end (the blurred-line limit) has a lower ratio than its last falling
    point, the end is appended. Where it has a higher one, the ratio rises again between
    them (a line much thinner than the PSF: the disc's lines, the Gaussian's below about
    0.8 px), and a ratio ``r`` in that range has a second solution there, at nearly the blur
    the spacing alone gives: its log sigma is returned as ``fold`` (else None).

    Returns
    -------
    (cs, ls, fold)
    """
    fold = None
    if np.isfinite(end_ls) and end_ls > ls[-1] and np.isfinite(end_r):
        if end_r < cs[-1]:
            cs, ls = np.append(cs, end_r), np.append(ls, end_ls)
        elif end_r > cs[-1] * (1.0 + end_tol) and cs[-1] <= r <= end_r:
            t = (r - cs[-1]) / (end_r - cs[-1])
            fold = ls[-1] + t * (end_ls - ls[-1])
    return cs, ls, fold


def _raw_fold(c_raw: np.ndarray, lsig: np.ndarray, c_last: float, ls_last: float, r: float, fold):
    """The nearest second solution's log sigma: beyond the cut (``ls_last``, the column's
    last log sigma, its ratio ``c_last``) the uncut column ``c_raw`` may come back to the
    ratio ``r`` (the disc's lines and gratings: its transfer function has side lobes).
    Returns the smaller of that and ``fold`` (either may be None)."""
    beyond = np.nonzero(np.isfinite(c_raw) & (lsig > ls_last + 1e-12))[0]
    if beyond.size:
        above_r = c_raw[beyond] >= r
        prev = c_last >= r
        flips = np.nonzero(np.concatenate([[above_r[0] != prev], above_r[1:] != above_r[:-1]]))[0]
        if flips.size:
            fold = lsig[beyond[flips[0]]] if fold is None else min(fold, lsig[beyond[flips[0]]])
    return fold


# --- shipped tables ---------------------------------------------------------------------------
#: Where the shipped line tables live (one file per PSF model: ``<name>_lines.npz``).
LINE_TABLE_DIR = Path(__file__).resolve().parents[1] / "tables"
#: Version of the line tables' format and measurement (bump when either changes).
LINE_TABLE_VERSION = 2
#: Plane scales of the shipped tables: those of every level of scales.DEFAULT_LEVELS (1, 2, 4)
#: and of the half-octave levels scales.TABULATED_LEVELS adds for a tabulated PSF (sqrt 2 times).
SHIPPED_SCALES = ((1.0, 2.0, 4.0), tuple(math.sqrt(2.0) * t for t in (1.0, 2.0, 4.0)))


def _line_meta(model_name: str) -> dict:
    return {"version": LINE_TABLE_VERSION, "model": model_name, "min_slope": MIN_SLOPE,
            "phases": TABLE_PHASES, "sigmas": [float(TABLE_SIGMAS[0]), float(TABLE_SIGMAS[-1]), TABLE_SIGMAS.size],
            "widths": [float(TABLE_WIDTHS[0]), float(TABLE_WIDTHS[-1]), TABLE_WIDTHS.size],
            "d": [float(TABLE_D[0]), float(TABLE_D[-1]), TABLE_D.size]}


_SHIPPED: dict = {}


def _shipped(model, scales: tuple, kind: int):
    """The shipped table of ``model`` at ``scales`` for ``kind``, or None (no file, other
    scales, or a file written by another version or grid: then it is measured afresh)."""
    name = model.name
    if name not in _SHIPPED:
        _SHIPPED[name] = {}
        path = LINE_TABLE_DIR / f"{name}_lines.npz"
        if path.exists():
            _SHIPPED[name] = load_line_tables(path, name)
    return _SHIPPED[name].get((scales, kind))


def load_line_tables(path, model_name: str) -> dict:
    """Tables written by :func:`save_line_tables`: ``{(scales, kind): table}``; empty when
    the file was written for another model, version or grid."""
    with np.load(Path(path), allow_pickle=False) as z:
        if json.loads(str(z["meta"])) != _line_meta(model_name):
            return {}
        out = {}
        n = 0
        while f"scales_{n}" in z:
            key = (tuple(float(v) for v in z[f"scales_{n}"]), int(z[f"kind_{n}"]))
            out[key] = (z[f"sigmas_{n}"], z[f"r_of_d_{n}"], z[f"d_start_{n}"], z[f"r_start_{n}"],
                        z[f"r_raw_{n}"])
            n += 1
    return out


def save_line_tables(model, path=None, scales=SHIPPED_SCALES) -> Path:
    """Measure ``model``'s bar and grating tables at ``scales`` and write them to ``path``
    (default ``tables/<name>_lines.npz`` in the package)."""
    path = LINE_TABLE_DIR / f"{model.name}_lines.npz" if path is None else Path(path)
    profiles = model_profiles(model)
    arrays = {"meta": np.array(json.dumps(_line_meta(model.name)))}
    n = 0
    for sc in scales:
        for kd in (BAR, GRATING):
            sig, tab, d0, r0, raw = build_line_table(tuple(float(t) for t in sc), kd, profiles[kd])
            arrays.update({f"scales_{n}": np.array(sc, float), f"kind_{n}": np.array(kd),
                           f"sigmas_{n}": sig, f"r_of_d_{n}": tab, f"d_start_{n}": d0, f"r_start_{n}": r0,
                           f"r_raw_{n}": raw})
            n += 1
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)
    return path


# --- the estimator's side: per-plane measurement and per-level inversion -----------------------
def measure_plane_lines(pl, scl, px: LinePixels):
    """Line-model sums per block for the edge pixels that have an opposite edge within reach.

    Parameters
    ----------
    pl : blurlib.estimate.derivatives plane
        The pyramid plane (its axis map, signed derivatives at the level's scales, cos^2).
    scl : tuple of float
        The level's three scales (plane px).
    px : LinePixels
        The plane's ambiguous edge pixels (``edges._measure_plane``'s ``line_pixels``).

    Returns
    -------
    dict
        Per-block sums for each kind (BAR, GRATING: :func:`_block_line_sums`) and ``nofit``,
        the counts of the pixels no model fits.

    Notes
    -----
    The stages: :func:`_opposite_strength` (how strong the opposite-signed derivative is on
    each side), :func:`_opposite_edges` (the nearest opposite-signed edge pixel on each
    side), :func:`_edge_distances` (their sub-pixel distances), :func:`_line_kind` (bar,
    grating or none, and the spacing) and :func:`_block_line_sums`.
    """
    opp_r, opp_l = _opposite_strength(px)
    right, left = _opposite_edges(pl, px)
    d_r, d_l, ysafe, xsafe, delta = _edge_distances(px, right, left)
    kind, d = _line_kind(px, scl, d_r, d_l, opp_r, opp_l)
    return _block_line_sums(pl, scl, px, kind, d, ysafe, xsafe, delta)


def _step_along(px: LinePixels, sgn: int, k) -> tuple:
    """The pixels ``k`` plane px from each edge pixel along its own axis (``sgn`` +1: right
    or down, -1: left or up), clipped to the plane: ``(rows, columns)``."""
    H, W = px.edge.shape
    yy = np.where(px.horiz, px.ys, np.clip(px.ys + sgn * k, 0, H - 1))
    xx = np.where(px.horiz, np.clip(px.xs + sgn * k, 0, W - 1), px.xs)
    return yy, xx


def _opposite_strength(px: LinePixels) -> tuple:
    """The strongest opposite-signed middle-scale derivative within ``px.reach`` on each side
    of each edge pixel (right/down, left/up; luminance per plane px): a side is empty only
    if it stays below :data:`LINE_RATIO` of the edge's own (as the ambiguity test)."""
    n = px.ys.size
    opp_r = np.zeros(n, np.float32)
    opp_l = np.zeros(n, np.float32)
    sgn0 = np.where(px.v0 > 0, 1.0, -1.0).astype(np.float32)
    for k in range(1, px.reach + 1):
        for sgn, acc in ((1, opp_r), (-1, opp_l)):
            yy, xx = _step_along(px, sgn, k)
            v = np.where(px.horiz, px.sx1[yy, xx], px.sy1[yy, xx])
            np.maximum(acc, -sgn0 * v, out=acc)
    return opp_r, opp_l


def _opposite_edges(pl, px: LinePixels) -> tuple:
    """The distance (whole plane px, 0 for none) to the nearest opposite-signed edge pixel
    of the same axis on each side (right/down, left/up), searched to ``px.reach`` plus
    :data:`SEARCH_EXTRA`."""
    edge, horiz = px.edge, pl.horiz
    pos_x = edge & horiz & (px.sx1 > 0)
    neg_x = edge & horiz & (px.sx1 < 0)
    pos_y = edge & ~horiz & (px.sy1 > 0)
    neg_y = edge & ~horiz & (px.sy1 < 0)
    n = px.ys.size
    right = np.zeros(n, np.int64)
    left = np.zeros(n, np.int64)
    pos = px.v0 > 0
    h = px.horiz
    for k in range(1, px.reach + SEARCH_EXTRA + 1):
        for sgn, found in ((1, right), (-1, left)):
            need = found == 0
            if not need.any():
                continue
            yy, xx = _step_along(px, sgn, k)
            opp = np.where(h, np.where(pos, neg_x[yy, xx], pos_x[yy, xx]),
                           np.where(pos, neg_y[yy, xx], pos_y[yy, xx]))
            found[need & opp] = k
    return right, left


def _edge_offsets(px: LinePixels, yy, xx):
    """The sub-pixel offsets (plane px) of the edge maxima at ``(yy, xx)`` along each edge
    pixel's axis."""
    h = px.horiz
    ones, zeros = np.ones_like(h), np.zeros_like(h)
    return np.where(h, _edge_offset(px.ax1, yy, xx, ones), _edge_offset(px.ay1, yy, xx, zeros))


def _edge_distances(px: LinePixels, right, left) -> tuple:
    """The sub-pixel distances (plane px) from each edge pixel to its opposite neighbours.

    Returns
    -------
    (d_r, d_l, ysafe, xsafe, delta)
        The distances to the right/down and left/up (NaN where none was found), the edge
        pixels' positions kept one pixel inside the plane and their own sub-pixel offsets.
    """
    H, W = px.edge.shape
    h, ys, xs = px.horiz, px.ys, px.xs
    ysafe = np.clip(ys, 1, H - 2)
    xsafe = np.clip(xs, 1, W - 2)
    delta = _edge_offsets(px, ysafe, xsafe)
    dist = []
    for sgn, found in ((1, right), (-1, left)):
        yy = np.clip(np.where(h, ys, ys + sgn * found), 1, H - 2)
        xx = np.clip(np.where(h, xs + sgn * found, xs), 1, W - 2)
        dn = _edge_offsets(px, yy, xx)
        dist.append(np.where(found > 0, found + sgn * (dn - delta), np.nan))
    d_r, d_l = dist
    return d_r, d_l, ysafe, xsafe, delta


def _line_kind(px: LinePixels, scl, d_r, d_l, opp_r, opp_l) -> tuple:
    """Each edge pixel's structure and spacing: a grating where both sides have a neighbour
    at spacings within :data:`GRATING_TOL`, a bar where one side has one and the other is
    empty (searched wholly inside the plane's edge region and quiet: :func:`_opposite_strength`),
    else none (-1).

    Returns
    -------
    (kind, d)
        ``BAR``, ``GRATING`` or -1 per pixel, and the spacing (plane px): the mean of the two
        for a grating, else the one found.
    """
    H, W = px.edge.shape
    h, reach = px.horiz, px.reach
    both = np.isfinite(d_r) & np.isfinite(d_l)
    one = np.isfinite(d_r) ^ np.isfinite(d_l)
    # a side searched in vain only counts as empty when its whole search lay inside the
    # region where edge pixels exist (the estimator's border margin): near the border a
    # grating's last edge would otherwise pass for a bar
    margin = int(math.ceil(2.0 * scl[2])) + 1
    pos_ax = np.where(h, px.xs, px.ys)
    size_ax = np.where(h, W, H)
    room_r = pos_ax + reach < size_ax - margin
    room_l = pos_ax - reach >= margin
    quiet_r = opp_r < LINE_RATIO * np.abs(px.v0)
    quiet_l = opp_l < LINE_RATIO * np.abs(px.v0)
    one &= np.where(np.isfinite(d_r), room_l & quiet_l, room_r & quiet_r)
    with np.errstate(invalid="ignore"):
        ratio = np.maximum(d_r, d_l) / np.minimum(d_r, d_l)
    grating = both & (ratio <= GRATING_TOL)
    kind = np.full(px.ys.size, -1)
    kind[one] = BAR
    kind[grating] = GRATING
    d = np.where(grating, 0.5 * (d_r + d_l), np.where(np.isfinite(d_r), d_r, d_l))
    return kind, d


def _block_line_sums(pl, scl, px: LinePixels, kind, d, ysafe, xsafe, delta) -> dict:
    """The per-block sums the line model inverts (:func:`invert_level`).

    Each pixel's signed derivative peaks at the three scales give the ratio's numerator
    ``p0 - p1`` and denominator ``p1 - p2`` (kept where both are positive); per kind (BAR,
    GRATING) and block: ``snum``, ``sden``, ``sd`` (spacing times denominator, plane px),
    ``sw`` (cos^2 of the profile's angle times denominator) and ``cnt`` (pixels); ``nofit``
    counts the pixels of no kind or not monotonic.
    """
    h, bid, nblocks = px.horiz, px.block_id, px.nblocks
    ones, zeros = np.ones_like(h), np.zeros_like(h)
    p = []
    for t in scl:
        gx, gy = pl.signed(t)
        p.append(np.where(h, _peak(gx, ysafe, xsafe, ones, delta), _peak(gy, ysafe, xsafe, zeros, delta)))
    num, den = p[0] - p[1], p[1] - p[2]
    mono = (num > 0) & (den > 0)
    c2 = pl.cos2(ysafe, xsafe)
    c2 = np.where(h, c2, 1.0 - c2)
    out = {"nofit": np.bincount(bid[(kind < 0) | ~mono], minlength=nblocks)}
    for kd in (BAR, GRATING):
        sel = (kind == kd) & mono
        b = bid[sel]
        out[kd] = {
            "snum": np.bincount(b, weights=num[sel], minlength=nblocks),
            "sden": np.bincount(b, weights=den[sel], minlength=nblocks),
            "sd": np.bincount(b, weights=d[sel] * den[sel], minlength=nblocks),
            "sw": np.bincount(b, weights=c2[sel] * den[sel], minlength=nblocks),
            "cnt": np.bincount(b, minlength=nblocks),
        }
    return out


def invert_level(lines, scl, f, pl, min_edge_pixels, psf=None):
    """Per-block line estimates at one level: sigma (full px), predicted relative std, count,
    kind, and whether the spacing was too fine for the table. Arrays of length nblocks.

    ``psf``: the estimator's :class:`.models.PSFModel` (None or the Gaussian: the closed-form
    profiles); its bars and gratings (:func:`model_profiles`) make the tables."""
    nb = lines["nofit"].size
    best = {"est": np.full(nb, np.nan), "eps": np.full(nb, np.inf), "cnt": np.zeros(nb, np.int64),
            "kind": np.full(nb, -1), "too_fine": np.zeros(nb, bool)}
    t0, t1, t2 = scl
    v_num, v_den = _diff_noise(t0, t1) * pl.ge_norm2, _diff_noise(t1, t2) * pl.ge_norm2
    profiles = model_profiles(psf)
    for kd in (BAR, GRATING):
        prof = profiles[kd]
        m = lines[kd]
        cnt, sden = m["cnt"], m["sden"]
        ok = (cnt >= min_edge_pixels) & (sden > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.where(ok, m["snum"] / np.where(sden > 0, sden, 1.0), np.nan)
            d = np.where(ok, m["sd"] / np.where(sden > 0, sden, 1.0), np.nan)
            mc2 = np.where(sden > 0, m["sw"] / np.where(sden > 0, sden, 1.0), 1.0)
        sx, fine = invert_line(r, d, scl, kd, prof)
        with np.errstate(invalid="ignore", divide="ignore"):
            s_plane2 = np.maximum(sx * sx * mc2 - ALONG_EDGE**2 * (1.0 - mc2), 0.0)
            s_full2 = f * f * s_plane2 - pl.prefilter_var
            est = np.sqrt(np.maximum(s_full2, 0.0))
            est[~np.isfinite(sx) | (s_full2 <= 0)] = np.nan
            n_eff = np.maximum(cnt / max(1.0, 2.0 * math.sqrt(math.pi) * t1), 1.0)
            mean_den = sden / np.maximum(cnt, 1)
            dr = pl.noise * np.sqrt(v_num + r * r * v_den) / (np.sqrt(n_eff) * mean_den)
            # a bar's blur is at most the blurred-line limit of its spacing: the upper bound
            s_hi, _ = invert_line(r - dr, d, scl, kd, prof, end_tol=np.inf if kd == BAR else END_TOL)
            s_lo, _ = invert_line(r + dr, d, scl, kd, prof)
            # one-sided where r + dr leaves the table (towards no blur); where r - dr leaves it
            # the blur could be anything larger (the structure stops telling blur): unknown
            spread = np.where(np.isfinite(s_hi) & np.isfinite(s_lo), 0.5 * (s_hi - s_lo),
                              np.where(np.isfinite(s_hi), s_hi - sx, np.inf))
            eps = spread / sx * (f * f * s_plane2 / np.maximum(s_full2, 1e-12))
        eps[~np.isfinite(eps)] = np.inf
        take = np.isfinite(est) & (cnt > best["cnt"])
        for key, val in (("est", est), ("eps", eps), ("cnt", cnt)):
            best[key][take] = val[take]
        best["kind"][take] = kd
        best["too_fine"] |= ok & fine
    return best


def pool_sums(line_sums: dict, k: int, nby: int, nbx: int) -> dict:
    """The line sums of a level pooled over the (2k+1)^2 neighbouring blocks by
    :func:`blurlib.estimate.pooling.pool_sums`, as the step sums are: a block keeps a
    measurement only where it holds line pixels of its own."""
    if k == 0:
        return line_sums
    keys = ("snum", "sden", "sd", "sw", "cnt")
    out = dict(line_sums)
    for kd in (BAR, GRATING):
        m = line_sums[kd]
        own = m["cnt"] > 0
        box = pooling.pool_sums(np.stack([np.asarray(m[key], float) for key in keys]), k, nby, nbx)
        pooled = {key: np.where(own, box[i], 0.0) for i, key in enumerate(keys[:-1])}
        pooled["cnt"] = np.where(own, np.rint(box[-1]).astype(np.int64), 0)
        out[kd] = pooled
    return out


def bar_solutions(r: float, d: float, scales=(1.0, 2.0, 4.0), profile=None,
                  sigmas=None, widths=None) -> list:
    """Every bar ``(sigma, w)`` (plane px) whose noiseless measurement gives ratio ``r`` at
    spacing ``d``: a diagnostic of the (spacing, ratio) inversion and of its folds.

    For each sigma of ``sigmas`` (default 0.3-6 px, 80 values) the bar widths of ``widths``
    (default 0.2-16 px, 120 values) are measured as :func:`line_table` does; where the
    spacing passes ``d`` the ratio there is compared with ``r``, and each sign change along
    sigma is a solution (linear interpolation in log sigma). One solution: the inversion is
    unique; two or more: a fold (a wide sharp bar and a thin blurred line).

    Returns
    -------
    list of (float, float)
        ``(sigma, w)`` pairs, increasing in sigma (px); empty where nothing fits.
    """
    prof_f = _bar_profile if profile is None else profile
    sigmas = np.geomspace(0.3, 6.0, 80) if sigmas is None else np.asarray(sigmas, float)
    widths = np.geomspace(0.2, 16.0, 120) if widths is None else np.asarray(widths, float)
    N = int(2 * math.ceil(4.0 * scales[2] + 6.0 * sigmas.max() + widths.max()) + 32)
    x = np.arange(N, dtype=float) - N // 2
    phases = (np.arange(TABLE_PHASES) + 0.5) / TABLE_PHASES
    rs, ws = np.full(sigmas.size, np.nan), np.full(sigmas.size, np.nan)
    r_thin = np.full(sigmas.size, np.nan)  # each row's narrowest bar (the blurred-line limit)
    d_thin = np.full(sigmas.size, np.nan)
    for i, s in enumerate(sigmas):
        prof = np.asarray([prof_f(x - ph, s, w) for w in widths for ph in phases])
        if not np.isfinite(prof).all():
            continue
        xe = np.asarray([N // 2 + ph - w / 2 for w in widths for ph in phases])
        num, den, dd = _measure_profiles(prof, scales, xe, _kernels, False)
        with np.errstate(invalid="ignore"):
            rr = num.reshape(widths.size, -1).sum(axis=1) / den.reshape(widths.size, -1).sum(axis=1)
        dd = dd.reshape(widths.size, -1).mean(axis=1)
        ok = np.isfinite(rr) & np.isfinite(dd)
        if ok.any():
            k0 = np.argmax(ok)
            r_thin[i], d_thin[i] = rr[k0], dd[k0]
        hit = np.nonzero(ok[:-1] & ok[1:] & (dd[:-1] <= d) & (dd[1:] > d))[0]
        if hit.size:
            j = hit[0]
            t = (d - dd[j]) / (dd[j + 1] - dd[j])
            rs[i], ws[i] = rr[j] + t * (rr[j + 1] - rr[j]), widths[j] + t * (widths[j + 1] - widths[j])
    out = []
    for i in range(sigmas.size - 1):
        a, b = rs[i] - r, rs[i + 1] - r
        if np.isfinite(a) and not np.isfinite(b) and d_thin[i + 1] > d:
            # the column ends between the rows (spacing d is the next row's blurred line):
            # close it with that row's narrowest bar
            b = r_thin[i + 1] - r
            ws[i + 1] = 0.0
        if np.isfinite(a) and np.isfinite(b) and (a == 0 or a * b < 0):
            t = a / (a - b)
            ls = math.log(sigmas[i]) + t * (math.log(sigmas[i + 1]) - math.log(sigmas[i]))
            out.append((math.exp(ls), float(ws[i] + t * (ws[i + 1] - ws[i]))))
    return out


def bar_reading(sigma: float, w: float, scales=(1.0, 2.0, 4.0), profile=None) -> tuple:
    """The noiseless ``(d, r)`` (spacing, plane px; ratio) this measurement gives on a bar of
    width ``w`` blurred by ``sigma`` (plane px), averaged over the table's sub-pixel phases."""
    prof_f = _bar_profile if profile is None else profile
    N = int(2 * math.ceil(4.0 * scales[2] + 6.0 * sigma + w) + 32)
    x = np.arange(N, dtype=float) - N // 2
    phases = (np.arange(TABLE_PHASES) + 0.5) / TABLE_PHASES
    prof = np.asarray([prof_f(x - ph, sigma, w) for ph in phases])
    num, den, d = _measure_profiles(prof, scales, N // 2 + phases - w / 2, _kernels, False)
    return float(np.mean(d)), float(np.sum(num) / np.sum(den))
