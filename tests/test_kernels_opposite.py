"""The opposite-edge test from window maxima (issue 29): ``_kernels._row_window_max`` along a row
and ``_col_window_block`` / ``_col_window_step`` down the columns give, for every pixel and
level, exactly the True/False of the search ``_kernels._opposite_edge`` (clamped borders, NaN,
both signs), and ``measure_plane``, which uses them on rows with many candidates, rejects
exactly the pixels the search rejects, in the same order.
"""

import numpy as np
from hypothesis import given, settings, strategies as st

from blurlib.estimate import _kernels as kn


def _plane(seed, H, W, nan_frac):
    rng = np.random.default_rng(seed)
    g = rng.normal(size=(H, W)).astype(np.float32)
    g[rng.random((H, W)) < 0.1] = 0.0  # ties at zero and repeated values
    g[rng.random((H, W)) < nan_frac] = np.nan
    return g


def _levels(rng, v):
    """Levels around the window's values: exact ties, just above and below, 0."""
    lv = np.concatenate([np.abs(v[np.isfinite(v)]), [0.0, 0.5, 2.0]]).astype(np.float32)
    out = list(rng.choice(lv, 6))
    out += [np.nextafter(x, np.float32(np.inf)) for x in out[:3]]
    out += [np.nextafter(x, np.float32(-np.inf)) for x in out[:3]]
    return [np.float32(x) for x in out]


def _scratch(n, r):
    nlev = 2
    while 2 ** (nlev - 1) <= r:
        nlev += 1
    return np.empty((nlev, n + 2 * r), np.float32), np.empty((nlev, n + 2 * r), np.float32)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), H=st.integers(1, 30), W=st.integers(1, 40), r=st.integers(1, 12),
       nan=st.sampled_from([0.0, 0.05]))
def test_row_window_maxima_answer_as_the_search(seed, H, W, r, nan):
    """Every pixel of a random row (all columns, so both clamped borders), both signs."""
    g = _plane(seed, H, W, nan)
    rng = np.random.default_rng(seed + 1)
    y = int(rng.integers(0, H))
    x0 = int(rng.integers(0, W))
    n = int(rng.integers(1, W - x0 + 1))
    lv, nlv = _scratch(n, r)
    mx, nmx = np.empty(n, np.float32), np.empty(n, np.float32)
    kn._row_window_max(g, y, x0, n, r, lv, nlv, mx, nmx)
    for i in range(n):
        for level in _levels(rng, g[y]):
            for v0, m in ((np.float32(1.0), nmx[i]), (np.float32(-1.0), mx[i])):
                assert bool(m >= level) == kn._opposite_edge(g, y, x0 + i, 0, 1, r, v0, level)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), H=st.integers(1, 50), W=st.integers(1, 20), r=st.integers(1, 12),
       nan=st.sampled_from([0.0, 0.05]), skip=st.integers(1, 4))
def test_column_window_maxima_answer_as_the_search(seed, H, W, r, nan, skip):
    """The blocks and running prefix as ``measure_plane`` keeps them, over rows visited with
    gaps (``skip``), from a first row ``ey0`` at or near the top (clamped rows above)."""
    g = _plane(seed, H, W, nan)
    rng = np.random.default_rng(seed + 2)
    ey0 = int(rng.integers(0, H))
    x0 = int(rng.integers(0, W))
    n = int(rng.integers(1, W - x0 + 1))
    w = 2 * r + 1
    S, nS = np.empty((w, n), np.float32), np.empty((w, n), np.float32)
    P, nP, Q, nQ = (np.empty(n, np.float32) for _ in range(4))
    sblk = pblk = -1
    pt = 0
    for y in range(ey0, H, skip):
        js = (y - ey0) // w
        t0 = ey0 - r + js * w
        if js != sblk:
            kn._col_window_block(g, t0, w, x0, n, S, nS)
            sblk = js
        ks = y - r - t0
        e = y + r
        jp = (e - (ey0 - r)) // w
        if jp != pblk:
            pt = ey0 - r + jp * w
            kn._col_window_step(g, pt, x0, n, Q, nQ, P, nP, True)
            pblk = jp
        while pt < e:
            pt += 1
            kn._col_window_step(g, pt, x0, n, P, nP, Q, nQ, False)
            P, Q, nP, nQ = Q, P, nQ, nP
        for i in range(n):
            for level in _levels(rng, g[:, x0 + i]):
                for v0, a, b in ((np.float32(1.0), nS[ks, i], nP[i]), (np.float32(-1.0), S[ks, i], P[i])):
                    assert bool(max(a, b) >= level) == kn._opposite_edge(g, y, x0 + i, 1, 0, r, v0, level)


def _search_rejects(planes, rect, thr, reach, line_ratio):
    """Brute force: the candidates of ``measure_plane``'s suppression (the same float32
    comparisons) that the search ``_opposite_edge`` rejects, as flat indices in row-major order."""
    Sx, Sy, gxi, gyi, g1x, g1y = planes
    ey0, ey1, ex0, ex1 = rect[:4]
    H, W = g1x.shape
    out = []
    for y in range(ey0, ey1):
        for x in range(ex0, ex1):
            hz = abs(gxi[y, x]) >= abs(gyi[y, x])
            if hz:
                a = abs(g1x[y, x])
                ok = a > thr and a >= abs(g1x[y, x - 1]) and a > abs(g1x[y, x + 1])
                g, dy, dx = g1x, 0, 1
            else:
                a = abs(g1y[y, x])
                ok = a > thr and a >= abs(g1y[y - 1, x]) and a > abs(g1y[y + 1, x])
                g, dy, dx = g1y, 1, 0
            if ok:
                v0 = g[y, x]
                if kn._opposite_edge(g, y, x, dy, dx, reach, v0, np.float32(line_ratio * abs(v0))):
                    out.append(y * W + x)
    return np.array(out, np.int64)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), H=st.integers(8, 60), W=st.integers(8, 90), reach=st.integers(1, 11),
       thr=st.sampled_from([0.0, 0.5, 1.5]))
def test_measure_plane_rejects_what_the_search_rejects(seed, H, W, reach, thr):
    """Noise planes (candidates in most rows, so the window maxima are used; with ``thr`` 1.5
    few, so the search is): the ambiguous pixels' list equals the search's, the rectangle
    reaching the plane's border rows and columns (clamped windows)."""
    rng = np.random.default_rng(seed)
    planes = tuple(rng.normal(size=(H, W)).astype(np.float32) for _ in range(6))
    rect = (1, H - 1, 1, W - 1, H - 1, W - 1)
    grid = (1, 4, 0, 0, (H + 3) // 4, (W + 3) // 4)
    checks = (np.float32(thr), reach, np.float32(0.3), False, 1.0, 0.1, 0.0)
    m = H * W
    outs = (np.zeros((0, 0), np.bool_), np.empty(m, np.int64), np.empty(m, np.int64))
    e = np.zeros(0, np.float32)
    res = kn.measure_plane(planes, e, e, np.zeros((0, 0), np.uint8), rect, grid, checks, outs)
    want = _search_rejects(planes, rect, np.float32(thr), reach, np.float32(0.3))
    np.testing.assert_array_equal(outs[1][:res[7]], want)
