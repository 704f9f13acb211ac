"""A plain, loop-by-loop reference of the estimator's edge measurement, for testing.

:func:`blurlib.estimate.blur_map` measures the edge pixels of a pyramid plane in one compiled
pass (:func:`blurlib.estimate._kernels.measure_plane`): a branch-free non-maximum suppression
over each row, then, at the maxima only, the saturation and opposite-edge checks (a scan of
+-reach along the axis), the straightness check, the sub-pixel offset, the fine and coarse
derivatives evaluated at the edge pixel and its two neighbours (not filtered over the plane)
and the per-block sums. This module does the same steps one pixel at a time in Python, in
the order the module docstring of :mod:`blurlib.estimate` describes them (stages in
:mod:`blurlib.estimate.edges`), reading every scale from whole filtered planes
(``_Plane.signed``, the same filters), so that a test can check the fast path against it.
It shares only the filtered planes, the straightness check (:func:`~blurlib.estimate.edges._straight`,
the NumPy form of the kernel's) and the inversion and scale-selection stage, and is far too
slow for anything but small test images.
"""

from __future__ import annotations

import math

import numpy as np

from .frame import prepare_frame
from .pipeline import _blur_map_impl
from .settings import settings_of
from .derivatives import _gradient_noise_aniso
from .lines import model as lines
from .edges import LINE_RATIO, LINE_REACH, LinePixels, _straight

__all__ = ["reference_blur_map"]


def _log_peak(values3, delta):
    """Log-quadratic interpolation of |g| at offset delta through samples at -1, 0, +1."""
    lm, l0, lp = (math.log(max(abs(float(v)), 1e-12)) for v in values3)
    return math.exp(l0 + 0.5 * delta * (lp - lm) + 0.5 * delta * delta * (lp - 2.0 * l0 + lm))


def _offset(values3):
    lm, l0, lp = (math.log(max(abs(float(v)), 1e-12)) for v in values3)
    curv = lm - 2.0 * l0 + lp
    if not curv < -1e-9:
        return 0.0
    return min(0.5, max(-0.5, (lm - lp) / (2.0 * curv)))


def _measure_plane_reference(pl, scl, d, block, nby, nbx, snr, contrast, straight=False,
                             lines_model=False) -> dict:
    nblocks = nby * nbx
    f = 2**d
    t0, t1, t2 = scl
    H, W = pl.lum.shape
    gx1, gy1 = pl.signed(t1)
    thr = max(snr * pl.noise * _gradient_noise_aniso(t1), 1e-4 * contrast / max(t1 * f, 1.0))
    margin = int(math.ceil(2.0 * t2)) + 1
    reach = int(math.ceil(LINE_REACH * t2))
    sat_near = None
    if pl.sat is not None:
        rad = int(math.ceil(2.0 * t2))
    out = {k: np.zeros(nblocks) for k in ("snum", "sden", "sw")}
    cnt = np.zeros(nblocks, np.int64)
    had = {k: np.zeros(nblocks, bool) for k in ("had_sat", "had_unstable", "had_ambiguous")}
    edge = np.zeros((H, W), bool)
    amb = []  # (y, x, horiz, v0, block) of the pixels the line model measures
    for y in range(max(1, margin), min(H - 1, H - margin)):
        for x in range(max(1, margin), min(W - 1, W - margin)):
            horiz = bool(pl.horiz[y, x])
            g = gx1 if horiz else gy1
            dy, dx = (0, 1) if horiz else (1, 0)
            c, lft, rgt = abs(g[y, x]), abs(g[y - dy, x - dx]), abs(g[y + dy, x + dx])
            if not (c >= lft and c > rgt and c > thr):
                continue
            edge[y, x] = True
            fy, fx = y * f, x * f
            if fy >= nby * block or fx >= nbx * block:
                continue
            bid = (fy // block) * nbx + fx // block
            if pl.sat is not None:
                win = pl.sat[max(0, y - rad): y + rad + 1, max(0, x - rad): x + rad + 1]
                if win.any():
                    had["had_sat"][bid] = True
                    continue
            # opposite-signed edge within reach along the profile (replicated border)
            v0 = float(g[y, x])
            lonely = True
            for k in range(-reach, reach + 1):
                yy = min(H - 1, max(0, y + k * dy))
                xx = min(W - 1, max(0, x + k * dx))
                vk = float(g[yy, xx])
                if vk * v0 < 0 and abs(vk) >= LINE_RATIO * abs(v0):
                    lonely = False
                    break
            if not lonely:
                had["had_ambiguous"][bid] = True
                amb.append((y, x, horiz, v0, bid))
                continue
            # (the straightness check of a tabulated model is the fast path's own helper)
            if straight and not _straight(pl, t1, t2, np.array([y]), np.array([x]), np.array([horiz]))[0]:
                had["had_ambiguous"][bid] = True
                continue
            delta = _offset([g[y - dy, x - dx], g[y, x], g[y + dy, x + dx]])
            p = []
            for t in (t0, t1, t2):
                gt = pl.signed(t)[0 if horiz else 1]
                p.append(_log_peak([gt[y - dy, x - dx], gt[y, x], gt[y + dy, x + dx]], delta))
            num, den = p[0] - p[1], p[1] - p[2]
            if not (num > 0 and den > 0):
                had["had_unstable"][bid] = True
                continue
            gxa, gya = float(pl._gxi[y, x]), float(pl._gyi[y, x])
            c2 = gxa * gxa / max(gxa * gxa + gya * gya, 1e-30)
            if not horiz:
                c2 = 1.0 - c2
            out["snum"][bid] += num
            out["sden"][bid] += den
            out["sw"][bid] += den * c2
            cnt[bid] += 1
    mc2 = np.where(out["sden"] > 0, out["sw"] / np.where(out["sden"] > 0, out["sden"], 1.0), 1.0)
    # the line model's measurement is the fast path's own (estimate.lines.model): the reference
    # checks the step path and which pixels reach the line model
    res = {"snum": out["snum"], "sden": out["sden"], "cnt": cnt, "mc2": mc2, **had}
    if lines_model:
        a = np.array(amb, dtype=float).reshape(-1, 5)
        ax1, ay1 = pl.grad(t1)
        res["lines"] = lines.measure_plane_lines(pl, scl, LinePixels(
            edge=edge, ys=a[:, 0].astype(np.intp), xs=a[:, 1].astype(np.intp), horiz=a[:, 2].astype(bool),
            v0=a[:, 3].astype(np.float32), block_id=a[:, 4].astype(np.intp), nblocks=nblocks, reach=reach,
            sx1=gx1, sy1=gy1, ax1=ax1, ay1=ay1))
    return res


def reference_blur_map(image, settings=None, **kwargs):
    """:func:`blurlib.estimate.blur_map` (its settings, as an object or by name) with the
    loop-by-loop edge measurement."""
    return _blur_map_impl(prepare_frame(image), settings_of(kwargs, "reference_blur_map", settings),
                          _measure_plane_reference)
