"""Stage 2 of the estimator: edge pixels, the opposite-edge check and the per-block sums.

Part of :mod:`blurlib.estimate` (see its docstring for the method). :func:`_measure_plane`
measures one level on one pyramid plane with the compiled kernel
:func:`._kernels.measure_plane`; the opposite-edge check is its ``_opposite_edge`` (with
LINE_REACH and LINE_RATIO from here), the straightness check its ``_straight_at``, whose
NumPy form is :func:`_straight` (used by the reference); :mod:`blurlib.estimate._reference` does the
same steps one pixel at a time.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np

from .derivatives import ALONG_EDGE, _expand, _gradient_noise_aniso, _half_kernels, _kn, _Plane, current_workers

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

    (The NumPy form of the fast path's ``_kernels._straight_at``, which makes the same float64
    operations per pixel; the reference implementation uses this one.)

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


def _ceil_div(a: int, b: int) -> int:
    return -((-a) // b)


def _near_saturated(pl: _Plane, t2: float) -> np.ndarray:
    """Pixels within the coarse scale's reach (``ceil(2 t2)`` plane px) of a clipped one."""
    rad = int(math.ceil(2.0 * t2))
    return cv2.dilate(pl.sat, cv2.getStructuringElement(cv2.MORPH_RECT, (2 * rad + 1, 2 * rad + 1)))


def _plane_setup(pl: _Plane, scl, d, block, nby, nbx, snr, contrast, straight, lines_model, grid0, active,
                 no_sat=False):
    """What :func:`_measure_plane` (and the one-call level, ``_kernels.gaussian_level``) pass
    the measurement besides the planes: ``(f, H, W, gr0, gc0, thr, rect, yin, xin, reach,
    sreach, wide, k0, k2, near, slack)`` (see :func:`._kernels.measure_plane`; ``rect`` the
    candidates' rectangle, ``wide`` the margin the middle scale is needed beyond it;
    ``no_sat``: leave ``near`` empty whatever the plane's clipped pixels)."""
    f = 2**d
    t0, t1, t2 = scl
    H, W = pl.lum.shape
    gr0, gc0 = (int(v) for v in grid0)
    if lines_model and (gr0, gc0) != (0, 0):
        raise ValueError("the line model measures whole planes (grid0=(0, 0))")
    thr = max(snr * pl.noise * _gradient_noise_aniso(t1), 1e-4 * contrast / max(t1 * f, 1.0))
    margin = int(math.ceil(2.0 * t2)) + 1  # mirrored borders distort the coarse scale
    reach = int(math.ceil(LINE_REACH * t2))
    # the rectangle of candidate edge pixels: inside the margin; measured if inside the grid's
    # blocks (edge pixels beyond them are only marked, for the line model)
    yin, xin = _ceil_div((gr0 + nby) * block, f), _ceil_div((gc0 + nbx) * block, f)
    ey0, ey1 = max(margin, 1), min(H - margin, H - 1)
    ex0, ex1 = max(margin, 1), min(W - margin, W - 1)
    if not lines_model:
        ey0, ey1 = max(ey0, _ceil_div(gr0 * block, f)), min(ey1, yin)
        ex0, ex1 = max(ex0, _ceil_div(gc0 * block, f)), min(ex1, xin)
        if active is not None:
            ar0, ar1, ac0, ac1 = (int(v) for v in active)
            ey0, ey1 = max(ey0, _ceil_div((gr0 + ar0) * block, f)), min(ey1, _ceil_div((gr0 + ar1) * block, f))
            ex0, ex1 = max(ex0, _ceil_div((gc0 + ac0) * block, f)), min(ex1, _ceil_div((gc0 + ac1) * block, f))
    if ey1 <= ey0 or ex1 <= ex0:  # no pixel can be an edge pixel here
        ey0 = ey1 = ex0 = ex1 = 0
    rect = (ey0, ey1, ex0, ex1)
    sreach = STRAIGHT_REACH * t1
    wide = max(reach, int(math.ceil(sreach)) + 1 if straight else 0) + 1
    k0, k2 = _half_kernels(t0)[1], _half_kernels(t2)[1]
    if float(t0) == float(ALONG_EDGE):
        k0 = _NONE_F32  # the kernel reads the isotropic gradient's planes (the same values)
    near = _NONE_U8
    if pl.sat is not None and not no_sat:
        near = _near_saturated(pl, t2)
    slack = 3.0 * math.sqrt(2.0) * pl.noise * _gradient_noise_aniso(t1)
    return f, H, W, gr0, gc0, thr, rect, yin, xin, reach, sreach, wide, k0, k2, near, slack


def _measure_plane(pl: _Plane, scl, d, block, nby, nbx, snr, contrast, straight: bool = False,
                   lines_model: bool = False, grid0=(0, 0), active=None) -> dict:
    """Edge pixels of one level on one plane and their per-block sums.

    The steps of the module docstring of :mod:`blurlib.estimate` (2-4), fused in one compiled
    pass over the plane (:func:`._kernels.measure_plane`): only the middle-scale derivative is
    filtered over the plane (the non-maximum suppression and the opposite-edge search need
    it), the fine and coarse ones are read at the edge pixels. ``straight`` keeps only edge
    pixels on straight, unbroken edges (:func:`_straight`): a PSF model other than the
    Gaussian is tabulated on straight edges only. ``grid0 = (row, col)``: the ``nby x nbx``
    blocks measured are those of the image's block grid from that block on (a window of
    :func:`blurlib.mean_blur`); each plane is filtered only where they need it. ``active =
    (r0, r1, c0, c1)`` (blocks of that grid, the step model only): only edge pixels in those
    blocks are measured (the others' sums stay 0), and the plane is filtered only for them.
    """
    kn = _kn()
    nblocks = nby * nbx
    st = _plane_setup(pl, scl, d, block, nby, nbx, snr, contrast, straight, lines_model, grid0, active)
    f, H, W, gr0, gc0, thr, rect, yin, xin, reach, sreach, wide, k0, k2, near, slack = st
    ey0, ey1, ex0, ex1 = rect
    t1 = scl[1]
    # the isotropic gradient (the dominant axis) and the middle scale, in one pass
    (gxi, gyi), (g1x, g1y) = pl.derivatives(ALONG_EDGE, t1, _expand(rect, wide, (H, W)))
    sx, sy = pl.smoothed(_expand(rect, 1 + max(k0.size, k2.size), (H, W)))
    edge, amb_idx, amb_bid = _NONE_BOOL, _NONE_I64, _NONE_I64
    if lines_model:
        edge = np.zeros((H, W), bool)
        amb_idx = np.empty(max(1, (ey1 - ey0) * (ex1 - ex0)), np.int64)
        amb_bid = np.empty_like(amb_idx)
    planes = (sx, sy, gxi, gyi, g1x, g1y)
    rect6 = (int(ey0), int(ey1), int(ex0), int(ex1), int(yin), int(xin))
    grid = (int(f), int(block), gr0, gc0, int(nby), int(nbx))
    checks = (np.float32(thr), reach, np.float32(LINE_RATIO), bool(straight), float(sreach), float(STRAIGHT_TOL),
              float(slack))
    snum, sden, sw, cnt, had_sat, had_unstable, had_ambiguous, n_amb = kn.run_measure_plane(
        planes, k0, k2, near, rect6, grid, checks, (edge, amb_idx, amb_bid), current_workers())
    mc2 = np.ones_like(sw)
    np.divide(sw, sden, out=mc2, where=sden > 0)  # sw / sden where sden > 0, else 1
    out = {"snum": snum, "sden": sden, "cnt": cnt, "mc2": mc2,
           "had_sat": had_sat, "had_unstable": had_unstable, "had_ambiguous": had_ambiguous}
    if lines_model:  # opt-in (blur_map(lines=True)): what the line model (lines/model.py) measures,
        # the ambiguous edge pixels; the caller (scales._measure_levels) hands them to it
        ys, xs = np.divmod(amb_idx[:n_amb], W)
        sx1, sy1 = pl.signed(t1)
        ax1, ay1 = pl.grad(t1)
        h = pl.horiz[ys, xs]
        v0 = np.where(h, sx1[ys, xs], sy1[ys, xs])
        out["line_pixels"] = LinePixels(edge=edge, ys=ys, xs=xs, horiz=h, v0=v0, block_id=amb_bid[:n_amb],
                                        nblocks=nblocks, reach=reach, sx1=sx1, sy1=sy1, ax1=ax1, ay1=ay1)
    return out


class LinePixels(NamedTuple):
    """The ambiguous edge pixels of one plane that the line model measures, with the planes
    it reads them on (:func:`_measure_plane` hands them over as ``line_pixels`` to
    :func:`blurlib.estimate.lines.model.measure_plane_lines`). Positions and distances are in
    plane px.

    Attributes
    ----------
    edge : numpy.ndarray
        ``(H, W)`` bool: the plane's edge pixels (middle-scale maxima above the threshold).
    ys, xs : numpy.ndarray
        Rows and columns of the ambiguous edge pixels.
    horiz : numpy.ndarray
        Bool per pixel: its profile runs along x (else along y).
    v0 : numpy.ndarray
        Its signed middle-scale derivative along that axis (luminance per plane px).
    block_id : numpy.ndarray
        Its block (flat index over the grid).
    nblocks : int
        Blocks in the grid.
    reach : int
        How far (plane px) the ambiguity test looked for an opposite-signed neighbour.
    sx1, sy1 : numpy.ndarray
        ``(H, W)`` signed middle-scale derivatives along x and y.
    ax1, ay1 : numpy.ndarray
        ``(H, W)`` middle-scale gradient planes the sub-pixel edge offsets are read from.
    """

    edge: np.ndarray
    ys: np.ndarray
    xs: np.ndarray
    horiz: np.ndarray
    v0: np.ndarray
    block_id: np.ndarray
    nblocks: int
    reach: int
    sx1: np.ndarray
    sy1: np.ndarray
    ax1: np.ndarray
    ay1: np.ndarray



_NONE_U8 = np.zeros((0, 0), np.uint8)
_NONE_BOOL = np.zeros((0, 0), bool)
_NONE_I64 = np.zeros(0, np.int64)
_NONE_F32 = np.zeros(0, np.float32)
