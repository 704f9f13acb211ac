"""Stages 4 and 5 of the estimator: per-level inversion, predicted precision, blending of levels.

Part of :mod:`blurlib.estimate` (see its docstring, "Scale selection"). Each level's
per-block sums (:mod:`.edges`) become a blur estimate in full-resolution pixels and a
predicted relative std; the levels are then blended in log-blur with continuous weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .lines import model as line_model  # (not `lines`: that is also a flag of _measure_levels)
from .derivatives import ALONG_EDGE, _diff_noise, _gradient_noise_aniso, _half_kernels, _kn, _Pyramid, _pyramid_depth
from .derivatives import current_workers
from .edges import _NONE_U8, LINE_RATIO, LINE_REACH, STRAIGHT_TOL, _measure_plane, _near_saturated, _plane_setup
from .models import SIGMA_MIN, _lut

__all__ = ["DEFAULT_LEVELS", "TABULATED_LEVELS", "LEVEL_CENTRE", "BLEND_OCTAVES", "BLEND_STEPS", "LEVEL_UPPER",
           "MIN_SUPPORT", "DISC_REACH", "MAX_SIGMA_PX"]

#: Default re-blur pairs (sigma_a, sigma_b) in pixels, finest first. A Gaussian edge is
#: measured by a level to about LEVEL_UPPER * sigma_a, a defocus disc only to about sigma_a
#: (its derivative is a flat-topped semicircle 4 sigma wide, which the ratio of a pair
#: cannot tell from a wider one once it outgrows the pair's kernels): the two coarse levels
#: carry the disc to about 46 px (:data:`MAX_SIGMA_PX`, docs/psf-models.md).
DEFAULT_LEVELS: tuple[tuple[float, float], ...] = (
    (2.0, 4.0), (4.0, 8.0), (8.0, 16.0), (16.0, 32.0), (32.0, 64.0)
)
#: Levels of the tabulated (non-Gaussian) models: DEFAULT_LEVELS and the half-octave pairs
#: between them. A disc's ratio at a level reaches the large-blur limit of every PSF
#: (:func:`ratio_limit`) at about 1.45 sigma_a, past which it no longer bounds the blur
#: (a Gaussian's stays above it to LEVEL_UPPER = 3 sigma_a): with octave steps the next
#: level would take over at 0.7 of its sigma_a, where a checkerboard of squares 8 sigma
#: still puts the next edge within reach of its opposite-edge check; half-octave steps
#: restore the overlap the Gaussian's octaves have (docs/psf-models.md).
TABULATED_LEVELS: tuple[tuple[float, float], ...] = tuple(
    (2.0 * 2.0 ** (k / 2.0), 4.0 * 2.0 ** (k / 2.0)) for k in range(9)
)
#: A level has full weight where the blur is this multiple of its sigma_a (px/px).
LEVEL_CENTRE = 0.5
#: Half-width (octaves) of a level's triangular blending weight.
BLEND_OCTAVES = 2.0
#: Fixed-point steps of the scale blending (see blur_map's selection stage).
BLEND_STEPS = 6
#: A level is trusted up to this multiple of its sigma_a.
LEVEL_UPPER = 3.0
#: With a tabulated PSF model, a block that one level alone measures keeps its reading only
#: where that level's predicted relative std is at most this many times ``precision`` (the
#: middle of the fade, which runs from 1 to 4 times it): with no second level to agree with, a
#: poorer reading is as likely an off-centre edge pixel on a wide edge's plateau as the block's
#: blur (UNSTABLE instead).
LONE_LEVEL_PRECISION = 2.5
#: A defocus disc is measured by a level to about this multiple of its sigma_a: there its
#: ratio reaches the large-blur limit of every PSF (:func:`ratio_limit`) and stops bounding
#: the blur (docs/psf-models.md, "Where a level stops").
DISC_REACH = 1.45
#: The estimator's largest measurable blur sigma (px) per built-in PSF model: the coarsest
#: level's sigma_a times the model's reach, LEVEL_UPPER x 32 = 96 px for the Gaussian and
#: DISC_REACH x 32 = 46.4 px for the disc (TABULATED_LEVELS). Past it a block is
#: BEYOND_RANGE (NaN). Noise and contrast move the end a little: the rendered 50 mm approach
#: reads valid disc frames to 44 px (420 mm) and none at 48 px (400 mm). The one number the
#: notebooks and figures print as "the estimator's range" (docs/theory.md, "Notation").
MAX_SIGMA_PX: dict = {"gaussian": LEVEL_UPPER * DEFAULT_LEVELS[-1][0],
                      "disc": DISC_REACH * TABULATED_LEVELS[-1][0]}
#: A block's measurement at a level covers at least this many plane pixels per side: where a
#: block is smaller on the level's pyramid plane, its sums are pooled with its neighbours'.
MIN_SUPPORT = 4.0


def _pool_radius(block: int, f: float) -> int:
    """Neighbour blocks pooled on each side so the support is >= MIN_SUPPORT plane px."""
    side = block / f  # plane px
    if side >= MIN_SUPPORT - 1e-9:
        return 0
    return int(math.ceil((MIN_SUPPORT / side - 1.0) / 2.0))


def _pool_blocks(m: dict, k: int, nby: int, nbx: int) -> dict:
    """Per-block sums of a level pooled over the (2k+1)^2 neighbouring blocks.

    A block keeps a measurement only where it holds an edge pixel of its own at that level:
    pooling lends a coarse level the edge pixels of the neighbourhood its kernels see
    anyway, but never gives a block without an edge a value.
    """
    kn = _kn()
    if k == 0:
        return m
    # direct sums, along rows then columns, in a fixed order (_kernels.pool_blocks): a block's
    # pooled value depends on its neighbours' values only (not, as prefix sums would, on every
    # block above and to the left), so a window's blocks pool exactly as in the whole map
    snum, sden, cnt, mc2 = kn.pool_blocks(
        np.ascontiguousarray(m["snum"], np.float64), np.ascontiguousarray(m["sden"], np.float64),
        np.ascontiguousarray(m["mc2"], np.float64), np.ascontiguousarray(m["cnt"], np.int64),
        int(k), int(nby), int(nbx))
    out = dict(m)
    out.update(snum=snum, sden=sden, cnt=cnt, mc2=mc2)
    return out


def _resolve_levels(sigma_a, sigma_b, presmooth, tabulated: bool = False):
    """Level pairs and scales; with neither sigma given, DEFAULT_LEVELS (the analytic
    Gaussian) or TABULATED_LEVELS (``tabulated``: a model inverted by measured tables)."""
    if sigma_a is None and sigma_b is None:
        pairs = TABULATED_LEVELS if tabulated else DEFAULT_LEVELS
    elif sigma_a is None or sigma_b is None:
        raise ValueError(
            f"give both sigma_a and sigma_b, or neither for automatic scales; "
            f"got sigma_a={sigma_a!r}, sigma_b={sigma_b!r}"
        )
    else:
        for name, v in (("sigma_a", sigma_a), ("sigma_b", sigma_b)):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise TypeError(f"{name} must be a number (px), got {v!r}")
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number of pixels, got {v!r}")
        if not sigma_b > sigma_a:
            raise ValueError(
                f"sigma_b must be larger than sigma_a, got sigma_a={sigma_a!r}, sigma_b={sigma_b!r}"
            )
        pairs = ((float(sigma_a), float(sigma_b)),)
    if presmooth is not None:
        if isinstance(presmooth, bool) or not isinstance(presmooth, (int, float, np.integer, np.floating)):
            raise TypeError(f"presmooth must be a number (px) or None, got {presmooth!r}")
        if not (math.isfinite(presmooth) and 0 <= presmooth < min(a for a, _ in pairs)):
            raise ValueError(
                f"presmooth must be >= 0 and below sigma_a, got presmooth={presmooth!r}"
            )
    scales = []
    for a, b in pairs:
        t0 = a / 2.0 if presmooth is None else float(presmooth)
        scales.append((t0, a, b))
    return pairs, scales



@dataclass(frozen=True)
class _LevelReading:
    """One level's per-block result (flat arrays over blocks).

    ``est``: blur (full-resolution px), NaN where not measured; ``eps``: predicted relative
    std (inf where unknown); ``cnt``: edge pixels used; ``below`` / ``over``: the ratio says
    the blur is below SIGMA_MIN / beyond what the level resolves.
    """

    est: np.ndarray
    eps: np.ndarray
    cnt: np.ndarray
    below: np.ndarray
    over: np.ndarray
    ratio: np.ndarray | None = None
    cos2: np.ndarray | None = None
    model: np.ndarray | None = None  #: BlockModel code of the estimate (lines/model.py)
    too_fine: np.ndarray | None = None  #: line pixels closer than any tabulated spacing
    nofit: np.ndarray | None = None  #: line pixels no model fits
    #: tabulated models: the ratio is within its noise of ratio_limit (see _nest_ranges)
    past: np.ndarray | None = None
    #: tabulated models: beyond the range of the coarsest level that measured the block
    #: (what BEYOND_RANGE reports; ``over`` also holds the finer levels past their range)
    beyond: np.ndarray | None = None


def _invert_args(pl, scl, pair, f: float, inversion: str) -> tuple:
    """The arguments of ``_kernels.invert_blocks`` after the per-block sums and
    ``min_edge_pixels``: the exact inversion's table, the approximate one's scales and the
    constants of the predicted precision (see :func:`_invert_level`)."""
    rr, ss = _lut(tuple(float(t) for t in scl))
    # predicted relative std of the estimate from the image noise: the ratio's noise
    # (neighbouring edge pixels share noise over about 2 sqrt(pi) t1 pixels) through
    # the slope of the model, then through the removal of the pyramid's blur; 'blur below
    # range' only where the edge stands well out of the noise (``strong``). One compiled pass
    # over the blocks (``_kernels.invert_blocks``), the operations of ``models.invert_ratio`` and of
    # the formulas of docs/theory.md block by block.
    t0, t1, t2 = (float(t) for t in scl)
    v_num, v_den = _diff_noise(t0, t1) * pl.ge_norm2, _diff_noise(t1, t2) * pl.ge_norm2
    sa = math.sqrt(t1 * t1 - t0 * t0) if inversion == "approx" else 0.0
    sb = math.sqrt(t2 * t2 - t0 * t0) if inversion == "approx" else 0.0
    return (inversion == "approx", rr, ss, sa, sb, t0, float(ALONG_EDGE**2), float(f * f),
            float(pl.prefilter_var), float(SIGMA_MIN), float(LEVEL_UPPER * pair[0]), float(pl.noise),
            float(v_num), float(v_den), float(max(1.0, 2.0 * math.sqrt(math.pi) * t1)),
            float(10.0 * pl.noise * math.sqrt(v_den)))


def _invert_level(m: dict, pl, scl, pair, f: float, inversion: str, min_edge_pixels: int,
                  table=None) -> _LevelReading:
    """Per-block blur (full-resolution px) and predicted relative std of one level.

    ``m`` holds the level's per-block sums (:func:`blurlib.estimate.edges._measure_plane`),
    ``pl`` the pyramid plane it was measured on, ``scl`` the plane scales (t0, t1, t2) and
    ``f = 2^depth`` the plane's decimation factor. The Gaussian inverts the ratio in closed
    form, with the edge's orientation and the pyramid's blur removed; any other model by its
    measured ``table`` (a :class:`blurlib.estimate.psf_tables.LevelTable`), which holds
    both. The predicted precision follows the same inversion.
    """
    kn = _kn()
    if inversion not in ("exact", "approx"):
        raise ValueError(f"inversion must be 'exact' or 'approx', got {inversion!r}")
    snum, sden, cnt, mc2 = m["snum"], m["sden"], m["cnt"], m["mc2"]
    ok, r, est, eps, below, over, dr, strong = kn.invert_blocks(
        np.ascontiguousarray(snum, np.float64), np.ascontiguousarray(sden, np.float64),
        np.ascontiguousarray(cnt, np.int64), np.ascontiguousarray(mc2, np.float64), int(min_edge_pixels),
        *_invert_args(pl, scl, pair, f, inversion))
    if table is not None:
        # a tabulated model: the ratio itself is inverted, per orientation (psf_tables), at
        # r and r -+ dr (one std, for eps) in one compiled pass; 'blur below range' only where
        # the edge is strong; 'past' where the ratio is within its noise of the large-blur
        # limit of every PSF (ratio_limit): a measured curve that dips below the limit (the
        # disc's does, past ~2 sigma_a) rises back to it, so such a ratio is as likely a blur
        # far beyond the level as the one the table gives (_nest_ranges)
        est, eps, below, over, past = table.invert_level(r, dr, mc2, ok, strong, ratio_limit(scl))
    else:
        past = None
    model = np.where(ok & np.isfinite(est), 1, 0).astype(np.int8)  # BlockModel.STEP / NONE
    too_fine = nofit = None
    if "lines" in m:
        # the line model (lines/model.py) where it has more edge pixels than the step model
        ln = line_model.invert_level(m["lines"], scl, f, pl, min_edge_pixels, psf=m.get("lines_psf"))
        use = np.isfinite(ln["est"]) & ((ln["cnt"] > cnt) | ~np.isfinite(est))
        est, eps, cnt = est.copy(), eps.copy(), cnt.copy()
        est[use], eps[use], cnt[use] = ln["est"][use], ln["eps"][use], ln["cnt"][use]
        model[use] = np.where(ln["kind"][use] == line_model.BAR, 2, 3)  # BlockModel.LINE / GRATING
        below, over = below.copy(), over.copy()
        below[use] = False
        over[use] = ln["est"][use] > LEVEL_UPPER * pair[0]
        too_fine, nofit = ln["too_fine"], m["lines"]["nofit"] > 0
    return _LevelReading(est=est, eps=eps, cnt=cnt, below=below, over=over, ratio=r, cos2=mc2,
                         model=model, too_fine=too_fine, nofit=nofit, past=past)


def ratio_limit(scales) -> float:
    """The ratio a level tends to as the blur grows without bound, whatever the PSF.

    An edge far wider than the level's kernels is locally a smooth profile ``E``; a
    derivative at scale ``t`` reads ``E' + E''' t^2 / 2`` there (plus the same
    discretisation term at every scale), so the ratio of differences tends to
    ``(t1^2 - t0^2) / (t2^2 - t1^2)`` (0.25 for the default ``t0, t1, t2 = a/2, a, 2a``).
    A Gaussian's ratio falls to it from above; a disc's dips below it (past about
    2 sigma_a) and rises back: a ratio at or below the limit does not say how large the
    blur is (docs/psf-models.md, "Where a level stops").

    Parameters
    ----------
    scales : (t0, t1, t2)
        The level's total scales (px, on any one plane).
    """
    t0, t1, t2 = (float(t) for t in scales)
    return (t1 * t1 - t0 * t0) / (t2 * t2 - t1 * t1)


def _blend_levels(readings, pairs, min_edge_pixels: int, precision: float, first=None):
    """Blending weights ``w`` (levels x blocks), the blended blur (px, NaN where none) and the
    misfit per block: the ``w``-weighted std of log sigma over the levels (NaN where fewer
    than two levels weigh). ``first`` (per block, default 0): the level that counts as the
    block's finest (weighs fully below its centre; the line model's finer level passes the
    first default level where it has no reading).

    A reference blur from the finest level that fits, triangular weights in log-blur around
    LEVEL_CENTRE * sigma_a, BLEND_OCTAVES wide, times the level's own-estimate weight and its
    precision quality, iterated to a fixed point (module docstring, "Scale selection").
    """
    kn = _kn()
    est = np.stack([rd.est for rd in readings]).astype(np.float64, copy=False)
    eps = np.stack([rd.eps for rd in readings]).astype(np.float64, copy=False)
    cnt = np.stack([rd.cnt for rd in readings]).astype(np.int64, copy=False)
    over = np.stack([rd.over for rd in readings]).astype(np.bool_, copy=False)
    a_arr = np.array([float(pa) for pa, _ in pairs])
    # one compiled pass over the blocks (``_kernels.blend_blocks``), level by level the steps
    # above: in-band and usable levels, quality, the reference from the finest level that
    # fits, each level's own-estimate weight, then BLEND_STEPS fixed-point steps of the
    # weights taken at the blend (a reference read from one level or its neighbour on either
    # side of a change of level then leads to the same blend, so a PSF that reads a little
    # differently at each scale makes no step in the blur curve); then the misfit
    first = np.zeros(est.shape[1], np.int64) if first is None else np.ascontiguousarray(first, np.int64)
    w, blended, misfit = kn.blend_blocks(est, eps, cnt, over, a_arr, int(min_edge_pixels), float(precision),
                                         float(LEVEL_CENTRE), float(BLEND_OCTAVES), int(BLEND_STEPS), first)
    # "levels that cannot agree": where two or more levels weigh, their misfit says how far they
    # agree; where one alone does, nothing checks it, so with a tabulated model (the disc, a
    # measured PSF) it must be precise on its own (LONE_LEVEL_PRECISION). Such a model's wide
    # edge is a ramp whose fine derivatives have a plateau: the fine levels' edge pixels land off
    # its centre, in the next block, where the coarse levels that see the centre have too few
    # pixels to read, and one fine level reads a fraction of the blur, poorly. (A Gaussian's
    # derivative peaks at the centre: its lone readings are kept, as before.)
    weighs = w > 0
    tabulated = any(getattr(rd, "past", None) is not None for rd in readings)
    lone = tabulated & (weighs.sum(axis=0) == 1) & (
        np.where(weighs, eps, 0.0).max(axis=0) > LONE_LEVEL_PRECISION * precision)
    if lone.any():
        w, blended, misfit = w.copy(), blended.copy(), misfit.copy()
        w[:, lone] = 0.0
        blended[lone] = np.nan
        misfit[lone] = np.nan
    return w, blended, misfit


def _measure_levels(prep, block, snr, min_edge_pixels, pyramid, measure, tables=None, straight=None,
                    lines=False, active=None):
    """Stages 1-4 per level: plane, edge measurement, pooling, inversion.

    ``tables`` (one per level, or None for the Gaussian's analytic inversion) map the
    level's Gaussian reading to the PSF model's sigma. Returns the per-level readings and
    the per-block flags (saturated, unstable, ambiguous edge pixels seen). ``straight``
    (default: whether there are tables) keeps only edge pixels on straight edges. ``lines``:
    False, True (the Gaussian line model) or the PSFModel whose line tables invert them.
    ``active = (r0, r1, c0, c1)``: only those blocks are wanted (a window's); each level
    measures them and the neighbours it pools them with (its own pooling radius), so the
    wanted blocks come out as in the whole map and the others are left unmeasured.
    """
    if straight is None:
        straight = tables is not None
    nblocks = prep.nby * prep.nbx
    flags = {k: np.zeros(nblocks, bool) for k in ("had_sat", "had_unstable", "had_ambiguous")}
    readings = []
    planes = _Pyramid(prep.lum, prep.sat, prep.noise)
    # the fast measurement (edges._measure_plane, or a window's partial of it) of the analytic
    # model without the line model: levels on planes of their own run in one compiled call
    base = getattr(measure, "func", measure)
    fast = (base is _measure_plane and tables is None and lines is False and not straight
            and set(getattr(measure, "keywords", {})) <= {"grid0"} and not getattr(measure, "args", ()))
    grid0 = getattr(measure, "keywords", {}).get("grid0", (0, 0))
    used = set()
    for pair, sc in zip(prep.pairs, prep.scales):
        # a level whose scales are 2^d times the base pair runs on pyramid plane d, with
        # scales divided by 2^d (the estimator is scale invariant); the plane's own blur
        # (the pyramid's anti-alias filter) is removed in the inversion
        d = _pyramid_depth(sc) if pyramid else 0
        pl = planes.get(d)
        f = 2.0**d
        scl = tuple(t / f for t in sc)
        # a tabulated (non-Gaussian) model holds on straight edges only: see edges._straight
        k_pool = _pool_radius(block, f)
        kw = {}
        if active is not None:
            r0, r1, c0, c1 = active
            kw["active"] = (max(0, r0 - k_pool), min(prep.nby, r1 + k_pool),
                            max(0, c0 - k_pool), min(prep.nbx, c1 + k_pool))
        if fast and d not in used and float(scl[1]) != float(ALONG_EDGE):
            # the analytic model on a plane no other level filtered: the whole level in one
            # compiled call (_kernels.gaussian_level), the same kernels as below on the same values
            used.add(d)
            readings.append(_gaussian_level(pl, scl, d, pair, f, block, prep, snr, min_edge_pixels, grid0,
                                            kw.get("active"), k_pool, flags))
            continue
        used.add(d)
        m = measure(pl, scl, d, block, prep.nby, prep.nbx, snr, prep.contrast, straight=straight,
                    lines_model=lines is not False, **kw)  # the line model (lines/model.py) is opt-in: measured only then
        if "line_pixels" in m:
            m["lines"] = line_model.measure_plane_lines(pl, scl, m.pop("line_pixels"))
        for k in flags:
            flags[k] |= m[k]
        m = _pool_blocks(m, k_pool, prep.nby, prep.nbx)
        if "lines" in m:
            m["lines"] = line_model.pool_sums(m["lines"], k_pool, prep.nby, prep.nbx)
            m["lines_psf"] = lines if not isinstance(lines, bool) else None  # the PSF model
        table = None if tables is None else tables[len(readings)]
        readings.append(_invert_level(m, pl, scl, pair, f, prep.inversion, min_edge_pixels, table))
    if tables is not None:
        readings = _nest_ranges(readings, min_edge_pixels)
    return readings, flags


#: The arguments of ``_kernels.gaussian_level`` that depend only on the geometry and the
#: settings (plane shape, scales, block grid, window), per level: a monitor or a video calls
#: the estimator on frames of one shape with one window, so each level's set-up is made once
#: and only the frame's own values (its plane, noise, grey-level span, clipped pixels) are
#: filled in per call (:func:`_gaussian_level`).
_LEVEL_PLANS: dict = {}
# slots of the per-call values in a plan's argument list
_A_LUM, _A_NEAR, _A_THR, _A_SLACK, _A_NOISE, _A_STRONG = 0, 6, 7, 25, 39, 43


def _level_plan(pl, scl, d, pair, f, block, prep, snr, min_edge_pixels, grid0, active, k_pool):
    """The argument list of ``_kernels.gaussian_level`` for this level, with the frame's own
    values at the ``_A_*`` slots, and the constants the per-call values are made from, cached
    by everything the rest depends on."""
    key = (pl.lum.shape, tuple(scl), d, tuple(pair), f, block, prep.nby, prep.nbx, tuple(grid0),
           None if active is None else tuple(active), k_pool, min_edge_pixels, prep.inversion, pl.prefilter_var)
    plan = _LEVEL_PLANS.get(key)
    if plan is not None:
        return plan
    # _plane_setup and _invert_args with a unit noise and span, no clipped pixels: what does
    # not depend on them is kept; thr, slack, the noise and strong_thr are remade per call
    # by the same expressions (edges._plane_setup, _invert_args) from the frame's values
    st = _plane_setup(pl, scl, d, block, prep.nby, prep.nbx, snr, 1.0, False, False, grid0, active, no_sat=True)
    _f, H, W, gr0, gc0, _thr, rect, yin, xin, reach, sreach, wide, k0, k2, _near, _slack = st
    gs = _half_kernels(float(ALONG_EDGE))[0]
    ka, kb = _half_kernels(float(ALONG_EDGE))[1], _half_kernels(float(scl[1]))[1]
    ey0, ey1, ex0, ex1 = rect
    args = [None, gs, ka, kb, k0, k2, None, None, int(ey0), int(ey1), int(ex0), int(ex1), int(yin),
            int(xin), int(_f), int(block), gr0, gc0, int(prep.nby), int(prep.nbx), int(reach),
            np.float32(LINE_RATIO), int(wide), float(sreach), float(STRAIGHT_TOL), None, int(k_pool),
            int(min_edge_pixels), *_invert_args(pl, scl, pair, f, prep.inversion)]
    t1 = float(scl[1])
    gn = _gradient_noise_aniso(t1)
    _t0, _t1, t2 = (float(t) for t in scl)
    plan = (args, gn, max(t1 * f, 1.0), math.sqrt(_diff_noise(_t1, t2) * pl.ge_norm2), t2)
    if len(_LEVEL_PLANS) > 256:  # many shapes or windows: start over rather than grow
        _LEVEL_PLANS.clear()
    _LEVEL_PLANS[key] = plan
    return plan


def _run_level_plan(plan, pl, contrast, snr):
    """``_kernels.gaussian_level`` with a plan's arguments (:func:`_level_plan`) and the frame's
    own values: its plane ``pl`` (plane, noise, clipped pixels) and grey-level span."""
    args, gn, tf, sq_den, t2 = plan
    args = list(args)
    noise = pl.noise
    # the expressions of edges._plane_setup and _invert_args, in their order of operations
    args[_A_LUM] = pl.lum
    args[_A_NEAR] = _NONE_U8 if pl.sat is None else _near_saturated(pl, t2)
    args[_A_THR] = np.float32(max(snr * noise * gn, 1e-4 * contrast / tf))
    args[_A_SLACK] = float(3.0 * math.sqrt(2.0) * noise * gn)
    args[_A_NOISE] = float(noise)
    args[_A_STRONG] = float(10.0 * noise * sq_den)
    return _kn().run_level(args, current_workers())  # workers > 1: the plane's rows in bands, same bits


def _gaussian_level(pl, scl, d, pair, f, block, prep, snr, min_edge_pixels, grid0, active, k_pool, flags):
    """One level of the analytic model in one compiled call (``_kernels.gaussian_level``):
    :func:`.edges._measure_plane`, :func:`_pool_blocks` and :func:`_invert_level` without the
    Python between them, bit for bit their result; ORs the level's flags into ``flags``. The
    arguments that depend only on the geometry come from :func:`_level_plan`."""
    plan = _level_plan(pl, scl, d, pair, f, block, prep, snr, min_edge_pixels, grid0, active, k_pool)
    had_sat, had_unstable, had_ambiguous, cnt, mc2, ok, r, est, eps, below, over = _run_level_plan(
        plan, pl, prep.contrast, snr)
    flags["had_sat"] |= had_sat
    flags["had_unstable"] |= had_unstable
    flags["had_ambiguous"] |= had_ambiguous
    model = np.where(ok & np.isfinite(est), 1, 0).astype(np.int8)  # BlockModel.STEP / NONE
    return _LevelReading(est=est, eps=eps, cnt=cnt, below=below, over=over, ratio=r, cos2=mc2, model=model)


def _nest_ranges(readings, min_edge_pixels: int):
    """``over`` of tabulated levels: past the fold, and nested.

    A disc's ratio at a level falls to a minimum below :func:`ratio_limit` (at about
    2.2 sigma_a) and rises back to it for larger blur: a ratio within its noise of the
    limit (``past``) has two readings, the table's and one far beyond the level, and the
    level cannot tell which, so it is beyond the level's range (a coarser level, which
    reads that blur on its falling branch, measures it). And the ranges nest: a block
    beyond the range of a coarser level that measured it is beyond every finer one too,
    whatever their ratios say (docs/psf-models.md, "Where a level stops").
    """
    out = list(readings)
    coarser_over = np.zeros_like(readings[-1].over)
    coarser_has = np.zeros_like(coarser_over)
    for j in range(len(readings) - 1, -1, -1):
        rd = readings[j]
        has = (rd.cnt >= min_edge_pixels) & np.isfinite(rd.ratio)
        over = rd.over | coarser_over
        if rd.past is not None:
            over |= rd.past
        over &= has
        # BEYOND_RANGE (BlockStatus: larger than the coarsest level can measure) only where
        # the coarsest level measured the block and says so: a block that only finer levels
        # saw, past their range, is not shown to be beyond the estimator's (UNSTABLE)
        beyond = over if j == len(readings) - 1 else np.zeros_like(over)
        out[j] = replace(rd, over=over, beyond=beyond)
        coarser_over |= over
    return out
