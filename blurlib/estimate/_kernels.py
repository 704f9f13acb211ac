"""Compiled kernels of the estimator's fast path (numba): filters, the per-plane edge measurement.

Part of :mod:`blurlib.estimate` (see its docstring for the method, and docs/realtime.md, "How the
fast path works"). Five families, each a plain loop that numba compiles once per machine (the
compiled code is cached beside this file, in ``__pycache__``; ``make env`` warms the cache with
``blurlib dev warm``, so no test or notebook pays the compilation):

* **Filters** over a rectangle of a pyramid plane (:func:`smooth_y`, :func:`smooth_x`,
  :func:`deriv_x`, :func:`deriv_y`, and :func:`deriv_x_at`, :func:`deriv_y_at` at one pixel).
  A level's derivative is separable: the ALONG_EDGE Gaussian along the edge, the same at every
  scale, then a 1-D Gaussian derivative across. The along-edge smoothing is therefore done once
  per plane (``S_y``: along y, for the derivatives in x; ``S_x``: along x, for those in y) and
  each derivative is one 1-D pass across. Borders are OpenCV's ``BORDER_REFLECT``
  (``fedcba|abcdefgh|hgfedcb``). The derivative at one pixel (:func:`deriv_x_at`) performs
  exactly the operations of the whole-plane pass at that pixel, in the same order and in
  float32, so it is bit for bit the value the plane would hold: the coarse derivative is read
  only where the measurement needs it.
* **The per-plane measurement** (:func:`measure_plane`): the steps of
  :func:`blurlib.estimate.edges._measure_plane` fused into one pass over the plane's pixels,
  touching only edge pixels beyond the non-maximum suppression. :func:`gaussian_level` is one level in one call (:func:`level_sums` then
  :func:`level_finish`); :func:`run_level` and :func:`run_measure_plane` split a plane's rows
  into bands on threads (``workers``), each block in one band: the same sums, bit for bit.
* **The exact median** of the noise estimate (:func:`noise_median`).
* **The block pooling** (:func:`box_sums`), the one every model's per-block sums take.
* **The per-block stages** (:func:`pool_blocks`, :func:`invert_blocks`, :func:`blend_blocks`,
  :func:`classify_blocks`, and a tabulated model's :func:`invert_table_level`): the pooling of
  a coarse level's sums, a level's inversion and predicted precision, the blending of the
  levels with the misfit and the blocks' status, block by block in
  float64 with NumPy's NaN semantics (on ~1,000 blocks the NumPy passes they replace cost
  their call overhead, as much for a window as for the whole frame).
* **The texture model's block energies** (:func:`block_energy`): the gradient energy of
  :mod:`blurlib.estimate.texture.model` summed per block, adding in the order of the NumPy
  code it replaces (``np.add.reduceat``'s pairwise sums): the same bits.

The argument types are fixed (float32 C-contiguous planes, int64 and float64 scalars), so each
kernel has one compiled signature, the one the warm-up compiles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = dict(cache=True, nogil=True)
#: An empty uint8 plane: "no mask" for the kernels' optional masks (one type, one signature).
NONE_U8 = np.zeros((0, 0), np.uint8)


# --- borders and filters ---------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _refl(p, n):
    """OpenCV's BORDER_REFLECT index (``cv::borderInterpolate``), repeated for tiny planes."""
    if n == 1:
        return 0
    while p < 0 or p >= n:
        if p < 0:
            p = -p - 1
        else:
            p = 2 * n - p - 1
    return p


@njit(inline="always", **_JIT)
def _padded_row(row, buf, x0, x1, r):
    """``buf[i] = row[refl(x0 - r + i)]`` for ``i < x1 - x0 + 2 r``: a row with its reflected
    borders, so the filters' inner loops need no border test."""
    W = row.size
    lo = x0 - r
    hi = x1 + r
    a = max(lo, 0)
    b = min(hi, W)
    if b > a:  # an explicit loop, unsigned (numba's slice assignment does not vectorise)
        off = np.uint64(a - lo)
        ua = np.uint64(a)
        for i in range(b - a):
            ui = np.uint64(i)
            buf[off + ui] = row[ua + ui]
    for i in range(0, min(a, hi) - lo):
        buf[i] = row[_refl(lo + i, W)]
    for i in range(max(b, lo) - lo, hi - lo):
        buf[i] = row[_refl(lo + i, W)]


# The row loops below take the kernel radius as an argument that the callers pass as a literal
# for the radii the default levels use (after inlining LLVM unrolls the taps and vectorises over
# x, keeping the sums in registers) and as a variable otherwise; the operations are the same
# either way (LLVM does not reorder float sums), so the results are bit for bit the same. The
# literal radii: 4, 8, 16 (ALONG_EDGE and the octave levels' scales 1, 2, 4 plane px) and 6, 12,
# 23 (the half-octave levels of TABULATED_LEVELS, scales sqrt(2) times those, for psf="disc").
@njit(inline="always", **_JIT)
def _sym_row(buf, c, dst, n, r):
    """``dst[x] = c[0] buf[x + r] + sum_j c[j] (buf[x + r + j] + buf[x + r - j])``."""
    for x in range(n):
        acc = c[0] * buf[x + r]
        for j in range(1, r + 1):
            acc += c[j] * (buf[x + r + j] + buf[x + r - j])
        dst[x] = acc


@njit(inline="always", **_JIT)
def _anti_row(buf, c, dst, n, r):
    """``dst[x] = sum_j c[j] (buf[x + r + j] - buf[x + r - j])``."""
    for x in range(n):
        acc = np.float32(0.0)
        for j in range(1, r + 1):
            acc += c[j] * (buf[x + r + j] - buf[x + r - j])
        dst[x] = acc


@njit(inline="always", **_JIT)
def _anti_row2(buf, ca, cb, da, db, n, ra, rb, r):
    """:func:`_anti_row` for two kernels (radii ra, rb <= r) on one padded row."""
    for x in range(n):
        acc_a = np.float32(0.0)
        acc_b = np.float32(0.0)
        for j in range(1, r + 1):
            d = buf[x + r + j] - buf[x + r - j]
            if j <= ra:
                acc_a += ca[j] * d
            if j <= rb:
                acc_b += cb[j] * d
        da[x] = acc_a
        db[x] = acc_b


@njit(inline="always", **_JIT)
def _sym_col(S, c, out, ya, yb, x0, x1, r):
    """:func:`_sym_row` down the columns, rows ya..yb (their rows +-r inside the plane).

    Unsigned indices: numba then omits its negative-index test and LLVM vectorises over x.
    """
    n = x1 - x0
    ux0 = np.uint64(x0)
    for y in range(ya, yb):
        uy = np.uint64(y)
        for x in range(n):
            ux = ux0 + np.uint64(x)
            acc = c[0] * S[uy, ux]
            for j in range(1, r + 1):
                uj = np.uint64(j)
                acc += c[j] * (S[uy + uj, ux] + S[uy - uj, ux])
            out[uy, ux] = acc


@njit(inline="always", **_JIT)
def _anti_col(S, c, out, ya, yb, x0, x1, r):
    n = x1 - x0
    ux0 = np.uint64(x0)
    for y in range(ya, yb):
        uy = np.uint64(y)
        for x in range(n):
            ux = ux0 + np.uint64(x)
            acc = np.float32(0.0)
            for j in range(1, r + 1):
                uj = np.uint64(j)
                acc += c[j] * (S[uy + uj, ux] - S[uy - uj, ux])
            out[uy, ux] = acc


@njit(inline="always", **_JIT)
def _anti_col2(S, ca, cb, outa, outb, ya, yb, x0, x1, ra, rb, r):
    n = x1 - x0
    ux0 = np.uint64(x0)
    for y in range(ya, yb):
        uy = np.uint64(y)
        for x in range(n):
            ux = ux0 + np.uint64(x)
            acc_a = np.float32(0.0)
            acc_b = np.float32(0.0)
            for j in range(1, r + 1):
                uj = np.uint64(j)
                d = S[uy + uj, ux] - S[uy - uj, ux]
                if j <= ra:
                    acc_a += ca[j] * d
                if j <= rb:
                    acc_b += cb[j] * d
            outa[uy, ux] = acc_a
            outb[uy, ux] = acc_b


@njit(inline="always", **_JIT)
def _col_border(S, c, dst, y, x0, x1, sym):
    """A row near the top or bottom (reflected rows): the operations of :func:`_sym_col` /
    :func:`_anti_col`, tap by tap over the row."""
    H = S.shape[0]
    n = x1 - x0
    src = S[y, x0:x1]
    for x in range(n):
        dst[x] = c[0] * src[x] if sym else np.float32(0.0)
    for j in range(1, c.size):
        cj = c[j]
        sp = S[_refl(y + j, H), x0:x1]
        sm = S[_refl(y - j, H), x0:x1]
        if sym:
            for x in range(n):
                dst[x] += cj * (sp[x] + sm[x])
        else:
            for x in range(n):
                dst[x] += cj * (sp[x] - sm[x])


@njit(inline="always", **_JIT)
def _inner_rows(y0, y1, r, H):
    """Rows of y0..y1 whose rows +-r lie inside the plane, as (ya, yb); the others are border."""
    ya = min(max(y0, r), y1)
    yb = max(min(y1, H - r), ya)
    return ya, yb


@njit(**_JIT)
def smooth_y(lum, c, out, y0, y1, x0, x1):
    """``out[y, x] = c[0] lum[y, x] + sum_j c[j] (lum[y + j, x] + lum[y - j, x])`` on the rectangle.

    ``c`` holds the centre and one side of a symmetric kernel (float32, radius ``c.size - 1``).
    """
    H = lum.shape[0]
    r = c.size - 1
    ya, yb = _inner_rows(y0, y1, r, H)
    for y in range(y0, ya):
        _col_border(lum, c, out[y, x0:x1], y, x0, x1, True)
    for y in range(yb, y1):
        _col_border(lum, c, out[y, x0:x1], y, x0, x1, True)
    if r == 4:
        _sym_col(lum, c, out, ya, yb, x0, x1, 4)
    else:
        _sym_col(lum, c, out, ya, yb, x0, x1, r)


@njit(**_JIT)
def smooth_x(lum, c, out, y0, y1, x0, x1):
    """As :func:`smooth_y`, along x."""
    r = c.size - 1
    n = x1 - x0
    buf = np.empty(n + 2 * r, np.float32)
    for y in range(y0, y1):
        _padded_row(lum[y], buf, x0, x1, r)
        dst = out[y, x0:x1]
        if r == 4:
            _sym_row(buf, c, dst, n, 4)
        else:
            _sym_row(buf, c, dst, n, r)


@njit(**_JIT)
def deriv_x(S, c, out, y0, y1, x0, x1):
    """``out[y, x] = sum_j c[j] (S[y, x + j] - S[y, x - j])`` on the rectangle (an antisymmetric
    kernel: ``c[0]`` is its zero centre, ``c[j]`` the tap at ``+j``)."""
    r = c.size - 1
    n = x1 - x0
    buf = np.empty(n + 2 * r, np.float32)
    for y in range(y0, y1):
        _padded_row(S[y], buf, x0, x1, r)
        dst = out[y, x0:x1]
        if r == 4:
            _anti_row(buf, c, dst, n, 4)
        elif r == 8:
            _anti_row(buf, c, dst, n, 8)
        elif r == 12:
            _anti_row(buf, c, dst, n, 12)
        elif r == 16:
            _anti_row(buf, c, dst, n, 16)
        else:
            _anti_row(buf, c, dst, n, r)


@njit(**_JIT)
def deriv_y(S, c, out, y0, y1, x0, x1):
    """As :func:`deriv_x`, across y."""
    H = S.shape[0]
    r = c.size - 1
    ya, yb = _inner_rows(y0, y1, r, H)
    for y in range(y0, ya):
        _col_border(S, c, out[y, x0:x1], y, x0, x1, False)
    for y in range(yb, y1):
        _col_border(S, c, out[y, x0:x1], y, x0, x1, False)
    if r == 4:
        _anti_col(S, c, out, ya, yb, x0, x1, 4)
    elif r == 8:
        _anti_col(S, c, out, ya, yb, x0, x1, 8)
    elif r == 12:
        _anti_col(S, c, out, ya, yb, x0, x1, 12)
    elif r == 16:
        _anti_col(S, c, out, ya, yb, x0, x1, 16)
    else:
        _anti_col(S, c, out, ya, yb, x0, x1, r)


@njit(**_JIT)
def deriv_x2(S, ca, cb, outa, outb, y0, y1, x0, x1):
    """:func:`deriv_x` for two kernels at once (one pass over ``S``)."""
    ra = ca.size - 1
    rb = cb.size - 1
    r = max(ra, rb)
    n = x1 - x0
    buf = np.empty(n + 2 * r, np.float32)
    for y in range(y0, y1):
        _padded_row(S[y], buf, x0, x1, r)
        da = outa[y, x0:x1]
        db = outb[y, x0:x1]
        if ra == 4 and rb == 8:
            _anti_row2(buf, ca, cb, da, db, n, 4, 8, 8)
        elif ra == 4 and rb == 12:
            _anti_row2(buf, ca, cb, da, db, n, 4, 12, 12)
        else:
            _anti_row2(buf, ca, cb, da, db, n, ra, rb, r)


@njit(**_JIT)
def deriv_y2(S, ca, cb, outa, outb, y0, y1, x0, x1):
    """:func:`deriv_y` for two kernels at once."""
    H = S.shape[0]
    ra = ca.size - 1
    rb = cb.size - 1
    r = max(ra, rb)
    ya, yb = _inner_rows(y0, y1, r, H)
    for y in range(y0, ya):
        _col_border(S, ca, outa[y, x0:x1], y, x0, x1, False)
        _col_border(S, cb, outb[y, x0:x1], y, x0, x1, False)
    for y in range(yb, y1):
        _col_border(S, ca, outa[y, x0:x1], y, x0, x1, False)
        _col_border(S, cb, outb[y, x0:x1], y, x0, x1, False)
    if ra == 4 and rb == 8:
        _anti_col2(S, ca, cb, outa, outb, ya, yb, x0, x1, 4, 8, 8)
    elif ra == 4 and rb == 12:
        _anti_col2(S, ca, cb, outa, outb, ya, yb, x0, x1, 4, 12, 12)
    else:
        _anti_col2(S, ca, cb, outa, outb, ya, yb, x0, x1, ra, rb, r)


@njit(inline="always", **_JIT)
def deriv_x_at(S, c, y, x):
    """One pixel of :func:`deriv_x`: the same float32 operations in the same order."""
    W = S.shape[1]
    r = c.size - 1
    acc = np.float32(0.0)
    if x - r >= 0 and x + r < W:
        for j in range(1, r + 1):
            acc += c[j] * (S[y, x + j] - S[y, x - j])
    else:
        for j in range(1, r + 1):
            acc += c[j] * (S[y, _refl(x + j, W)] - S[y, _refl(x - j, W)])
    return acc


@njit(inline="always", **_JIT)
def deriv_y_at(S, c, y, x):
    """One pixel of :func:`deriv_y`."""
    H = S.shape[0]
    r = c.size - 1
    acc = np.float32(0.0)
    if y - r >= 0 and y + r < H:
        for j in range(1, r + 1):
            acc += c[j] * (S[y + j, x] - S[y - j, x])
    else:
        for j in range(1, r + 1):
            acc += c[j] * (S[_refl(y + j, H), x] - S[_refl(y - j, H), x])
    return acc


@njit(inline="always", **_JIT)
def _deriv3_x_r(S, c, y, x, r):
    am = np.float32(0.0)
    a0 = np.float32(0.0)
    ap = np.float32(0.0)
    for j in range(1, r + 1):
        cj = c[j]
        am += cj * (S[y, x - 1 + j] - S[y, x - 1 - j])
        a0 += cj * (S[y, x + j] - S[y, x - j])
        ap += cj * (S[y, x + 1 + j] - S[y, x + 1 - j])
    return am, a0, ap


@njit(inline="always", **_JIT)
def _deriv3_y_r(S, c, y, x, r):
    am = np.float32(0.0)
    a0 = np.float32(0.0)
    ap = np.float32(0.0)
    for j in range(1, r + 1):
        cj = c[j]
        am += cj * (S[y - 1 + j, x] - S[y - 1 - j, x])
        a0 += cj * (S[y + j, x] - S[y - j, x])
        ap += cj * (S[y + 1 + j, x] - S[y + 1 - j, x])
    return am, a0, ap


@njit(inline="always", **_JIT)
def _deriv3_x(S, c, y, x):
    """:func:`deriv_x_at` at x - 1, x, x + 1 (three independent sums, interleaved)."""
    W = S.shape[1]
    r = c.size - 1
    if x - 1 - r < 0 or x + 1 + r >= W:
        return deriv_x_at(S, c, y, x - 1), deriv_x_at(S, c, y, x), deriv_x_at(S, c, y, x + 1)
    if r == 4:
        return _deriv3_x_r(S, c, y, x, 4)
    if r == 16:
        return _deriv3_x_r(S, c, y, x, 16)
    if r == 6:
        return _deriv3_x_r(S, c, y, x, 6)
    if r == 23:
        return _deriv3_x_r(S, c, y, x, 23)
    return _deriv3_x_r(S, c, y, x, r)


@njit(inline="always", **_JIT)
def _deriv3_y(S, c, y, x):
    """:func:`deriv_y_at` at y - 1, y, y + 1."""
    H = S.shape[0]
    r = c.size - 1
    if y - 1 - r < 0 or y + 1 + r >= H:
        return deriv_y_at(S, c, y - 1, x), deriv_y_at(S, c, y, x), deriv_y_at(S, c, y + 1, x)
    if r == 4:
        return _deriv3_y_r(S, c, y, x, 4)
    if r == 16:
        return _deriv3_y_r(S, c, y, x, 16)
    if r == 6:
        return _deriv3_y_r(S, c, y, x, 6)
    if r == 23:
        return _deriv3_y_r(S, c, y, x, 23)
    return _deriv3_y_r(S, c, y, x, r)


# --- the per-plane measurement ----------------------------------------------------------------
@njit(inline="always", **_JIT)
def _log_abs(v):
    return math.log(max(abs(np.float64(v)), 1e-12))


@njit(inline="always", **_JIT)
def _opposite_edge(g, y, x, dy, dx, reach, v0, level):
    """True if an opposite-signed derivative of at least ``level`` lies within +-reach.

    ``g`` is the middle-scale derivative along the pixel's axis (``dy, dx`` its step), ``v0``
    its value at the pixel; indices are clamped at the plane's border (BORDER_REPLICATE, as
    the grey erosion/dilation of :func:`blurlib.estimate.edges._measure_plane` had them).
    This is the opposite-edge check of the module docstring of :mod:`blurlib.estimate`,
    step 2: ``level`` is ``LINE_RATIO * |v0|``.
    """
    H, W = g.shape
    pos = v0 > 0
    if y - reach * dy >= 0 and y + reach * dy < H and x - reach * dx >= 0 and x + reach * dx < W:
        # inside the plane: no clamping; -v >= level as (-1) * v >= level (an exact negation),
        # without a branch on the sign in the loop
        sg = np.float32(-1.0) if pos else np.float32(1.0)
        for k in range(-reach, reach + 1):
            if sg * g[y + k * dy, x + k * dx] >= level:
                return True
        return False
    for k in range(-reach, reach + 1):
        yy = min(H - 1, max(0, y + k * dy))
        xx = min(W - 1, max(0, x + k * dx))
        v = g[yy, xx]
        if pos:
            if -v >= level:
                return True
        elif v >= level:
            return True
    return False


#: A row's candidates along x are tested against its window maxima (:func:`_row_window_max`)
#: when at least one pixel in this many of the row is one (else each is searched).
ROW_MAX_EVERY = 32
#: Likewise for a row's candidates along y and the window maxima down the columns.
COL_MAX_EVERY = 32


@njit(inline="always", **_JIT)
def _fmax(a, b):
    return a if a >= b else b


@njit(**_JIT)
def _row_window_max(g, y, x0, n, r, lv, nlv, mx, nmx):
    """For the pixels ``x0 .. x0 + n - 1`` of row ``y`` of ``g``: ``mx[i]``, the largest ``g``, and
    ``nmx[i]``, the largest ``-g``, within +-r px along the row (indices clamped at the plane's
    border as :func:`_opposite_edge` clamps them; NaN counted as -inf, since ``NaN >= level``
    is false there). ``lv, nlv`` are scratch, float32 (k, n + 2 r) with ``2^(k - 1) > r``.

    The window's maximum by doubling: the maxima over 2, 4, 8, ... px up to the largest power
    of two ``p <= 2 r + 1``, then two windows of ``p`` px overlapping to cover ``2 r + 1``; each
    pass is one loop over the row, with unsigned indices and distinct source and destination
    rows, which LLVM vectorises. A maximum is one of its values and ``-v`` an exact negation,
    so ``mx[i] >= level`` holds exactly when some ``g >= level`` lies in the window, and
    ``nmx[i] >= level`` when some ``(-1) * g >= level`` does: the search's answer.
    """
    W = g.shape[1]
    m = n + 2 * r
    ninf = np.float32(-np.inf)
    row = g[y]
    raw = lv[0]
    lo = x0 - r
    s0 = min(max(lo, 0), x0 + n + r)
    s1 = max(min(x0 + n + r, W), s0)
    v = row[0]
    for j in range(s0 - lo):  # the clamped left border
        raw[j] = v
    off = np.uint64(s0 - lo)
    us = np.uint64(s0)
    for j in range(s1 - s0):
        uj = np.uint64(j)
        raw[off + uj] = row[us + uj]
    v = row[W - 1]
    for j in range(s1 - lo, m):  # the clamped right border
        raw[j] = v
    # windows of 2 px, NaN as -inf
    d = lv[1]
    e = nlv[1]
    one = np.uint64(1)
    for j in range(m - 1):  # one destination per loop: LLVM's alias checks stay few
        uj = np.uint64(j)
        a = raw[uj]
        b = raw[uj + one]
        d[uj] = _fmax(a if a == a else ninf, b if b == b else ninf)
    for j in range(m - 1):
        uj = np.uint64(j)
        a = raw[uj]
        b = raw[uj + one]
        e[uj] = _fmax(-a if a == a else ninf, -b if b == b else ninf)
    w = 2 * r + 1
    p = 2
    k = 1
    while 2 * p <= w:
        up = np.uint64(p)
        sa = lv[k]
        sb = nlv[k]
        d = lv[k + 1]
        e = nlv[k + 1]
        for j in range(m - 2 * p + 1):
            uj = np.uint64(j)
            d[uj] = _fmax(sa[uj], sa[uj + up])
        for j in range(m - 2 * p + 1):
            uj = np.uint64(j)
            e[uj] = _fmax(sb[uj], sb[uj + up])
        k += 1
        p *= 2
    sh = np.uint64(w - p)
    sa = lv[k]
    sb = nlv[k]
    for i in range(n):
        ui = np.uint64(i)
        mx[ui] = _fmax(sa[ui], sa[ui + sh])
    for i in range(n):
        ui = np.uint64(i)
        nmx[ui] = _fmax(sb[ui], sb[ui + sh])


@njit(**_JIT)
def _col_window_block(g, t0, w, x0, n, S, nS):
    """The suffix maxima of one block of ``w`` rows from row ``t0`` (rows clamped to the plane,
    as :func:`_opposite_edge` clamps them) at the columns ``x0 .. x0 + n - 1``: ``S[k, i]`` the
    largest ``g`` and ``nS[k, i]`` the largest ``-g`` of the rows ``t0 + k .. t0 + w - 1``, NaN as
    -inf (van Herk / Gil-Werman's backward half, one vectorised pass across a row per row)."""
    H = g.shape[0]
    ninf = np.float32(-np.inf)
    ux = np.uint64(x0)
    row = g[min(H - 1, max(0, t0 + w - 1))]
    d = S[w - 1]
    e = nS[w - 1]
    for i in range(n):  # one destination per loop: LLVM's alias checks stay few
        ui = np.uint64(i)
        v = row[ux + ui]
        d[ui] = v if v == v else ninf
    for i in range(n):
        ui = np.uint64(i)
        v = row[ux + ui]
        e[ui] = -v if v == v else ninf
    for k in range(w - 2, -1, -1):
        row = g[min(H - 1, max(0, t0 + k))]
        d = S[k]
        sd = S[k + 1]
        for i in range(n):
            ui = np.uint64(i)
            v = row[ux + ui]
            d[ui] = _fmax(v if v == v else ninf, sd[ui])
        e = nS[k]
        se = nS[k + 1]
        for i in range(n):
            ui = np.uint64(i)
            v = row[ux + ui]
            e[ui] = _fmax(-v if v == v else ninf, se[ui])


@njit(**_JIT)
def _col_window_step(g, t, x0, n, P, nP, Q, nQ, first):
    """The prefix maxima's next row: ``Q[i]`` (``nQ[i]``) becomes the largest ``g`` (``-g``) of
    the block's rows up to row ``t`` (clamped), from the rows before it held in ``P`` (``nP``)
    or afresh where ``first``; NaN as -inf. Distinct source and destination rows, and one
    destination per loop, so that LLVM vectorises each loop."""
    H = g.shape[0]
    ninf = np.float32(-np.inf)
    ux = np.uint64(x0)
    row = g[min(H - 1, max(0, t))]
    if first:
        for i in range(n):
            ui = np.uint64(i)
            v = row[ux + ui]
            Q[ui] = v if v == v else ninf
        for i in range(n):
            ui = np.uint64(i)
            v = row[ux + ui]
            nQ[ui] = -v if v == v else ninf
    else:
        for i in range(n):
            ui = np.uint64(i)
            v = row[ux + ui]
            Q[ui] = _fmax(v if v == v else ninf, P[ui])
        for i in range(n):
            ui = np.uint64(i)
            v = row[ux + ui]
            nQ[ui] = _fmax(-v if v == v else ninf, nP[ui])


@njit(inline="always", **_JIT)
def _straight_at(gxi, gyi, g, y, x, sreach_px, tol, slack, v0):
    """:func:`blurlib.estimate.edges._straight` at one pixel (the same float64 operations)."""
    H, W = g.shape
    gx = np.float64(gxi[y, x])
    gy = np.float64(gyi[y, x])
    norm = max(math.hypot(gx, gy), 1e-30)
    tx = -gy / norm
    ty = gx / norm
    v0 = np.float64(v0)
    for sgn in (-1.0, 1.0):
        yy = min(max(y + sgn * sreach_px * ty, 0.0), H - 1.0)
        xx = min(max(x + sgn * sreach_px * tx, 0.0), W - 1.0)
        y0 = min(int(math.floor(yy)), H - 2)
        x0 = min(int(math.floor(xx)), W - 2)
        fy = yy - y0
        fx = xx - x0
        v = ((g[y0, x0] * (1 - fx) + g[y0, x0 + 1] * fx) * (1 - fy)
             + (g[y0 + 1, x0] * (1 - fx) + g[y0 + 1, x0 + 1] * fx) * fy)
        if not abs(v - v0) <= tol * abs(v0) + slack:
            return False
    return True


@njit(**_JIT)
def measure_plane(planes, c0, c2, near, rect, grid, checks, outs):
    """Edge pixels of one level on one plane, and their per-block sums.

    Parameters
    ----------
    planes : tuple of six float32 (H, W)
        ``(Sx, Sy, gxi, gyi, g1x, g1y)``: the plane smoothed along x / along y (ALONG_EDGE);
        the isotropic gradient (derivative at ALONG_EDGE across, ALONG_EDGE along), valid on
        the edge rectangle widened by 1 px: the dominant axis and the edge direction; the
        middle-scale derivatives, valid on the edge rectangle widened by the opposite-edge
        reach and the straightness reach (+2 px).
    c0, c2 : float32 (r + 1,)
        Half kernels (:func:`deriv_x`) of the fine and coarse scales, read at the edge
        pixels and their two neighbours along the axis from ``Sy`` / ``Sx``; an empty ``c0``:
        the fine scale is ALONG_EDGE, read from ``gxi`` / ``gyi`` (the same values).
    near : uint8 (H, W) or (0, 0)
        Non-zero within the saturation radius of a clipped pixel; empty when none.
    rect : tuple of six int
        ``(ey0, ey1, ex0, ex1, yin, xin)``: the rectangle (plane px) whose pixels may be edge
        pixels (inside the border margin, and for a window only the rows and columns its blocks
        need); edge pixels at ``y >= yin`` or ``x >= xin`` lie beyond the last whole block:
        marked in ``edge``, not measured.
    grid : tuple of six int
        ``(f, block, gr0, gc0, nby, nbx)``: the decimation factor of the plane, the block size
        (full px), and the blocks measured: ``nby x nbx`` of the image's block grid from block
        (gr0, gc0) (the whole grid: 0, 0 and its size).
    checks : tuple
        ``(thr, reach, line_ratio, straight, sreach_px, stol, slack)``: the threshold on the
        middle-scale derivative (float32); the opposite-edge search, +-reach plane px along the
        axis (LINE_REACH * t2, rounded up) and LINE_RATIO (float32); whether to require a
        straight edge (STRAIGHT_REACH * t1 = ``sreach_px``, STRAIGHT_TOL = ``stol``, noise slack
        ``slack``, float).
    outs : tuple
        ``(edge, amb_idx, amb_bid)``: ``edge`` bool (H, W) or (0, 0), if not empty set where a
        pixel is an edge pixel (for the line model); ``amb_idx, amb_bid`` int64 (n,) or (0,),
        if not empty receive the flat index and block of each ambiguous edge pixel.

    Returns
    -------
    snum, sden, sw : float64 (nblocks,)
        Sums of ``g0 - g1``, ``g1 - g2`` and ``(g1 - g2) cos^2`` over the used edge pixels.
    cnt : int64 (nblocks,)
    had_sat, had_unstable, had_ambiguous : bool (nblocks,)
    n_amb : int
        Ambiguous edge pixels written to ``amb_idx``.

    Notes
    -----
    One loop over the plane's rows: the non-maximum suppression, then at each maximum the
    checks and the peaks. The opposite-edge check of a row's candidates along x is read from
    the row's window maxima (:func:`_row_window_max`) and that of its candidates along y from
    the columns' (:func:`_col_window_block`, :func:`_col_window_step`) where the row holds at
    least one such candidate in :data:`ROW_MAX_EVERY` (:data:`COL_MAX_EVERY`) pixels, and by the
    search :func:`_opposite_edge` elsewhere: the same True/False either way. The sums add
    the pixels of a block in row-major order, so a split of the rows at block boundaries
    (:func:`measure_plane_rows`) gives the same sums, bit for bit.
    """
    # One function, over the 80-line rule: the same steps split into inlined helpers
    # (_edge_checks, _edge_peaks, _pixel_derivs: tried in issue 29) made this kernel 18-26 %
    # slower on every benchmark frame (measured on the captured planes of the four frames,
    # interleaved in one process), so they stay fused here.
    Sx, Sy, gxi, gyi, g1x, g1y = planes
    ey0, ey1, ex0, ex1, yin, xin = rect
    f, block, gr0, gc0, nby, nbx = grid
    thr, reach, line_ratio, straight, sreach_px, stol, slack = checks
    edge, amb_idx, amb_bid = outs
    H, W = gxi.shape
    nblocks = nby * nbx
    snum = np.zeros(nblocks)
    sden = np.zeros(nblocks)
    sw = np.zeros(nblocks)
    cnt = np.zeros(nblocks, np.int64)
    had_sat = np.zeros(nblocks, np.bool_)
    had_unstable = np.zeros(nblocks, np.bool_)
    had_ambiguous = np.zeros(nblocks, np.bool_)
    use_near = near.shape[0] > 0
    want_edge = edge.shape[0] > 0
    want_amb = amb_idx.shape[0] > 0
    n_amb = 0
    n = max(ex1 - ex0, 0)
    n8 = (n + 7) // 8
    cand = np.zeros(8 * n8, np.uint8)
    words = cand.view(np.uint64)  # to skip eight non-candidates at a time
    lst = np.empty(8 * n8, np.int64)  # a row's candidates (their column offsets)
    bcol = np.empty(max(n, 1), np.int64)  # each candidate column's block column, made once
    for i in range(n):
        bcol[i] = (ex0 + i) * f // block
    # the opposite-edge test of a row's candidates along x from the row's window maxima
    # (_row_window_max) where the row holds enough of them to pay for it, else the search
    nlev = 2
    while 2 ** (nlev - 1) <= reach:
        nlev += 1
    lv = np.empty((nlev, n + 2 * reach), np.float32)
    nlv = np.empty((nlev, n + 2 * reach), np.float32)
    rmx = np.empty(max(n, 1), np.float32)
    rnmx = np.empty(max(n, 1), np.float32)
    # and of those along y from the window maxima down the columns (van Herk / Gil-Werman:
    # blocks of 2 reach + 1 rows from ey0 - reach, a block's suffix maxima and the running
    # prefix maxima of the block holding y + reach), made as the rows are visited
    wv = 2 * reach + 1
    Sv = np.empty((wv, max(n, 1)), np.float32)
    nSv = np.empty((wv, max(n, 1)), np.float32)
    Pv = np.empty(max(n, 1), np.float32)
    nPv = np.empty(max(n, 1), np.float32)
    Qv = np.empty(max(n, 1), np.float32)
    nQv = np.empty(max(n, 1), np.float32)
    sblk = -1
    pblk = -1
    pt = 0
    ks = 0
    for y in range(ey0, ey1):
        brow = (y * f // block - gr0) * nbx - gc0
        # non-maximum suppression on the middle derivative along the dominant axis, for the
        # whole row at once (branch-free, so it vectorises); then only the maxima go on
        gxr = g1x[y, ex0 - 1: ex1 + 1]
        gyr = g1y[y, ex0:ex1]
        gyu = g1y[y - 1, ex0:ex1]
        gyd = g1y[y + 1, ex0:ex1]
        ixr = gxi[y, ex0:ex1]
        iyr = gyi[y, ex0:ex1]
        for i in range(n):
            ax = abs(gxr[i + 1])
            ay = abs(gyr[i])
            hz = np.uint8(abs(ixr[i]) >= abs(iyr[i]))
            okx = np.uint8((ax > thr) & (ax >= abs(gxr[i])) & (ax > abs(gxr[i + 2])))
            oky = np.uint8((ay > thr) & (ay >= abs(gyu[i])) & (ay > abs(gyd[i])))
            cand[i] = (okx & hz) | ((oky & (np.uint8(1) - hz)) << 1)  # 1: along x, 2: along y
        # the row's candidates listed without a branch per pixel (a test per pixel mispredicts
        # where candidates are scattered, as on natural texture), then visited in order
        nc = 0
        nh = 0
        for w in range(n8):
            if words[w] == 0:
                continue
            for i in range(8 * w, 8 * w + 8):
                lst[nc] = i
                nc += cand[i] != 0
                nh += cand[i] == 1
        rowmax = reach > 0 and nh * ROW_MAX_EVERY >= n
        if rowmax:
            _row_window_max(g1x, y, ex0, n, reach, lv, nlv, rmx, rnmx)
        colmax = (nc - nh) * COL_MAX_EVERY >= n
        if colmax:
            js = (y - ey0) // wv
            t0 = ey0 - reach + js * wv
            if js != sblk:
                _col_window_block(g1y, t0, wv, ex0, n, Sv, nSv)
                sblk = js
            ks = y - reach - t0
            e = y + reach
            jp = (e - (ey0 - reach)) // wv
            if jp != pblk:
                pt = ey0 - reach + jp * wv
                _col_window_step(g1y, pt, ex0, n, Qv, nQv, Pv, nPv, True)
                pblk = jp
            while pt < e:
                pt += 1
                _col_window_step(g1y, pt, ex0, n, Pv, nPv, Qv, nQv, False)
                Pv, Qv = Qv, Pv
                nPv, nQv = nQv, nPv
        for t in range(nc):
            i = lst[t]
            x = ex0 + i
            hz = cand[i] == 1
            v0 = g1x[y, x] if hz else g1y[y, x]
            if want_edge:
                edge[y, x] = True
            if y >= yin or x >= xin:
                continue
            bid = brow + bcol[i]
            if use_near and near[y, x] != 0:
                had_sat[bid] = True
                continue
            dy, dx = (0, 1) if hz else (1, 0)
            g = g1x if hz else g1y
            # an opposite-signed edge within reach: the step model does not hold
            level = line_ratio * abs(v0)
            if hz and rowmax:
                opp = (rnmx[i] >= level) if v0 > 0 else (rmx[i] >= level)
            elif not hz and colmax:
                if v0 > 0:
                    opp = _fmax(nSv[ks, i], nPv[i]) >= level
                else:
                    opp = _fmax(Sv[ks, i], Pv[i]) >= level
            else:
                opp = _opposite_edge(g, y, x, dy, dx, reach, v0, level)
            if opp:
                had_ambiguous[bid] = True
                if want_amb:
                    amb_idx[n_amb] = y * W + x
                    amb_bid[n_amb] = bid
                n_amb += 1
                continue
            if straight and not _straight_at(gxi, gyi, g, y, x, sreach_px, stol, slack, v0):
                had_ambiguous[bid] = True
                continue
            # sub-pixel offset from the middle scale, then the three log-quadratic peaks
            lm1 = _log_abs(g[y - dy, x - dx])
            l01 = _log_abs(v0)
            lp1 = _log_abs(g[y + dy, x + dx])
            curv = lm1 - 2.0 * l01 + lp1
            delta = 0.0
            if curv < -1e-9:
                delta = min(max((lm1 - lp1) / (2.0 * curv), -0.5), 0.5)
            if c0.size == 0:  # the fine scale is ALONG_EDGE: the isotropic gradient's planes
                gi = gxi if hz else gyi
                vm0, v00, vp0 = gi[y - dy, x - dx], gi[y, x], gi[y + dy, x + dx]
            elif hz:
                vm0, v00, vp0 = _deriv3_x(Sy, c0, y, x)
            else:
                vm0, v00, vp0 = _deriv3_y(Sx, c0, y, x)
            if hz:
                vm2, v02, vp2 = _deriv3_x(Sy, c2, y, x)
            else:
                vm2, v02, vp2 = _deriv3_y(Sx, c2, y, x)
            lm0 = _log_abs(vm0)
            l00 = _log_abs(v00)
            lp0 = _log_abs(vp0)
            lm2 = _log_abs(vm2)
            l02 = _log_abs(v02)
            lp2 = _log_abs(vp2)
            p0 = math.exp(l00 + 0.5 * delta * (lp0 - lm0) + 0.5 * delta * delta * (lp0 - 2.0 * l00 + lm0))
            p1 = math.exp(l01 + 0.5 * delta * (lp1 - lm1) + 0.5 * delta * delta * (lp1 - 2.0 * l01 + lm1))
            p2 = math.exp(l02 + 0.5 * delta * (lp2 - lm2) + 0.5 * delta * delta * (lp2 - 2.0 * l02 + lm2))
            num = p0 - p1
            den = p1 - p2
            if not (num > 0 and den > 0):
                had_unstable[bid] = True
                continue
            gxa = np.float64(gxi[y, x])
            gya = np.float64(gyi[y, x])
            c2x = gxa * gxa / max(gxa * gxa + gya * gya, 1e-30)
            if not hz:
                c2x = 1.0 - c2x  # cos^2 of the angle to the profile's axis
            snum[bid] += num
            sden[bid] += den
            sw[bid] += den * c2x
            cnt[bid] += 1
    return snum, sden, sw, cnt, had_sat, had_unstable, had_ambiguous, n_amb


# --- the noise estimate's median ---------------------------------------------------------------
@njit(**_JIT)
def _bucket_of(hist, k):
    """The histogram bucket holding the k-th smallest value (0-based), and the count below it."""
    acc = 0
    for b in range(hist.size):
        if acc + hist[b] > k:
            return b, acc
        acc += hist[b]
    return hist.size - 1, acc


@njit(**_JIT)
def _in_bucket(bits, n, hi, m):
    """The bits of the ``m`` values among the first ``n`` whose 16 high bits are ``hi``."""
    sel = np.empty(m, np.uint32)
    j = 0
    for i in range(n):
        if (bits[i] >> 16) == hi:
            sel[j] = bits[i]
            j += 1
    return sel


@njit(**_JIT)
def _kth_low(sel, k):
    """The k-th smallest (0-based) of ``sel``, values that share their 16 high bits: a radix
    select on bits 8-15, then on bits 0-7 (linear however many values are tied)."""
    h = np.zeros(256, np.int64)
    for v in sel:
        h[(v >> 8) & 0xFF] += 1
    b2, below = _bucket_of(h, k)
    k -= below
    h[:] = 0
    for v in sel:
        if ((v >> 8) & 0xFF) == b2:
            h[v & 0xFF] += 1
    b3, _ = _bucket_of(h, k)
    return (sel[0] & np.uint32(0xFFFF0000)) | np.uint32(b2 << 8) | np.uint32(b3)


@njit(**_JIT)
def _median_bits(bits, n, hist):
    """The median of the first ``n`` non-negative float32 values, given as their uint32 bits
    (which sort as the values do) and ``hist``, the histogram of their 16 high bits: the
    middle value, or the float32 mean of the two middle values for an even count
    (numpy.median's, bit for bit). An exact radix select: the bucket of the 16 high bits that
    holds the middle rank, then, among that bucket's values only, the 8 next bits and the 8
    last."""
    k = (n - 1) // 2
    hi, below = _bucket_of(hist, k)
    sel = _in_bucket(bits, n, hi, hist[hi])
    out = np.empty(2, np.uint32)
    out[0] = _kth_low(sel, k - below)
    if n % 2 == 1:
        return out.view(np.float32)[0]
    if k + 1 - below < sel.size:
        out[1] = _kth_low(sel, k + 1 - below)
    else:  # the upper middle value is the smallest of the next non-empty bucket
        hi2, below2 = _bucket_of(hist, k + 1)
        out[1] = _kth_low(_in_bucket(bits, n, hi2, hist[hi2]), 0)
    v = out.view(np.float32)
    return (v[0] + v[1]) / np.float32(2.0)


@njit(**_JIT)
def noise_median(resp, near, step):
    """``numpy.median(abs(resp[::step, ::step]))`` without the border rows and columns and the
    pixels where ``near`` (uint8; (0, 0): none) is set, bit for bit (the middle value, or the
    float32 mean of the two middle values for an even count). Returns (median, count)."""
    H, W = resp.shape
    use_near = near.shape[0] > 0
    vals = np.empty(((H + step - 1) // step) * ((W + step - 1) // step), np.float32)
    bits = vals.view(np.uint32)
    hist = np.zeros(32768, np.int32)  # non-negative floats: the sign bit is 0
    n = 0
    for y in range(step, H - 1, step):  # every step-th row and column but the border ones
        for x in range(step, W - 1, step):
            if use_near and near[y, x] != 0:
                continue
            vals[n] = abs(resp[y, x])
            hist[bits[n] >> 16] += 1
            n += 1
    if n == 0:
        return np.float32(0.0), 0
    return _median_bits(bits, n, hist), n


@njit(**_JIT)
def laplace_noise_median(lum, near, step):
    """:func:`noise_median` of the response of Immerkaer's operator ``[[1,-2,1],[-2,4,-2],[1,-2,1]]``
    to ``lum`` (float32), computed only at the pixels the median reads: bit for bit
    ``noise_median(cv2.filter2D(lum, cv2.CV_32F, kernel), near, step)`` (OpenCV sums the nine
    taps in float32 in row-major order from 0, as here; the products are exact; the border
    rows and columns, where the border rule would matter, are not read)."""
    H, W = lum.shape
    use_near = near.shape[0] > 0
    vals = np.empty(((H + step - 1) // step) * ((W + step - 1) // step), np.float32)
    bits = vals.view(np.uint32)
    hist = np.zeros(32768, np.int32)
    row = np.empty(W, np.float32)
    m2 = np.float32(-2.0)
    p4 = np.float32(4.0)
    o = np.uint64(1)
    n = 0
    for y in range(step, H - 1, step):
        # the whole row first (contiguous, so it vectorises; unsigned indices: no
        # negative-index test), then every step-th pixel of it
        uy = np.uint64(y)
        for x in range(1, W - 1):
            ux = np.uint64(x)
            s = np.float32(0.0)
            s += lum[uy - o, ux - o]
            s += m2 * lum[uy - o, ux]
            s += lum[uy - o, ux + o]
            s += m2 * lum[uy, ux - o]
            s += p4 * lum[uy, ux]
            s += m2 * lum[uy, ux + o]
            s += lum[uy + o, ux - o]
            s += m2 * lum[uy + o, ux]
            s += lum[uy + o, ux + o]
            row[ux] = abs(s)
        for x in range(step, W - 1, step):
            if use_near and near[y, x] != 0:
                continue
            vals[n] = row[x]
            hist[bits[n] >> 16] += 1
            n += 1
    if n == 0:
        return np.float32(0.0), 0
    return _median_bits(bits, n, hist), n


@njit(**_JIT)
def luminance_int(image, scale, lo, hi):
    """A grey integer image (uint8 or uint16, 2-D) as float32 luminance ``float32(v) * scale``
    (the NumPy expression's float32 product) and its clipped pixels (``v == lo`` or ``v ==
    hi``), in one pass. Returns (lum, clipped, any clipped)."""
    H, W = image.shape
    lum = np.empty((H, W), np.float32)
    clipped = np.empty((H, W), np.bool_)
    anyc = False
    for y in range(H):
        for x in range(W):
            v = image[y, x]
            lum[y, x] = np.float32(v) * scale
            c = (v == hi) | (v == lo)
            clipped[y, x] = c
            anyc |= c
    return lum, clipped, anyc


# --- the per-block stages ---------------------------------------------------------------------
# Per block, a few dozen scalar operations per level: as NumPy passes over ~1,000-element arrays
# they cost their call overhead, the same for a window as for the frame. These kernels make the
# same float64 operations in the same order as the NumPy forms they replace (scales.py), with
# NumPy's semantics for NaN and division by zero (error_model="numpy").
_JITB = dict(cache=True, nogil=True, error_model="numpy")


@njit(inline="always", **_JITB)
def _interp_node(x, xp, guess):
    """The node ``j`` with ``xp[j] <= x < xp[j + 1]`` of an increasing ``xp`` (``xp[0] <= x <
    xp[-1]``): a short walk from ``guess`` (the node of a nearby value), else (or with a
    negative ``guess``) a bisection."""
    n = xp.size
    j = min(guess, n - 2)
    for _ in range(8 if guess >= 0 else 0):
        if x < xp[j]:
            j -= 1
        elif x >= xp[j + 1]:
            j += 1
        else:
            return j
        if j < 0 or j > n - 2:
            break
    lo = 0
    hi = n - 1  # xp[lo] <= x < xp[hi]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if x >= xp[mid]:
            lo = mid
        else:
            hi = mid
    return lo


@njit(inline="always", **_JITB)
def _interp(x, xp, fp, guess):
    """``(numpy.interp(x, xp, fp, left=nan, right=nan), node)`` for one value, NumPy's algorithm
    (the node found, ``xp[j] <= x < xp[j + 1]``, is unique: ``guess`` only speeds the search)."""
    n = xp.size
    if x != x or x < xp[0] or x > xp[n - 1]:
        return np.nan, guess
    if x == xp[n - 1]:
        return fp[n - 1], guess
    lo = _interp_node(x, xp, guess)
    if xp[lo] == x:
        return fp[lo], lo
    slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo])
    v = slope * (x - xp[lo]) + fp[lo]
    if v != v:
        v = slope * (x - xp[lo + 1]) + fp[lo + 1]
        if v != v and fp[lo] == fp[lo + 1]:
            v = fp[lo]
    return v, lo


@njit(inline="always", **_JITB)
def _invert1(r, approx, rr, ss, sa, sb, t0, guess):
    """:func:`blurlib.estimate.models.invert_ratio` of one ratio (exact or approx), and the
    exact table's node of ``r`` (see :func:`_interp`)."""
    v, j = _interp(r, rr, ss, guess)
    if not approx:
        return v, j
    sp = sa * sb / ((sb - sa) * r + sb)
    out = math.sqrt(_nanmax(sp * sp - t0 * t0, 0.0))
    return (out if r > 0 else np.nan), j


@njit(inline="always", **_JITB)
def _nanmax(a, b):
    """``numpy.maximum`` of two floats (NaN if either is NaN)."""
    if a != a or b != b:
        return np.nan
    return a if a >= b else b


@njit(inline="always", **_JITB)
def _nanmin(a, b):
    """``numpy.minimum`` of two floats (NaN if either is NaN)."""
    if a != a or b != b:
        return np.nan
    return a if a <= b else b


@njit(**_JITB)
def invert_blocks(snum, sden, cnt, mc2, min_edge_pixels, approx, rr, ss, sa, sb, t0, ae2, ff,
                  prefilter_var, sigma_min, upper, noise, v_num, v_den, neff_div, strong_thr):
    """The Gaussian inversion of one level, per block (:func:`blurlib.estimate.scales._invert_level`).

    Returns ``ok, r, est, eps, below, over, dr, strong`` (float64 / bool arrays over blocks):
    the ratio, the blur (full-resolution px), its predicted relative std, the flags, the
    ratio's noise ``dr`` and whether the edge stands well out of the noise. ``rr, ss`` are the
    exact inversion's table (``models._lut``), ``sa, sb, t0`` the approximate one's scales,
    ``ff = f * f`` the decimation factor squared.
    """
    n = snum.size
    ok = np.zeros(n, np.bool_)
    below = np.zeros(n, np.bool_)
    over = np.zeros(n, np.bool_)
    strong = np.zeros(n, np.bool_)
    r = np.full(n, np.nan)
    est = np.full(n, np.nan)
    eps = np.full(n, np.inf)
    dr = np.full(n, np.nan)
    r_hi = rr[rr.size - 1]
    r_lo = rr[0]
    for i in range(n):
        c = cnt[i]
        n_eff = max(c / neff_div, 1.0)
        mean_den = sden[i] / max(c, 1)
        st = mean_den * math.sqrt(n_eff) >= strong_thr
        strong[i] = st
        if not (c >= min_edge_pixels and sden[i] > 0):
            continue  # no ratio: NaN, no flag (r, est, dr NaN; eps inf)
        ok[i] = True
        ri = snum[i] / sden[i]
        r[i] = ri
        bel = ri > r_hi
        sx, node = _invert1(ri, approx, rr, ss, sa, sb, t0, -1)
        m = mc2[i]
        s_plane2 = _nanmax(sx * sx * m - ae2 * (1.0 - m), 0.0)
        s_full2 = ff * s_plane2 - prefilter_var
        e = math.sqrt(_nanmax(s_full2, 0.0))
        if not math.isfinite(sx):
            e = np.nan
        if math.isfinite(e) and (e < sigma_min or s_full2 <= 0):
            bel = True
            e = np.nan
        est[i] = e
        over[i] = ri <= r_lo or e > upper
        d = noise * math.sqrt(v_num + ri * ri * v_den) / (math.sqrt(n_eff) * mean_den)
        dr[i] = d
        s_hi = _interp(ri - d, rr, ss, node)[0]  # (the precision: the exact inversion, always)
        s_lo = _interp(ri + d, rr, ss, node)[0]
        ep = 0.5 * (s_hi - s_lo) / sx * (ff * s_plane2 / _nanmax(s_full2, 1e-12))
        eps[i] = ep if math.isfinite(ep) else np.inf
        below[i] = bel and st
    return ok, r, est, eps, below, over, dr, strong


@njit(inline="always", **_JITB)
def _table_read(x, th, thetas, nodes, q, logs):
    """:meth:`blurlib.estimate.psf_tables.LevelTable.invert` of one value ``x = -r`` at the
    angle ``th`` (rad): ``(log sigma, lo, hi)``, with the float64 operations of its NumPy passes
    in their order (the angle's node by ``numpy.interp``'s algorithm, the curve between two
    orientations, the count of nodes below ``x``, the log-linear reading). The angle's
    ``arccos`` and the reading's ``exp`` stay NumPy's, applied by the callers: on a CPU with
    AVX-512 NumPy's float64 ``arccos`` and ``exp`` are its own SIMD code, whose last bits
    differ from the C library's that a compiled ``math.acos`` and ``math.exp`` call."""
    if not math.isfinite(x):
        return np.nan, False, False
    m = thetas.size
    if th < thetas[0]:  # numpy.interp's left and right: the end nodes
        pos = nodes[0]
    elif th > thetas[m - 1]:
        pos = nodes[m - 1]
    else:
        pos = _interp(th, thetas, nodes, -1)[0]
    if pos != pos:  # a NaN cos^2 (no block has one): no reading
        return np.nan, False, False
    i0 = min(int(math.floor(pos)), max(m - 2, 0))
    i1 = min(i0 + 1, m - 1)
    w = pos - i0
    first = -1
    last = -1
    below_n = 0
    for j in range(q.shape[1]):
        cj = (1.0 - w) * q[i0, j] + w * q[i1, j]
        if math.isfinite(cj):
            if first < 0:
                first = j
            last = j
            if cj < x:
                below_n += 1
    if first < 0:  # no curve at this orientation
        return np.nan, False, False
    k = first + below_n
    if below_n == 0:
        return np.nan, True, False
    if k > last:
        return np.nan, False, True
    ca = (1.0 - w) * q[i0, k - 1] + w * q[i1, k - 1]
    cb = (1.0 - w) * q[i0, k] + w * q[i1, k]
    t = (x - ca) / (cb - ca)
    return logs[k - 1] + t * (logs[k] - logs[k - 1]), False, False


@njit(**_JITB)
def invert_table(x, th, thetas, nodes, q, logs):
    """:meth:`blurlib.estimate.psf_tables.LevelTable.invert` value by value: ``x = -r`` and
    ``th`` (the angle, ``arccos(sqrt(clip(cos^2, 0.5, 1)))``, rad) float64 ``(n,)``; ``thetas``
    the table's angles, ``nodes`` their indices as floats, ``q = -ratio`` ``(m, k)`` and ``logs
    = log(sigma)`` ``(k,)`` (NumPy's logarithm, made once per table). Returns ``log sigma, lo,
    hi`` (the caller takes NumPy's ``exp``: :func:`_table_read`)."""
    n = x.size
    out = np.full(n, np.nan)
    lo = np.zeros(n, np.bool_)
    hi = np.zeros(n, np.bool_)
    for i in range(n):
        out[i], lo[i], hi[i] = _table_read(x[i], th[i], thetas, nodes, q, logs)
    return out, lo, hi


@njit(**_JITB)
def invert_table_level(r, dr, th, ok, strong, limit, thetas, nodes, q, logs):
    """The tabulated model's inversion of one level, per block (the ``table`` branch of
    :func:`blurlib.estimate.scales._invert_level`): the table read (:func:`_table_read`) at
    ``r``, ``r - dr`` and ``r + dr`` at the blocks' angles ``th`` (rad), and the flags.
    Returns ``log_est, log_hi, log_lo, below, over, past``: the three readings' log sigma
    (``log_hi`` at ``r - dr``, the larger blur), ``below = ok & lo & strong``, ``over = ok &
    hi``, ``past = ok & (r - dr <= limit)``; the caller takes NumPy's ``exp`` and the
    predicted relative std (:meth:`.psf_tables.LevelTable.invert_level`).
    """
    n = r.size
    le = np.full(n, np.nan)
    lh = np.full(n, np.nan)
    ll = np.full(n, np.nan)
    below = np.zeros(n, np.bool_)
    over = np.zeros(n, np.bool_)
    past = np.zeros(n, np.bool_)
    for i in range(n):
        ri = r[i]
        di = dr[i]
        a = th[i]
        e, lo, hi = _table_read(-ri, a, thetas, nodes, q, logs)
        lh[i] = _table_read(-(ri - di), a, thetas, nodes, q, logs)[0]
        ll[i] = _table_read(-(ri + di), a, thetas, nodes, q, logs)[0]
        le[i] = e
        below[i] = ok[i] and lo and strong[i]
        over[i] = ok[i] and hi
        past[i] = ok[i] and ri - di <= limit
    return le, lh, ll, below, over, past


@njit(inline="always", **_JITB)
def _tri(pos, octaves):
    """``clip(1 - |pos| / octaves, 0, 1)``."""
    return min(max(1.0 - abs(pos) / octaves, 0.0), 1.0)


@njit(inline="always", **_JITB)
def _level_weights(ref, w, b, usable, own, quality, half_a, octaves, j0):
    """The levels' blending weights of block ``b`` at the blur ``ref`` (px), into ``w[:, b]``:
    a triangle in log-blur around ``centre * sigma_a`` times the own-estimate weight and the
    precision quality; returns their sum. Level ``j0`` (the block's finest: 0, or the first
    default level where the line model's finer level has no reading) weighs fully below its
    centre."""
    nlev = w.shape[0]
    s = 0.0
    for j in range(nlev):
        if not usable[j]:
            w[j, b] = 0.0
            continue
        pos = math.log2(ref / half_a[j])
        if j == j0:
            pos = _nanmax(pos, 0.0)
        if j == nlev - 1:
            pos = _nanmin(pos, 0.0)
        wj = 0.0
        if usable[j] and math.isfinite(pos):
            wj = _tri(pos, octaves) * own[j] * quality[j]
        w[j, b] = wj
        s += wj
    return s


@njit(inline="always", **_JITB)
def _blend_block(w, est, b):
    """The ``w``-weighted geometric mean of block ``b``'s estimates over the levels (NaN if no weight)."""
    nlev = w.shape[0]
    wsum = 0.0
    acc = 0.0
    for j in range(nlev):
        wj = w[j, b]
        wsum += wj
        acc += wj * (math.log(est[j, b]) if wj > 0 else 0.0)
    if not wsum > 0:
        return np.nan
    return math.exp(acc / wsum)


@njit(**_JITB)
def blend_blocks(est, eps, cnt, over, a, min_edge_pixels, precision, centre, octaves, steps, first):
    """Blending weights ``w`` (levels x blocks), the blended blur (px) and the misfit per block.

    The steps of :func:`blurlib.estimate.scales._blend_levels` (the module docstring of
    :mod:`blurlib.estimate`, "Scale selection"), block by block: ``est, eps`` (float64),
    ``cnt`` (int64) and ``over`` (bool) are levels x blocks, ``a`` the levels' sigma_a (px),
    ``first`` (int64, per block) the level that counts as the block's finest.
    """
    nlev, nb = est.shape
    w = np.zeros((nlev, nb))
    blended = np.full(nb, np.nan)
    misfit = np.full(nb, np.nan)
    usable = np.zeros(nlev, np.bool_)
    quality = np.zeros(nlev)
    own = np.zeros(nlev)
    half_a = np.empty(nlev)
    wn = np.zeros((nlev, 1))
    fit_max = 2.0 ** octaves * centre
    q4 = 4.0 * precision
    q3 = 3.0 * precision
    for j in range(nlev):
        half_a[j] = centre * a[j]
    for b in range(nb):
        jref = -1
        j0 = first[b]
        for j in range(nlev):
            e = est[j, b]
            ib = cnt[j, b] >= min_edge_pixels and math.isfinite(e)
            if nlev > 1:
                ib = ib and not over[j, b]
            ep = eps[j, b]
            usable[j] = ib and ep <= q4
            quality[j] = min(max((q4 - ep) / q3, 0.0), 1.0)
            if jref < 0 and usable[j] and (e <= fit_max * a[j] or j == nlev - 1):
                jref = j
            if not usable[j]:  # its weight is 0 whatever its own-estimate weight
                own[j] = 0.0
                continue
            op = math.log2(e / half_a[j])
            if j == j0:
                op = _nanmax(op, 0.0)
            if j == nlev - 1:
                op = _nanmin(op, 0.0)
            own[j] = _tri(op, octaves) if math.isfinite(op) else 0.0
        if jref < 0:  # no level fits (none usable): no weight, no blend (w, blended, misfit stay 0, NaN)
            continue
        if nlev > 1:
            ref = est[jref, b]
            _level_weights(ref, w, b, usable, own, quality, half_a, octaves, j0)
            for _ in range(steps):
                bl = _blend_block(w, est, b)
                if _level_weights(bl, wn, 0, usable, own, quality, half_a, octaves, j0) > 0:
                    for j in range(nlev):
                        w[j, b] = wn[j, 0]
        else:
            w[0, b] = 1.0 if usable[0] else 0.0
        bl = _blend_block(w, est, b)
        blended[b] = bl
        # the misfit: the w-weighted std of log sigma over the levels (NaN below two levels)
        npos = 0
        wsum = 0.0
        acc = 0.0
        for j in range(nlev):
            wj = w[j, b]
            if wj > 0:
                npos += 1
            wsum += wj
            dev = math.log(est[j, b]) - math.log(bl) if wj > 0 else 0.0
            acc += wj * dev * dev
        if npos >= 2:
            misfit[b] = math.sqrt(acc / (wsum if wsum > 0 else 1.0))
    return w, blended, misfit


@njit(**_JITB)
def box_sums(a, k, nby, nbx, out):
    """The estimator's one block pooling (:func:`blurlib.estimate.pooling.pool_sums`): sums of
    ``a`` (float64 ``(m, nby * nbx)``, blocks row-major) over the (2k+1)^2 neighbouring blocks
    into ``out`` (same shape). Along a row of blocks over dx (left to right), then those row
    sums over dy (top to bottom), in that fixed order; neighbours beyond the grid are zeros.
    A block's sum depends on its neighbours' values alone (not, as prefix sums would, on every
    block above and to the left), so a window's blocks pool exactly as in the whole map."""
    m = a.shape[0]
    n = 2 * k + 1
    rows = np.zeros((nby + 2 * k, nbx))  # per padded row of blocks: the sums over dx
    for c in range(m):
        for y in range(nby):
            for x in range(nbx):
                acc = 0.0
                for dx in range(n):
                    xx = x + dx - k
                    v = a[c, y * nbx + xx] if 0 <= xx < nbx else 0.0
                    if dx == 0:
                        acc = v
                    else:
                        acc += v
                rows[y + k, x] = acc
        for y in range(nby):
            for x in range(nbx):
                b = rows[y, x]
                for dy in range(1, n):
                    b += rows[y + dy, x]
                out[c, y * nbx + x] = b


@njit(**_JITB)
def pool_blocks(snum, sden, mc2, cnt, k, nby, nbx):
    """Per-block sums of a level pooled over the (2k+1)^2 neighbouring blocks
    (:func:`blurlib.estimate.scales._pool_blocks`): ``snum, sden, cnt, mc2`` pooled by
    :func:`box_sums`; a block keeps its pooled sums only where it holds an edge pixel itself;
    the pooled ``mc2`` is the ``sden``-weighted mean (1 where no weight).
    """
    nb = nby * nbx
    vals = np.empty((4, nb))
    for i in range(nb):
        vals[0, i] = snum[i]
        vals[1, i] = sden[i]
        vals[2, i] = mc2[i] * sden[i]
        vals[3, i] = np.float64(cnt[i])
    pooled = np.empty((4, nb))
    box_sums(vals, k, nby, nbx, pooled)
    ps = np.zeros(nb)
    pd = np.zeros(nb)
    pc = np.zeros(nb, np.int64)
    pm = np.ones(nb)
    for i in range(nb):
        if pooled[1, i] > 0:
            pm[i] = pooled[2, i] / pooled[1, i]
        if cnt[i] > 0:
            ps[i] = pooled[0, i]
            pd[i] = pooled[1, i]
            pc[i] = np.int64(np.rint(pooled[3, i]))
    return ps, pd, pc, pm


@njit(**_JITB)
def classify_blocks(w, blended, cnt, below0, over, had_sat, had_unstable, had_ambiguous, min_edge_pixels,
                    codes):
    """Per block: sigma, status, level and edge-pixel count of the map
    (:func:`blurlib.estimate.blurmap._classify_blocks`, the same rules block by block).

    ``codes``: the BlockStatus values VALID, NO_EDGE, BEYOND_RANGE, SATURATED, UNSTABLE,
    BELOW_RANGE, AMBIGUOUS (int8).
    """
    nlev, nb = w.shape
    sigma = np.full(nb, np.nan)
    status = np.full(nb, codes[1], np.int8)
    level = np.full(nb, -1, np.int8)
    n_edge = np.zeros(nb, np.int64)
    for b in range(nb):
        wsum = 0.0
        jbest = 0
        for j in range(nlev):
            wsum += w[j, b]
            if w[j, b] > w[jbest, b]:
                jbest = j
        if wsum > 0:
            sigma[b] = blended[b]
            status[b] = codes[0]
            level[b] = jbest
            n_edge[b] = cnt[jbest, b]
            continue
        if below0[b]:
            status[b] = codes[5]
            continue
        any_edges = False
        any_over = False
        cmax = cnt[0, b]
        for j in range(nlev):
            any_edges = any_edges or cnt[j, b] >= min_edge_pixels
            any_over = any_over or over[j, b]
            cmax = max(cmax, cnt[j, b])
        n_edge[b] = cmax
        if any_edges:
            status[b] = codes[2] if any_over else codes[4]
        elif had_sat[b]:
            status[b] = codes[3]
        elif had_unstable[b]:
            status[b] = codes[4]
        elif had_ambiguous[b]:
            status[b] = codes[6]
    return sigma, status, level, n_edge


# --- one level end to end -------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _grow(y0, y1, x0, x1, m, H, W):
    """A rectangle widened by ``m`` px on each side, inside the plane (derivatives._expand)."""
    return max(0, y0 - m), min(H, y1 + m), max(0, x0 - m), min(W, x1 + m)


@njit(**_JIT)
def level_sums(lum, gs, ka, kb, c0, c2, near, rect, grid, checks, wide):
    """The measurement half of :func:`gaussian_level` on a fresh plane: the filters over the
    rectangles :func:`blurlib.estimate.edges._measure_plane` asks of its plane, then
    :func:`measure_plane` (``rect``, ``grid``, ``checks`` as there). Returns ``snum, sden, sw,
    cnt, had_sat, had_unstable, had_ambiguous``.

    ``gs`` is the ALONG_EDGE smoothing kernel, ``ka, kb`` the derivative kernels of
    ALONG_EDGE and of the middle scale, ``wide`` (plane px) the margin the middle scale is
    needed beyond the candidates' rectangle.
    """
    H, W = lum.shape
    ey0, ey1, ex0, ex1 = rect[0], rect[1], rect[2], rect[3]
    Sx = np.empty((H, W), np.float32)
    Sy = np.empty((H, W), np.float32)
    gxi = np.empty((H, W), np.float32)
    gyi = np.empty((H, W), np.float32)
    g1x = np.empty((H, W), np.float32)
    g1y = np.empty((H, W), np.float32)
    # the isotropic gradient and the middle scale on the candidates' rectangle widened by
    # ``wide``; the smoothed planes on that widened by the derivative kernels' radius and on
    # the candidates' one widened by the fine and coarse kernels' (their union)
    dy0, dy1, dx0, dx1 = _grow(ey0, ey1, ex0, ex1, wide, H, W)
    r = max(ka.size, kb.size) - 1
    sy0, sy1, sx0, sx1 = (max(0, dy0 - r), min(H, dy1 + r), max(0, dx0 - r), min(W, dx1 + r))
    qy0, qy1, qx0, qx1 = _grow(ey0, ey1, ex0, ex1, 1 + max(c0.size, c2.size), H, W)
    if qy1 > qy0 and qx1 > qx0:
        if sy1 <= sy0 or sx1 <= sx0:
            sy0, sy1, sx0, sx1 = qy0, qy1, qx0, qx1
        else:
            sy0, sy1, sx0, sx1 = min(sy0, qy0), max(sy1, qy1), min(sx0, qx0), max(sx1, qx1)
    smooth_x(lum, gs, Sx, sy0, sy1, sx0, sx1)
    smooth_y(lum, gs, Sy, sy0, sy1, sx0, sx1)
    deriv_x2(Sy, ka, kb, gxi, g1x, dy0, dy1, dx0, dx1)
    deriv_y2(Sx, ka, kb, gyi, g1y, dy0, dy1, dx0, dx1)
    outs = (np.zeros((0, 0), np.bool_), np.zeros(0, np.int64), np.zeros(0, np.int64))
    snum, sden, sw, cnt, had_sat, had_unstable, had_ambiguous, _ = measure_plane(
        (Sx, Sy, gxi, gyi, g1x, g1y), c0, c2, near, rect, grid, checks, outs)
    return snum, sden, sw, cnt, had_sat, had_unstable, had_ambiguous


@njit(**_JIT)
def level_finish(snum, sden, sw, cnt, k_pool, nby, nbx, min_edge_pixels, inv):
    """The rest of :func:`gaussian_level` after :func:`level_sums`: ``mc2``, the pooling
    (:func:`pool_blocks`, ``k_pool > 0``) and the inversion (:func:`invert_blocks`, whose
    arguments after ``min_edge_pixels`` are ``inv``). Returns the pooled ``cnt, mc2`` and the
    inversion's ``ok, r, est, eps, below, over``."""
    approx, rr, ss, sa, sb, t0, ae2, ff, prefilter_var, sigma_min, upper, noise, v_num, v_den, neff_div, \
        strong_thr = inv
    mc2 = np.ones(sw.size)
    for b in range(sw.size):
        if sden[b] > 0:
            mc2[b] = sw[b] / sden[b]
    if k_pool > 0:
        snum, sden, cnt, mc2 = pool_blocks(snum, sden, mc2, cnt, k_pool, nby, nbx)
    ok, rat, est, eps, below, over, dr, strong = invert_blocks(
        snum, sden, cnt, mc2, min_edge_pixels, approx, rr, ss, sa, sb, t0, ae2, ff, prefilter_var, sigma_min,
        upper, noise, v_num, v_den, neff_div, strong_thr)
    return cnt, mc2, ok, rat, est, eps, below, over


# gaussian_level keeps its flat argument list: blurlib.estimate.scales plans it by slot (a
# monitor fills in only the frame's own values); the tuples its two halves take are made here.
@njit(**_JIT)
def gaussian_level(lum, gs, ka, kb, c0, c2, near, thr, ey0, ey1, ex0, ex1, yin, xin, f, block, gr0, gc0,
                   nby, nbx, reach, line_ratio, wide, sreach_px, stol, slack, k_pool, min_edge_pixels,
                   approx, rr, ss, sa, sb, t0, ae2, ff, prefilter_var, sigma_min, upper, noise, v_num, v_den,
                   neff_div, strong_thr):
    """One level of the analytic (Gaussian) model on a fresh plane in one call:
    :func:`level_sums` (the filters and :func:`measure_plane`), then :func:`level_finish`
    (``mc2``, the pooling and the inversion): the same kernels on the same values as when
    called one by one, so the same results bit for bit, without the Python between them.

    The arguments are those of :func:`level_sums`, :func:`measure_plane` and
    :func:`invert_blocks`, flat (see :func:`level_args` for their grouping). Returns
    ``had_sat, had_unstable, had_ambiguous`` (before pooling) and the pooled ``cnt, mc2`` with
    the inversion's ``ok, r, est, eps, below, over``.
    """
    snum, sden, sw, cnt, had_sat, had_unstable, had_ambiguous = level_sums(
        lum, gs, ka, kb, c0, c2, near, (ey0, ey1, ex0, ex1, yin, xin), (f, block, gr0, gc0, nby, nbx),
        (thr, reach, line_ratio, False, sreach_px, stol, slack), wide)
    inv = (approx, rr, ss, sa, sb, t0, ae2, ff, prefilter_var, sigma_min, upper, noise, v_num, v_den, neff_div,
           strong_thr)
    cnt, mc2, ok, rat, est, eps, below, over = level_finish(snum, sden, sw, cnt, k_pool, nby, nbx,
                                                            min_edge_pixels, inv)
    return had_sat, had_unstable, had_ambiguous, cnt, mc2, ok, rat, est, eps, below, over


# --- more than one core: a plane's rows in bands -------------------------------------------------
#: Planes with fewer candidate rows than this are measured in one piece whatever ``workers``.
MIN_BAND_ROWS = 48
_POOLS: dict = {}


def check_workers(workers) -> int:
    """``workers`` as an int >= 1 (threads measuring one frame); a TypeError / ValueError naming it."""
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)):
        raise TypeError(f"workers must be an int >= 1, got {workers!r} ({type(workers).__name__})")
    if workers < 1:
        raise ValueError(f"workers must be an int >= 1 (threads for one frame), got {workers}")
    return int(workers)


def _pool(workers: int):
    from concurrent.futures import ThreadPoolExecutor

    pool = _POOLS.get(workers)
    if pool is None:
        pool = _POOLS[workers] = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="blurlib")
    return pool


def row_bands(ey0: int, ey1: int, f: int, block: int, n: int) -> list:
    """``n`` (or fewer) bands ``(y0, y1)`` of the candidate rows ``ey0..ey1`` of a plane of
    decimation ``f``, cut only where a row of blocks (``block`` full px) begins, so that each
    block's edge pixels lie in one band and its sums are added as in one piece."""
    cuts = [ey0]
    for k in range(1, n):
        yk = ey0 + (k * (ey1 - ey0)) // n
        b = -(-(yk * f) // block)  # the first block row from plane row yk on
        y = -(-(b * block) // f)  # its first plane row
        if cuts[-1] < y < ey1:
            cuts.append(y)
    cuts.append(ey1)
    return list(zip(cuts[:-1], cuts[1:]))


def _combine(parts: list) -> list:
    """Per-band sums and flags added (each block is non-zero in one band only: exact) and ORed."""
    out = [np.array(a, copy=True) for a in parts[0]]
    for part in parts[1:]:
        for o, a in zip(out, part):
            if o.dtype == np.bool_:
                o |= a
            else:
                o += a
    return out


def run_level(args, workers: int = 1):
    """:func:`gaussian_level` with its flat arguments ``args``; with ``workers > 1`` the
    plane's candidate rows are measured in bands (:func:`row_bands`) on that many threads
    (the kernels release the GIL), their sums combined and then pooled and inverted once: the
    same result, bit for bit."""
    ey0, ey1 = args[8], args[9]
    if workers <= 1 or ey1 - ey0 < MIN_BAND_ROWS:
        return gaussian_level(*args)
    lum, gs, ka, kb, c0, c2, near, thr = args[:8]
    ex0, ex1, yin, xin, f, block, gr0, gc0, nby, nbx, reach, line_ratio, wide, sreach, stol, slack = args[10:26]
    k_pool, min_edge_pixels = args[26], args[27]
    grid = (f, block, gr0, gc0, nby, nbx)
    checks = (thr, reach, line_ratio, False, sreach, stol, slack)

    def band(b):
        return level_sums(lum, gs, ka, kb, c0, c2, near, (b[0], b[1], ex0, ex1, yin, xin), grid, checks, wide)

    parts = list(_pool(workers).map(band, row_bands(ey0, ey1, f, block, workers)))
    snum, sden, sw, cnt, had_sat, had_unstable, had_ambiguous = _combine(parts)
    rest = level_finish(snum, sden, sw, cnt, k_pool, nby, nbx, min_edge_pixels, tuple(args[28:]))
    return (had_sat, had_unstable, had_ambiguous) + tuple(rest)


def run_measure_plane(planes, c0, c2, near, rect, grid, checks, outs, workers: int = 1):
    """:func:`measure_plane`; with ``workers > 1`` its candidate rows in bands on that many
    threads (the ambiguous pixels' lists joined in band order, as one pass writes them): the
    same result, bit for bit."""
    ey0, ey1 = rect[0], rect[1]
    if workers <= 1 or ey1 - ey0 < MIN_BAND_ROWS:
        return measure_plane(planes, c0, c2, near, rect, grid, checks, outs)
    edge, amb_idx, amb_bid = outs
    bands = row_bands(ey0, ey1, grid[0], grid[1], workers)
    want_amb = amb_idx.size > 0
    W = planes[0].shape[1]

    def band(b):
        m = max(1, (b[1] - b[0]) * W) if want_amb else 0
        o = (edge, np.empty(m, np.int64), np.empty(m, np.int64))
        return measure_plane(planes, c0, c2, near, (b[0], b[1]) + tuple(rect[2:]), grid, checks, o), o

    res = list(_pool(workers).map(band, bands))
    sums = _combine([r[0][:7] for r in res])
    n_amb = 0
    for (r, o) in res:
        k = r[7]
        if want_amb:
            amb_idx[n_amb:n_amb + k] = o[1][:k]
            amb_bid[n_amb:n_amb + k] = o[2][:k]
        n_amb += k
    return (*sums, n_amb)


# --- the texture model's block energies --------------------------------------------------------
@njit(inline="always", **_JIT)
def _pairwise128(a, s, n, st):
    """NumPy's pairwise sum of ``n <= 128`` values ``a[s], a[s + st], ...`` (``a`` flat
    float64): sequential below 8 terms, else eight interleaved partial sums, combined as a
    tree, then the rest in turn; as ``np.add.reduce`` adds (numpy/_core/src/umath/
    loops_utils.h.src, ``pairwise_sum``), so the same bits."""
    if n < 8:
        r = 0.0
        for i in range(n):
            r += a[s + i * st]
        return r
    r0 = a[s]
    r1 = a[s + st]
    r2 = a[s + 2 * st]
    r3 = a[s + 3 * st]
    r4 = a[s + 4 * st]
    r5 = a[s + 5 * st]
    r6 = a[s + 6 * st]
    r7 = a[s + 7 * st]
    m = n - n % 8
    i = 8
    while i < m:
        b = s + i * st
        r0 += a[b]
        r1 += a[b + st]
        r2 += a[b + 2 * st]
        r3 += a[b + 3 * st]
        r4 += a[b + 4 * st]
        r5 += a[b + 5 * st]
        r6 += a[b + 6 * st]
        r7 += a[b + 7 * st]
        i += 8
    r = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        r += a[s + i * st]
        i += 1
    return r


@njit(**_JIT)
def _pairwise(a, s, n, st):
    """NumPy's pairwise sum of any ``n`` values: beyond 128, the two halves (the first a
    multiple of 8) summed so and added."""
    if n <= 128:
        return _pairwise128(a, s, n, st)
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise(a, s, n2, st) + _pairwise(a, s + n2 * st, n - n2, st)


@njit(inline="always", **_JIT)
def _segment_sum(a, s, n, st):
    """``np.add.reduceat``'s sum of one segment: its first value plus the pairwise sum of the
    rest."""
    r = a[s]
    if n > 129:
        r += _pairwise(a, s + st, n - 1, st)
    elif n > 1:
        r += _pairwise128(a, s + st, n - 1, st)
    return r


@njit(inline="always", **_JIT)
def _segment_sums2(a, s, t, n):
    """:func:`_segment_sum` of the two segments ``a[s:s + n]`` and ``a[t:t + n]`` (``n <=
    129``), their additions interleaved: two independent chains at once (one alone waits on
    each addition's latency), each in its own order, so the same bits."""
    if n <= 8:
        ra = 0.0
        rb = 0.0
        for i in range(1, n):
            ra += a[s + i]
            rb += a[t + i]
        return a[s] + ra, a[t] + rb
    m = n - 1
    a0, a1, a2, a3 = a[s + 1], a[s + 2], a[s + 3], a[s + 4]
    a4, a5, a6, a7 = a[s + 5], a[s + 6], a[s + 7], a[s + 8]
    b0, b1, b2, b3 = a[t + 1], a[t + 2], a[t + 3], a[t + 4]
    b4, b5, b6, b7 = a[t + 5], a[t + 6], a[t + 7], a[t + 8]
    mm = m - m % 8
    i = 8
    while i < mm:
        p = s + 1 + i
        q = t + 1 + i
        a0 += a[p]
        a1 += a[p + 1]
        a2 += a[p + 2]
        a3 += a[p + 3]
        a4 += a[p + 4]
        a5 += a[p + 5]
        a6 += a[p + 6]
        a7 += a[p + 7]
        b0 += a[q]
        b1 += a[q + 1]
        b2 += a[q + 2]
        b3 += a[q + 3]
        b4 += a[q + 4]
        b5 += a[q + 5]
        b6 += a[q + 6]
        b7 += a[q + 7]
        i += 8
    ra = ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7))
    rb = ((b0 + b1) + (b2 + b3)) + ((b4 + b5) + (b6 + b7))
    while i < m:
        ra += a[s + 1 + i]
        rb += a[t + 1 + i]
        i += 1
    return a[s] + ra, a[t] + rb


@njit(**_JIT)
def block_energy(gx, gy, oy, ox, ny, nx, ry, rx, out):
    """Per-block sums of the gradient energy ``gx^2 + gy^2`` (float64) of the texture model
    (:func:`blurlib.estimate.texture.model._block_energies`), in one pass without the energy plane.

    ``gx, gy`` are float32 planes; the measured pixels are ``[oy, oy + ny) x [ox, ox + nx)``;
    ``ry`` (``rx``) are the first row (column) of each block's run, relative to ``oy`` (``ox``),
    increasing from 0. ``out[i, j]`` (float64, ``(ry.size, rx.size)``) gets the sum over row run
    ``i`` and column run ``j``, added exactly as ``np.add.reduceat(np.add.reduceat(e, rx,
    axis=1), ry, axis=0)`` adds (a row's runs, then the runs' rows; :func:`_segment_sum`): the
    same bits as the NumPy path, a block's sum from its own pixels alone.
    """
    nry = ry.size
    nrx = rx.size
    mh = 0
    for i in range(nry):
        yb = ry[i + 1] if i + 1 < nry else ny
        mh = max(mh, yb - ry[i])
    e = np.empty(nx)
    part = np.empty(mh * nrx)
    uox = np.uint64(ox)
    for i in range(nry):
        ya = ry[i]
        yb = ry[i + 1] if i + 1 < nry else ny
        for y in range(ya, yb):
            gxr = gx[oy + y]
            gyr = gy[oy + y]
            for x in range(nx):
                ux = np.uint64(x)  # unsigned: no negative-index test, vectorised
                a = np.float64(gxr[uox + ux])
                b = np.float64(gyr[uox + ux])
                e[ux] = a * a + b * b  # both squares exact in float64: one rounding, as NumPy's
            o = (y - ya) * nrx
            j = 0
            while j < nrx:  # two runs at a time where they are of one length (most are)
                xa = rx[j]
                la = (rx[j + 1] if j + 1 < nrx else nx) - xa
                if j + 1 < nrx and la <= 129:
                    xb = rx[j + 1]
                    if (rx[j + 2] if j + 2 < nrx else nx) - xb == la:
                        part[o + j], part[o + j + 1] = _segment_sums2(e, xa, xb, la)
                        j += 2
                        continue
                part[o + j] = _segment_sum(e, xa, la, 1)
                j += 1
        for j in range(nrx):
            out[i, j] = _segment_sum(part, j, yb - ya, nrx)


# --- compilation ahead of use -----------------------------------------------------------------
def warm() -> None:
    """Compile every kernel for the argument types the estimator passes (and cache it).

    ``blurlib dev warm`` runs this as the last step of ``make env``: numba
    compiles each kernel once per machine (some seconds) and keeps the result in
    ``blurlib/estimate/__pycache__``, so later processes (tests, notebooks) load it in
    milliseconds. Calling it again is cheap.
    """
    lum = np.linspace(0.0, 1.0, 40 * 48, dtype=np.float32).reshape(40, 48)
    c = np.array([0.4, 0.25, 0.05], np.float32)
    d4 = np.array([0.0, 0.2, 0.1, 0.05, 0.01], np.float32)
    d8 = np.zeros(9, np.float32)
    d8[1:] = 0.01
    planes = [np.zeros_like(lum) for _ in range(6)]
    smooth_x(lum, c, planes[0], 0, 40, 0, 48)
    smooth_y(lum, c, planes[1], 0, 40, 0, 48)
    deriv_x(planes[1], d4, planes[2], 0, 40, 0, 48)
    deriv_y(planes[0], d4, planes[3], 0, 40, 0, 48)
    deriv_x2(planes[1], d4, d8, planes[2], planes[4], 0, 40, 0, 48)
    deriv_y2(planes[0], d4, d8, planes[3], planes[5], 0, 40, 0, 48)
    deriv_x_at(planes[1], d4, 3, 0)  # (entry points of their own for the tests)
    deriv_y_at(planes[0], d4, 0, 3)
    edge = np.zeros(lum.shape, np.bool_)
    amb = np.zeros(lum.size, np.int64)
    for near, e, a in ((NONE_U8, np.zeros((0, 0), np.bool_), np.zeros(0, np.int64)),
                       (np.zeros(lum.shape, np.uint8), edge, amb)):
        measure_plane(tuple(planes), d4, d8, near, (9, 31, 9, 39, 32, 48), (1, 16, 0, 0, 2, 3),
                      (np.float32(1e-3), 10, np.float32(0.3), True, 1.5, 0.06, 1e-3), (e, a, a.copy()))
        noise_median(lum, near, 2)
        laplace_noise_median(lum, near, 2)
    sums = np.linspace(0.1, 1.0, 6)
    cnts = np.arange(6, dtype=np.int64)
    rr = np.linspace(0.0, 2.0, 8)
    ok, r, est, eps, below, over, dr, strong = invert_blocks(
        sums, sums[::-1].copy(), cnts, sums, 4, False, rr, rr[::-1].copy(), 1.0, 2.0, 0.5, 1.0, 1.0, 0.0,
        0.05, 6.0, 1e-3, 1.0, 1.0, 2.0, 1e-2)
    th6 = np.linspace(0.0, math.pi / 4.0, 6)
    q6 = -np.linspace(2.0, 0.5, 6 * 5).reshape(6, 5)
    invert_table(-r, th6[:6] * sums, th6, np.arange(6.0), q6, np.log(rr[1:6]))
    invert_table_level(r, dr, th6[:6] * sums, ok, strong, 0.25, th6, np.arange(6.0), q6, np.log(rr[1:6]))
    stack = np.stack([est, est])
    blend_blocks(stack, np.stack([eps, eps]), np.stack([cnts, cnts]), np.stack([over, over]),
                 np.array([2.0, 4.0]), 4, 0.05, 0.5, 2.0, 6, np.zeros(est.shape[0], np.int64))
    for c0 in (np.zeros(0, np.float32), d4):
        gaussian_level(lum, c, d4, d8, c0, d8, NONE_U8, np.float32(1e-3), 9, 31, 9, 39, 32, 48, 1, 16, 0, 0, 2, 3,
                       10, np.float32(0.3), 11, 1.5, 0.06, 1e-3, 1, 4, False, rr, rr[::-1].copy(), 1.0, 2.0, 0.5,
                       1.0, 1.0, 0.0, 0.05, 6.0, 1e-3, 1.0, 1.0, 2.0, 1e-2)
    for dt in (np.uint8, np.uint16):
        luminance_int(np.zeros((4, 5), dt), np.float32(1.0 / np.iinfo(dt).max), dt(0), dt(np.iinfo(dt).max))
    ps, pd, pc, pm = pool_blocks(sums, sums.copy(), sums.copy(), cnts, 1, 2, 3)
    w2 = np.stack([sums, sums])
    flags = np.zeros(6, np.bool_)
    classify_blocks(w2, sums, np.stack([cnts, cnts]), flags, np.stack([flags, flags]), flags, flags, flags, 4,
                    np.arange(7, dtype=np.int8))
    runs = np.array([0, 16, 32], np.int64)
    block_energy(lum, lum, 2, 0, 38, 40, runs, runs, np.zeros((3, 3)))
    box_sums(w2, 1, 2, 3, np.zeros_like(w2))
    d = np.linspace(-3.0, 3.0, 4 * 9).reshape(4, 9)
    steps = np.arange(2.0, 6.0)
    cnt = np.zeros((4, 4), np.int64)
    off = np.zeros((4, 4), np.int64)
    args = np.zeros(d.size * steps.size)
    _pairwise_flat(np.arange(300.0), 300)
    jpeg_kinds(d, 32)
    na = jpeg_fit(d, steps, 1, 1.0, cnt, np.zeros((4, 4)), off, args)
    jpeg_choose(d, steps, cnt, off, np.cos(args[:na]), 0.5, 4, np.zeros((4, 4)), np.zeros(4, np.int64))


# --- the JPEG check's lattice scores -----------------------------------------------------------
@njit(**_JIT)
def _pairwise_flat(a, n):
    """``np.sum(a[0:n])`` (stride 1): 0 plus :func:`_pairwise` of the values, without recursion:
    the same halves, each block of at most 128 values by :func:`_pairwise128`, each pair of
    halves added as the recursion adds them (addition is commutative, so the order the halves
    are finished in does not change a bit). A cached kernel that calls the recursive
    :func:`_pairwise` on more than 128 values crashed when loaded from numba's cache in a later
    process; this one is a plain loop."""
    if n <= 128:
        return 0.0 + _pairwise128(a, 0, n, 1)
    ss = np.empty(128, np.int64)
    nn = np.empty(128, np.int64)
    done = np.zeros(128, np.bool_)
    vals = np.empty(128)
    top = 0
    nv = 0
    ss[0] = 0
    nn[0] = n
    while top >= 0:
        m = nn[top]
        if m <= 128:
            vals[nv] = _pairwise128(a, ss[top], m, 1)
            nv += 1
            top -= 1
        elif done[top]:
            vals[nv - 2] = vals[nv - 2] + vals[nv - 1]
            nv -= 1
            top -= 1
        else:
            done[top] = True
            m2 = m // 2
            m2 -= m2 % 8
            ss[top + 1] = ss[top]
            nn[top + 1] = m2
            done[top + 1] = False
            ss[top + 2] = ss[top] + m2
            nn[top + 2] = m - m2
            done[top + 2] = False
            top += 2
    return 0.0 + vals[0]


@njit(**_JIT)
def jpeg_kinds(d, need):
    """The number of distinct kinds of block among the busy ones, counted up to ``need``.

    ``d`` is ``(frequency, block)`` (float64, C-contiguous): the cosine coefficients
    :func:`blurlib.estimate.jpeg._lattice_fit` computes. A block is busy where any of its
    coefficients is at least 1 in magnitude; its kind is the row ``rint(2 d)`` of its
    coefficients, two kinds the same where every value compares equal (``-0.0 == 0.0``), as
    ``np.unique(..., axis=0)`` tells rows apart. Counting stops at ``need``: the caller only
    asks whether there are that many.
    """
    nf, n = d.shape
    seen = np.empty((max(need, 1), nf))
    row = np.empty(nf)
    m = 0
    for b in range(n):
        busy = False
        for i in range(nf):
            if abs(d[i, b]) >= 1.0:
                busy = True
        if not busy:
            continue
        for i in range(nf):
            row[i] = np.rint(d[i, b] * 2.0)
        new = True
        for s in range(m):
            same = True
            for i in range(nf):
                if seen[s, i] != row[i]:
                    same = False
                    break
            if same:
                new = False
                break
        if new:
            seen[m] = row
            m += 1
            if m >= need:
                return m
    return m


@njit(**_JIT)
def jpeg_fit(d, steps, min_count, max_rms, cnt, rms, off, args):
    """Per frequency and step: the coefficients far from 0, their RMS distance from the step's
    multiples, and the cosine arguments of the candidates.

    For frequency ``i`` (a row of ``d``, float64 ``(frequency, block)``) and step ``q =
    steps[j]``: ``cnt[i, j]`` the blocks whose ``|d| >= q / 2`` (far from 0); where that is at
    least ``min_count``, ``rms[i, j]`` the square root of the mean over them of ``(d - rint(d /
    q) q)^2``, its sum taken over every block with 0 for the others, in NumPy's pairwise order
    (:func:`_pairwise_flat`): the bits of the NumPy expression it replaces (NaN where the
    count is too small: such a step cannot pass). Where ``rms <= max_rms`` too (the others
    cannot pass, whatever their score) ``2 pi d / q`` of the far blocks, in block order, is
    written to ``args`` from ``off[i, j]`` on (``off`` is -1 elsewhere), for the caller's
    ``np.cos``. Returns the number of arguments written.
    """
    nf, n = d.shape
    e2 = np.empty(n)
    na = 0
    for i in range(nf):
        for j in range(steps.size):
            q = steps[j]
            h = q / 2.0
            c = 0
            for b in range(n):
                c += abs(d[i, b]) >= h
            cnt[i, j] = c
            rms[i, j] = np.nan
            off[i, j] = -1
            if c < min_count:  # cannot pass, whatever its RMS distance
                continue
            for b in range(n):
                x = d[i, b]
                if abs(x) >= h:
                    e = x - np.rint(x / q) * q
                    e2[b] = e * e
                else:
                    e2[b] = 0.0
            r = math.sqrt(_pairwise_flat(e2, n) / max(c, 1))
            rms[i, j] = r
            if r <= max_rms:
                off[i, j] = na
                for b in range(n):
                    x = d[i, b]
                    if abs(x) >= h:
                        args[na] = 2.0 * math.pi * x / q
                        na += 1
    return na


@njit(**_JIT)
def jpeg_choose(d, steps, cnt, off, cosv, min_score, min_multiples, score, out):
    """Per frequency, the largest candidate step of :func:`jpeg_fit` whose score and multiples
    pass; 0 where none does.

    A candidate (``off[i, j] >= 0``) scores the mean of ``cosv`` (the cosines of its
    arguments) over its ``cnt[i, j]`` far blocks, their sum taken over every block with 0 for
    the others, in NumPy's pairwise order; it passes where the score is at least
    ``min_score`` and the far blocks' ``rint(d / q)`` take at least ``min_multiples``
    distinct values (2 for a step of 2). ``out[i]`` gets the step as an integer; ``score[i, j]``
    the score of each candidate looked at (the steps from the largest down to the one
    chosen), and is left as it was elsewhere.
    """
    nf, n = d.shape
    row = np.empty(n)
    ks = np.empty(max(min_multiples, 2))
    for i in range(nf):
        out[i] = 0
        for j in range(steps.size - 1, -1, -1):
            p = off[i, j]
            if p < 0:
                continue
            q = steps[j]
            h = q / 2.0
            for b in range(n):
                if abs(d[i, b]) >= h:
                    row[b] = cosv[p]
                    p += 1
                else:
                    row[b] = 0.0
            sc = _pairwise_flat(row, n) / max(cnt[i, j], 1)
            score[i, j] = sc
            if sc < min_score:
                continue
            need = min_multiples if q > 2.0 else 2
            m = 0
            for b in range(n):
                x = d[i, b]
                if abs(x) >= h:
                    k = np.rint(x / q)
                    new = True
                    for s in range(m):
                        if ks[s] == k:
                            new = False
                            break
                    if new:
                        ks[m] = k
                        m += 1
                        if m >= need:
                            break
            if m >= need:
                out[i] = int(q)
                break
