"""Stage 2 of the estimator: edge pixels, the opposite-edge check and the per-block sums.

Part of :mod:`blurlib.estimate` (see its docstring for the method). :func:`_measure_plane`
is the fast, array-based measurement of one level on one pyramid plane;
:mod:`blurlib._reference` does the same steps one pixel at a time.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from . import lines
from .derivatives import _edge_offset, _gradient_noise_aniso, _peak, _Plane

__all__ = ["LINE_REACH", "LINE_RATIO", "STRAIGHT_REACH", "STRAIGHT_TOL"]

#: An opposite-signed edge nearer than LINE_REACH * sigma_b (px) makes an edge pixel
#: ambiguous at that level; at 2.5 sigma_b it would still lower the coarse gradient by ~4 %.
LINE_REACH = 2.5
#: ... when its derivative is at least this fraction of the edge's own (weaker ones bias little).
LINE_RATIO = 0.3
#: Non-Gaussian models: an edge pixel needs its edge straight for STRAIGHT_REACH * sigma_a
#: (px) each way along it (a corner's blur reaches further than that only when the PSF is
#: wider than the level's kernels) ...
STRAIGHT_REACH = 0.75
#: ... i.e. the coarse derivative across it within this fraction of its own value there.
STRAIGHT_TOL = 0.06


def _straight(pl: _Plane, t1: float, t2: float, ys, xs, h) -> np.ndarray:
    """Edge pixels whose edge runs straight and unbroken for STRAIGHT_REACH * t1 each way.

    The middle derivative across the axis (scale t1) is read, by bilinear interpolation, at
    the two points STRAIGHT_REACH * t1 plane px away along the edge's tangent (from the
    isotropic gradient); on a straight edge it is the same there as at the pixel, whatever
    the PSF. Near a corner, a junction or the end of an edge, within about the PSF's radius,
    it changes by more than STRAIGHT_TOL (plus three noise std of the difference).
    """
    if ys.size == 0:
        return np.ones(0, bool)
    gx2, gy2 = pl.signed(t1)
    H, W = pl.lum.shape
    gx, gy = pl._gxi[ys, xs].astype(float), pl._gyi[ys, xs].astype(float)
    norm = np.maximum(np.hypot(gx, gy), 1e-30)
    tx, ty = -gy / norm, gx / norm
    R = STRAIGHT_REACH * t1
    # the image noise in a difference of two derivative samples (3 sigma)
    slack = 3.0 * math.sqrt(2.0) * pl.noise * _gradient_noise_aniso(t1)
    v0 = np.where(h, gx2[ys, xs], gy2[ys, xs]).astype(float)
    ok = np.ones(ys.size, bool)
    for sgn in (-1.0, 1.0):
        yy = np.clip(ys + sgn * R * ty, 0.0, H - 1.0)
        xx = np.clip(xs + sgn * R * tx, 0.0, W - 1.0)
        y0 = np.minimum(np.floor(yy).astype(int), H - 2)
        x0 = np.minimum(np.floor(xx).astype(int), W - 2)
        fy, fx = yy - y0, xx - x0
        vals = []
        for g in (gx2, gy2):
            vals.append((g[y0, x0] * (1 - fx) + g[y0, x0 + 1] * fx) * (1 - fy)
                        + (g[y0 + 1, x0] * (1 - fx) + g[y0 + 1, x0 + 1] * fx) * fy)
        v = np.where(h, vals[0], vals[1])
        ok &= np.abs(v - v0) <= STRAIGHT_TOL * np.abs(v0) + slack
    return ok


def _measure_plane(pl: _Plane, scl, d, block, nby, nbx, snr, contrast, straight: bool = False,
                   lines_model: bool = False, line_reach: float = LINE_REACH) -> dict:
    """Edge pixels of one level on one plane and their per-block sums.

    ``straight`` keeps only edge pixels on straight, unbroken edges (:func:`_straight`): a
    PSF model other than the Gaussian is tabulated on straight edges only. ``line_reach``
    (multiple of t2) is the reach of the opposite-edge check (default LINE_REACH; the
    tabulated models pass :func:`blurlib.estimate.scales.opposite_reach`).
    """
    nblocks = nby * nbx
    f = 2**d
    t0, t1, t2 = scl
    H, W = pl.lum.shape
    ax1, ay1 = pl.grad(t1)
    horiz = pl.horiz
    thr = max(snr * pl.noise * _gradient_noise_aniso(t1), 1e-4 * contrast / max(t1 * f, 1.0))
    cx, cy = ax1[1:-1, 1:-1], ay1[1:-1, 1:-1]
    hz = horiz[1:-1, 1:-1]
    max_x = (cx >= ax1[1:-1, :-2]) & (cx > ax1[1:-1, 2:]) & (cx > thr)
    max_y = (cy >= ay1[:-2, 1:-1]) & (cy > ay1[2:, 1:-1]) & (cy > thr)
    edge = np.zeros((H, W), bool)
    edge[1:-1, 1:-1] = np.where(hz, max_x, max_y)
    margin = int(math.ceil(2.0 * t2)) + 1  # mirrored borders distort the coarse scale
    edge[:margin] = False
    edge[-margin:] = False
    edge[:, :margin] = False
    edge[:, -margin:] = False
    ys, xs = np.nonzero(edge)
    fy, fx = ys * f, xs * f  # full-resolution position of the plane pixel
    inside = (fy < nby * block) & (fx < nbx * block)
    ys, xs = ys[inside], xs[inside]
    bid_all = (fy[inside] // block) * nbx + (fx[inside] // block)
    had_sat = np.zeros(nblocks, bool)
    if pl.sat is not None:
        rad = int(math.ceil(2.0 * t2))
        near = cv2.dilate(pl.sat, cv2.getStructuringElement(cv2.MORPH_RECT, (2 * rad + 1, 2 * rad + 1)))
        bad = near[ys, xs].astype(bool)
        had_sat = np.bincount(bid_all[bad], minlength=nblocks) > 0
        ys, xs, bid_all = ys[~bad], xs[~bad], bid_all[~bad]
    h = horiz[ys, xs]
    # The step-edge model needs the edge alone within reach of the coarsest scale: an
    # opposite-signed edge (the other side of a thin line, fine texture) nearer than
    # LINE_REACH * t2 along the profile lowers the coarse gradient more than the fine
    # one and reads as a large blur. Such pixels are not used at this level.
    sx1, sy1 = pl.signed(t1)
    reach = int(math.ceil(line_reach * t2))
    v0 = np.where(h, sx1[ys, xs], sy1[ys, xs])
    # the most opposite derivative within +-reach along each axis: a running maximum (grey
    # dilation) for negative edges, a running minimum (erosion) for positive ones
    opp = np.zeros(ys.size, np.float32)
    for axis_is_x, g in ((True, sx1), (False, sy1)):
        sel = h if axis_is_x else ~h
        if not sel.any():
            continue
        kern = np.ones((1, 2 * reach + 1) if axis_is_x else (2 * reach + 1, 1), np.uint8)
        yy, xx = ys[sel], xs[sel]
        pos = v0[sel] > 0
        vals = np.empty(yy.size, np.float32)
        if pos.any():
            run_min = cv2.erode(g, kern, borderType=cv2.BORDER_REPLICATE)
            vals[pos] = -run_min[yy[pos], xx[pos]]
        if (~pos).any():
            run_max = cv2.dilate(g, kern, borderType=cv2.BORDER_REPLICATE)
            vals[~pos] = run_max[yy[~pos], xx[~pos]]
        opp[sel] = vals
    lonely = opp < LINE_RATIO * np.abs(v0)
    had_ambiguous = np.bincount(bid_all[~lonely], minlength=nblocks) > 0
    line_sums = None
    if lines_model:  # opt-in (blur_map(lines=True)): the line model (lines.py) measures these
        nl = ~lonely
        line_sums = lines.measure_plane_lines(pl, scl, edge, ys[nl], xs[nl], h[nl], v0[nl], bid_all[nl],
                                              nblocks, reach, sx1, sy1, ax1, ay1)
    ys, xs, bid_all, h = ys[lonely], xs[lonely], bid_all[lonely], h[lonely]
    if straight:
        st = _straight(pl, t1, t2, ys, xs, h)
        had_ambiguous |= np.bincount(bid_all[~st], minlength=nblocks) > 0
        ys, xs, bid_all, h = ys[st], xs[st], bid_all[st], h[st]
    ones, zeros = np.ones_like(h), np.zeros_like(h)
    delta = np.where(h, _edge_offset(ax1, ys, xs, ones), _edge_offset(ay1, ys, xs, zeros))
    p = []
    for t in (t0, t1, t2):
        gx, gy = pl.signed(t)
        p.append(np.where(h, _peak(gx, ys, xs, ones, delta), _peak(gy, ys, xs, zeros, delta)))
    num = p[0] - p[1]
    den = p[1] - p[2]
    mono = (num > 0) & (den > 0)
    had_unstable = np.bincount(bid_all[~mono], minlength=nblocks) > 0
    b = bid_all[mono]
    c2 = pl.cos2(ys[mono], xs[mono])
    c2 = np.where(h[mono], c2, 1.0 - c2)  # cos^2 of the angle to the profile's axis
    snum = np.bincount(b, weights=num[mono], minlength=nblocks)
    sden = np.bincount(b, weights=den[mono], minlength=nblocks)
    sw = np.bincount(b, weights=den[mono] * c2, minlength=nblocks)
    with np.errstate(invalid="ignore", divide="ignore"):
        mc2 = np.where(sden > 0, sw / sden, 1.0)
    out = {"snum": snum, "sden": sden, "cnt": np.bincount(b, minlength=nblocks), "mc2": mc2,
           "had_sat": had_sat, "had_unstable": had_unstable, "had_ambiguous": had_ambiguous}
    if line_sums is not None:
        out["lines"] = line_sums
    return out
